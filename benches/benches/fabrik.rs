//! FABRIK kernel: B = 240 × 64 (one edit interval × 64 chains) and 100 000
//! chains, J = 4 and 16, exactly 10 iterations (tolerance 0, reachable
//! targets). Throughput is in chain-iterations (B × 10) per second for the
//! scalar per-item loop, rayon, the SIMD driver (one thread and rayon),
//! Vulkan end to end and Vulkan kernel time, and fast mode (SIMD rayon and
//! Vulkan kernel time). `scripts/bench_fabrik_vs_probe.sh` sets these
//! against `../shared/tools/limits-probe` in one sitting.
//!
//! `fabrik_limits` sets joint limits (docs/limits.md) against the same
//! unconstrained batch at B = 100 000, J = 4 on every backend.

use criterion::{Criterion, Throughput};
use croquis_benches::{bench_backends, engine, fabrik_chains, vulkan_kernel};
use croquis_engine::{BackendChoice, Engine, EngineOptions};
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_reference::kernels::fabrik::{fabrik_simd, Fabrik};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_FAST, FABRIK_ROOT,
};
use glam::Vec3;

const ITERATIONS: u32 = 10;

fn fabrik(c: &mut Criterion) {
    let engine = engine();
    let mut cpu_engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..EngineOptions::default()
    })
    .expect("CPU engine");
    let mut group = c.benchmark_group("fabrik");
    group.sample_size(10);
    for (label, chains) in [("240x64", 240 * 64), ("100000", 100_000)] {
        for j in [4usize, 16] {
            let (links, items) = fabrik_chains(chains, j);
            let params = FabrikParams {
                joints: j as u32,
                max_iterations: ITERATIONS,
                tolerance: 0.0,
                flags: 0,
            };
            let id = format!("{label}/J{j}");
            let elements = (chains as u64) * u64::from(ITERATIONS);
            let mut session = engine.session::<Fabrik>(&links).expect("session");
            bench_backends(
                &mut group,
                &mut session,
                &id,
                &params,
                &items,
                items.len(),
                elements,
            );
            group.throughput(Throughput::Elements(elements));
            let mut out = vec![FabrikOut::default(); items.len()];
            group.bench_function(format!("cpu-simd/{id}"), |b| {
                b.iter(|| fabrik_simd(&params, &links, &items, &mut out).expect("run"))
            });
            group.bench_function(format!("cpu-simd-rayon/{id}"), |b| {
                b.iter(|| {
                    CpuRunner::Fast
                        .run::<Fabrik>(&params, &links, &items, &mut out)
                        .expect("run")
                })
            });
            // Fast mode (FABRIK_FAST): the same batch, rsqrt + Newton.
            let fast = FabrikParams {
                flags: FABRIK_FAST,
                ..params
            };
            group.bench_function(format!("cpu-simd-rayon-fast/{id}"), |b| {
                b.iter(|| {
                    CpuRunner::Fast
                        .run::<Fabrik>(&fast, &links, &items, &mut out)
                        .expect("run")
                })
            });
            vulkan_kernel(
                &mut group,
                &mut session,
                "vulkan-kernel-fast",
                &id,
                &fast,
                &items,
                &mut out,
            );
            // The route every tool takes: the engine's Runner on the CPU.
            group.bench_function(format!("engine-cpu/{id}"), |b| {
                b.iter(|| {
                    cpu_engine
                        .run::<Fabrik>(&params, &links, &items, &mut out)
                        .expect("run")
                })
            });
        }
    }
    group.finish();
}

/// [`fabrik_chains`] with every joint but the end limited (a cone on the root,
/// hinges after it, the cone twisting by `twist` radians), each frame row
/// the bone's input direction and an axis across it: what a limited
/// trajectory edit adds per item.
fn limited_batch(chains: usize, j: usize, twist: f64) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
    let (links, items) = fabrik_chains(chains, j);
    let limited = j - 1;
    let mut table: Vec<FabrikLink> = links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let frame = (j + i) as u32;
            match i {
                0 => FabrikLink::cone(l.parent, frame, 80f64.to_radians()).with_twist(twist),
                i if i < limited => FabrikLink::hinge(l.parent, frame, -0.2, 150f64.to_radians()),
                _ => *l,
            }
        })
        .collect();
    table.extend((0..limited).map(|_| FabrikLink::new(FABRIK_ROOT, 0)));
    let mut rows = Vec::with_capacity(chains * table.len());
    for chain in items.chunks_exact(j) {
        rows.extend_from_slice(chain);
        for k in 0..limited {
            let d = (Vec3::from(chain[k + 1].position) - Vec3::from(chain[k].position))
                .normalize_or(Vec3::Y);
            rows.push(FabrikJoint {
                position: d.to_array(),
                target: d.any_orthonormal_vector().to_array(),
            });
        }
    }
    (table, rows)
}

/// Joint limits against the unconstrained kernel at B = 100 000, J = 4,
/// 10 iterations: `<backend>/free`, `<backend>/limits` and
/// `<backend>/limits-twist` (the cone's twist rolling the hinge below it)
/// side by side.
fn fabrik_limits(c: &mut Criterion) {
    let engine = engine();
    let mut group = c.benchmark_group("fabrik_limits");
    group.sample_size(10);
    let (chains, j) = (100_000, 4);
    let elements = (chains as u64) * u64::from(ITERATIONS);
    for (label, (links, items)) in [
        ("free", fabrik_chains(chains, j)),
        ("limits", limited_batch(chains, j, 0.0)),
        ("limits-twist", limited_batch(chains, j, 60f64.to_radians())),
    ] {
        let params = FabrikParams {
            joints: links.len() as u32,
            max_iterations: ITERATIONS,
            tolerance: 0.0,
            flags: 0,
        };
        let id = format!("100000/J{j}/{label}");
        group.throughput(Throughput::Elements(elements));
        let mut out = vec![FabrikOut::default(); items.len()];
        group.bench_function(format!("cpu-seq/{id}"), |b| {
            b.iter(|| {
                CpuRunner::Seq
                    .run::<Fabrik>(&params, &links, &items, &mut out)
                    .expect("run")
            })
        });
        group.bench_function(format!("cpu-simd/{id}"), |b| {
            b.iter(|| fabrik_simd(&params, &links, &items, &mut out).expect("run"))
        });
        group.bench_function(format!("cpu-simd-rayon/{id}"), |b| {
            b.iter(|| {
                CpuRunner::Fast
                    .run::<Fabrik>(&params, &links, &items, &mut out)
                    .expect("run")
            })
        });
        let mut session = engine.session::<Fabrik>(&links).expect("session");
        vulkan_kernel(
            &mut group,
            &mut session,
            "vulkan-kernel",
            &id,
            &params,
            &items,
            &mut out,
        );
    }
    group.finish();
}

criterion::criterion_group!(group, fabrik, fabrik_limits);
