//! FK ends carry their chain (§5.5): when a trajectory moves a hand or a
//! foot, FABRIK (kernel 2) places the chain at every frame of the interval
//! so the end reaches its drawn position, and the chain's rotations become
//! keys — the end's own translation is left as it was, so bones keep their
//! lengths.
//!
//! [`FollowPlan::new`] builds the batch from an [`EditResult`] (every
//! edited controller is an end of one chain tree, so several ends sharing
//! a sub-base are solved together); any [`Runner`] runs it; [`FollowPlan::finish`]
//! reduces the per-frame rotations to keys with the same RDP rule as the
//! translation edit ([`rdp_indices`] on each rotation's log map
//! relative to its first frame) and writes them into a copy of the base clip.

use super::keys::rdp_indices;
use super::{EditResult, TrajectoryError};
use crate::model::clip::{Clip, Layer, RotationKey, RotationTrack};
use crate::model::rig::Rig;
use crate::tools::chain::{ChainOptions, ChainTree};
use crate::tools::fabrik::{EffectorTargets, FabrikError, FabrikOptions, FabrikProblem};
use croquis_reference::kernel::Runner;
use croquis_reference::layout::FabrikOut;
use glam::Vec3;

/// How the chain follows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FollowOptions {
    /// Where each chain stops (separator by default, or the root).
    pub chain: ChainOptions,
    /// Solver tolerance and iterations.
    pub fabrik: FabrikOptions,
    /// RDP tolerance for the rotation keys, in percent (0 keeps a key per
    /// frame), as for the translation edit.
    pub rdp_percent: f32,
}

/// A chain-follow batch, ready for any backend.
#[derive(Clone, Debug)]
pub struct FollowPlan<'a> {
    rig: &'a Rig,
    clip: &'a Clip,
    /// The kernel-2 batch: frames × one chain tree.
    pub problem: FabrikProblem,
    ends: Vec<usize>,
    targets: Vec<Vec<Vec3>>,
    rdp_percent: f32,
}

/// The followed animation.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowResult {
    /// The base clip with the chain's rotations re-keyed over the interval.
    pub clip: Clip,
    /// Rotation keys kept per re-keyed controller, `(controller, count)`.
    pub keys: Vec<(usize, usize)>,
    /// Largest distance between an end's solved position and its target.
    pub max_end_error: f32,
    /// Frames where an end missed its target by more than the solver's
    /// tolerance × its chain's reach: the target was out of reach and the
    /// chain was stretched straight towards it (FABRIK's fallback), or, in
    /// a chain with joint limits, out of the reach those limits allow (the
    /// chain then ends as close as the solve got it).
    pub unreached_frames: usize,
    /// Iterations the solver ran at each frame.
    pub iterations: Vec<u32>,
}

impl<'a> FollowPlan<'a> {
    /// The batch that carries the chains of `edit`'s controllers along
    /// their new world trajectories, on `clip` with `layers` (the edit's
    /// base animation).
    pub fn new(
        rig: &'a Rig,
        clip: &'a Clip,
        layers: &[Layer],
        edit: &EditResult,
        options: &FollowOptions,
    ) -> Result<Self, TrajectoryError> {
        let ends: Vec<usize> = edit.controllers.iter().map(|c| c.controller).collect();
        let tree = ChainTree::new(rig, &ends, &options.chain).map_err(FabrikError::from)?;
        let targets = edit.effector_targets();
        let problem = FabrikProblem::new(
            rig,
            clip,
            layers,
            tree,
            &targets,
            edit.first_frame,
            &options.fabrik,
        )?;
        Ok(Self::from_problem(
            rig,
            clip,
            problem,
            targets,
            options.rdp_percent,
        ))
    }

    /// A plan around a batch built already (a host keeps one per edit
    /// setup and only moves its targets), whose ends aim at `targets`.
    pub fn from_problem(
        rig: &'a Rig,
        clip: &'a Clip,
        problem: FabrikProblem,
        targets: Vec<EffectorTargets>,
        rdp_percent: f32,
    ) -> Self {
        Self {
            rig,
            clip,
            problem,
            ends: targets.iter().map(|t| t.controller).collect(),
            targets: targets.into_iter().map(|t| t.targets).collect(),
            rdp_percent,
        }
    }

    /// Runs the batch through `runner`.
    pub fn run<R: Runner>(&self, runner: &mut R) -> Result<Vec<FabrikOut>, TrajectoryError> {
        Ok(self.problem.run(runner)?)
    }

    /// Turns the kernel's outputs into keys in a copy of the base clip.
    pub fn finish(&self, outs: &[FabrikOut]) -> Result<FollowResult, TrajectoryError> {
        let edit = self.problem.finish(self.rig, outs)?;
        let tree = &self.problem.tree;
        let mut max_end_error = 0.0f32;
        let mut missed = vec![false; edit.solved.len()];
        for (end, targets) in self.ends.iter().zip(&self.targets) {
            let Some(j) = tree.joint_of(*end) else {
                continue;
            };
            for (k, (solved, target)) in edit.solved.iter().zip(targets).enumerate() {
                let miss = solved[j].distance(*target);
                max_end_error = max_end_error.max(miss);
                missed[k] |= miss > self.problem.params.tolerance * chain_reach(tree, solved, j);
            }
        }
        let mut clip = self.clip.clone();
        let mut keys = Vec::with_capacity(edit.controllers.len());
        for (&c, rotations) in edit.controllers.iter().zip(&edit.rotations) {
            let Some(&first) = rotations.first() else {
                continue;
            };
            let logs: Vec<Vec3> = rotations
                .iter()
                .map(|q| (first.inverse() * *q).to_scaled_axis())
                .collect();
            let kept = rdp_indices(&logs, self.rdp_percent);
            let (lo, hi) = (
                edit.first_frame,
                edit.first_frame + rotations.len() as i32 - 1,
            );
            let track = clip.track_mut(c);
            let old = track.rotation.take();
            // Old keys outside the interval stay; guard keys one frame
            // outside hold the old animation there.
            let mut merged: Vec<RotationKey> = Vec::new();
            if let Some(old) = &old {
                merged.extend(
                    old.keys()
                        .iter()
                        .filter(|k| k.frame < lo as f32 || k.frame > hi as f32)
                        .copied(),
                );
                for guard in [lo - 1, hi + 1] {
                    let f = guard as f32;
                    let (start, end) = old.frame_range();
                    if f >= start && f <= end && !merged.iter().any(|k| k.frame == f) {
                        merged.push(RotationKey {
                            frame: f,
                            value: old.eval(f),
                        });
                    }
                }
            }
            merged.extend(kept.iter().map(|&k| RotationKey {
                frame: (lo + k as i32) as f32,
                value: rotations[k],
            }));
            merged.sort_by(|a, b| a.frame.total_cmp(&b.frame));
            track.rotation = Some(RotationTrack::new(merged)?);
            keys.push((c, kept.len()));
        }
        Ok(FollowResult {
            clip,
            keys,
            max_end_error,
            unreached_frames: missed.iter().filter(|&&m| m).count(),
            iterations: edit.iterations,
        })
    }
}

/// Summed bone lengths from joint `j` up to its tree root (bones keep
/// their lengths, so any frame's solved positions give the same sum).
pub(crate) fn chain_reach(tree: &ChainTree, solved: &[Vec3], mut j: usize) -> f32 {
    let mut reach = 0.0;
    while let Some(p) = tree.parents()[j] {
        reach += solved[j].distance(solved[p]);
        j = p;
    }
    reach
}
