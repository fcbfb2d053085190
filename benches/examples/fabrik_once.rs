//! One FABRIK batch through the SIMD driver (`fabrik_simd`, one thread),
//! for instruction counts under callgrind, which are repeatable on shared
//! cores where times are not: `scripts/fabrik_callgrind.sh` runs it at 0
//! and 10 iterations and prints the fixed and per-iteration parts per
//! chain. Usage: `fabrik_once CHAINS JOINTS ITERATIONS [fast]`.

use croquis_benches::fabrik_chains;
use croquis_reference::kernels::fabrik::fabrik_simd;
use croquis_reference::layout::{FabrikOut, FabrikParams, FABRIK_FAST, FABRIK_MAX_JOINTS};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let number = |i: usize| -> Result<u32, String> {
        let a = args
            .get(i)
            .ok_or("usage: fabrik_once CHAINS JOINTS ITERATIONS [fast]")?;
        a.parse().map_err(|e| format!("{a}: {e}"))
    };
    let (chains, joints, iterations) = (number(0)?, number(1)?, number(2)?);
    // The batch is built whole in memory: bounded, as the kernel's joints are.
    if !(1..=1_000_000).contains(&chains) || !(2..=FABRIK_MAX_JOINTS).contains(&joints) {
        return Err(format!(
            "CHAINS must be 1..=1000000 and JOINTS 2..={FABRIK_MAX_JOINTS}"
        ));
    }
    let (links, items) = fabrik_chains(chains as usize, joints as usize);
    let params = FabrikParams {
        joints,
        max_iterations: iterations,
        tolerance: 0.0,
        flags: if args.get(3).is_some_and(|a| a == "fast") {
            FABRIK_FAST
        } else {
            0
        },
    };
    let mut out = vec![FabrikOut::default(); items.len()];
    fabrik_simd(&params, &links, &items, &mut out).map_err(|e| e.to_string())?;
    let stopped = out
        .chunks(joints as usize)
        .filter(|c| c[0].iterations < iterations)
        .count();
    println!(
        "{chains} chains of {joints} joints, {iterations} iterations: {stopped} stopped early"
    );
    Ok(())
}
