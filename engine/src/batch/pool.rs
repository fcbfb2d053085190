//! Many jobs' kernel batches run as few: every job's kernel-1 batch in one
//! unprojection run, every FABRIK batch of the same chain shape in one
//! solve. Items are independent in both kernels (a converged FABRIK chain
//! is frozen, SIMD lane or not), so a job's outputs are the same, bit for
//! bit, whether it runs alone or pooled.

use crate::tools::fabrik::FabrikProblem;
use crate::tools::fabrik_restart::run_with_restarts;
use crate::tools::trajectory::follow::FollowPlan;
use crate::tools::trajectory::EditPlan;
use croquis_reference::kernel::{RunError, Runner};
use croquis_reference::kernels::unproject::Unproject;
use croquis_reference::layout::{FabrikOut, UnprojectOut, UnprojectParams};
use std::collections::HashMap;

/// Runs every plan's unprojection as one batch: the frame tables are
/// concatenated and each item's frame index moved to its table's place.
/// Returns each plan's outputs, in order.
pub fn unproject<R: Runner>(
    runner: &mut R,
    plans: &[&EditPlan<'_>],
) -> Result<Vec<Vec<UnprojectOut>>, RunError> {
    let mut table = Vec::new();
    let mut items = Vec::new();
    for plan in plans {
        let base = table.len() as u32;
        table.extend_from_slice(plan.table());
        items.extend(plan.items().iter().map(|item| {
            let mut item = *item;
            item.frame += base;
            item
        }));
    }
    if items.is_empty() {
        return Ok(plans.iter().map(|_| Vec::new()).collect());
    }
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut out = vec![UnprojectOut::default(); items.len()];
    runner.run::<Unproject>(&params, &table, &items, &mut out)?;
    Ok(split(out, plans.iter().map(|p| p.items().len())))
}

/// Runs the plans' FABRIK batches, one solve per chain shape (the same
/// joint count, links, solver settings and restarts), restarting stalled
/// limited frames as each plan's own run would. Returns each plan's
/// outputs, in order.
pub fn fabrik<R: Runner>(
    runner: &mut R,
    plans: &[&FollowPlan<'_>],
) -> Result<Vec<Vec<FabrikOut>>, RunError> {
    let mut groups: HashMap<Vec<u8>, Vec<usize>> = HashMap::new();
    let mut order = Vec::new();
    for (i, plan) in plans.iter().enumerate() {
        let p = &plan.problem;
        let group = groups.entry(key_of(p)).or_insert_with_key(|_| {
            order.push(i);
            Vec::new()
        });
        group.push(i);
    }
    let mut outputs: Vec<Vec<FabrikOut>> = plans.iter().map(|_| Vec::new()).collect();
    for first in order {
        let p = &plans[first].problem;
        let members = &groups[&key_of(p)];
        let items: Vec<_> = members
            .iter()
            .flat_map(|&i| plans[i].problem.items.iter().copied())
            .collect();
        let mut out = vec![FabrikOut::default(); items.len()];
        // Each plan's frames are a sequence: a stalled frame restarts from
        // its own plan's neighbours only.
        let sequences: Vec<usize> = members.iter().map(|&i| plans[i].problem.frames()).collect();
        run_with_restarts(
            runner,
            &p.params,
            &p.links,
            &items,
            p.restarts(),
            &sequences,
            &mut out,
        )?;
        let parts = split(out, members.iter().map(|&i| plans[i].problem.output_len()));
        for (&i, part) in members.iter().zip(parts) {
            outputs[i] = part;
        }
    }
    Ok(outputs)
}

/// What plans must share to be solved as one batch.
fn key_of(p: &FabrikProblem) -> Vec<u8> {
    let mut key = bytemuck::bytes_of(&p.params).to_vec();
    key.extend_from_slice(bytemuck::cast_slice(&p.links));
    key.extend_from_slice(&p.restarts().to_le_bytes());
    key
}

/// Cuts `all` into consecutive parts of the given lengths.
fn split<T>(all: Vec<T>, lengths: impl Iterator<Item = usize>) -> Vec<Vec<T>> {
    let mut rest = all.into_iter();
    lengths.map(|n| rest.by_ref().take(n).collect()).collect()
}
