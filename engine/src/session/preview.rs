//! A trajectory edit kept warm between pen moves.
//!
//! Built once per edit setup (everything in the request but its stroke):
//! the per-frame drawing spaces and kernel-1 items ([`EditSetup`]), the
//! sampled clip, and the chain-follow batch ([`FabrikProblem`]). Each pen
//! move then only rewrites the items' pixels and runs the two kernels into
//! buffers kept from the last move; nothing is re-imported, re-sampled or
//! re-allocated. The solved positions become a frame's rotations when
//! that frame is posed ([`Preview::pose_into`]): a host shows one frame
//! per pen move, so the interval's other frames are not turned into poses
//! it would not look at.
//! Keys are reduced only at [`Preview::commit`], by the same
//! `finish` calls as the library's one-shot edit, so a committed preview
//! gives the keys `croquis trajectory` writes.

use super::SessionError;
use crate::model::clip::Clip;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::stroke::StrokeSample;
use crate::tools::chain::ChainTree;
use crate::tools::fabrik::{
    pose_from_positions_into, EffectorTargets, FabrikError, FabrikProblem, PoseScratch,
};
use crate::tools::trajectory::follow::FollowPlan;
use crate::tools::trajectory::{
    EditOutput, EditRequest, EditSetup, EditedAnimation, FollowOptions, TrajectoryError,
};
use croquis_reference::kernel::Runner;
use croquis_reference::kernels::unproject::Unproject;
use croquis_reference::layout::{FabrikOut, UnprojectOut};
use glam::Vec3;

/// What one preview did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreviewInfo {
    /// First frame of the interval.
    pub first_frame: i32,
    /// Frames solved.
    pub frames: usize,
    /// Largest distance between a followed end and its drawn target (0
    /// without a chain follow): above the solver's tolerance where the
    /// target was out of reach.
    pub max_end_error: f32,
}

/// The chain-follow part of a preview.
#[derive(Debug)]
struct Follow {
    options: FollowOptions,
    problem: FabrikProblem,
    /// Tree joint of each edited controller, in request order.
    ends: Vec<usize>,
    solved: Vec<FabrikOut>,
    positions: Vec<Vec3>,
    scratch: PoseScratch,
}

/// A warm edit of one character.
#[derive(Debug)]
pub(crate) struct Preview {
    pub(crate) character: usize,
    /// The request it was set up for, without its stroke.
    request: EditRequest,
    setup: EditSetup,
    unprojected: Vec<UnprojectOut>,
    follow: Option<Follow>,
    /// The committed clip's pose at each frame of the interval.
    base: Vec<Pose>,
    /// Whether the last preview succeeded (its poses are shown).
    shown: bool,
}

impl Preview {
    /// Sets up `request` on `clip` (its stroke is placed too, but the
    /// kernels run only in [`Preview::run`]).
    pub(crate) fn new(
        character: usize,
        rig: &Rig,
        clip: &Clip,
        request: &EditRequest,
        follow: Option<&FollowOptions>,
    ) -> Result<Self, SessionError> {
        if request.options.output == EditOutput::Layer {
            return Err(SessionError::LayerOutput);
        }
        let setup = EditSetup::new(rig, clip, &[], request)?;
        let (first, last) = setup.interval();
        let base: Vec<Pose> = (first..=last).map(|f| clip.sample(rig, f as f32)).collect();
        let follow = follow
            .map(|options| Follow::new(rig, clip, &setup, &base, options))
            .transpose()?;
        Ok(Self {
            character,
            request: EditRequest {
                stroke: Vec::new(),
                ..request.clone()
            },
            unprojected: vec![UnprojectOut::default(); setup.items().len()],
            setup,
            follow,
            base,
            shown: false,
        })
    }

    /// Whether `request` (and `follow`) on `character` is the edit this
    /// preview was set up for, whatever its stroke.
    pub(crate) fn fits(
        &self,
        character: usize,
        request: &EditRequest,
        follow: Option<&FollowOptions>,
    ) -> bool {
        let r = &self.request;
        let same_interval = !request.options.record_trajectory
            || match (request.stroke.first(), request.stroke.last()) {
                (Some(a), Some(b)) => {
                    (a.frame, b.frame) == {
                        let (first, last) = self.setup.interval();
                        (Some(first), Some(last))
                    }
                }
                _ => true,
            };
        character == self.character
            && follow == self.follow.as_ref().map(|f| &f.options)
            && request.controllers == r.controllers
            && request.first_frame == r.first_frame
            && request.last_frame == r.last_frame
            && request.current_frame == r.current_frame
            && request.camera == r.camera
            && request.space == r.space
            && request.options == r.options
            && same_interval
    }

    /// Solves the interval for `stroke`: kernel 1, then the chain follow
    /// (kernel 2) when there is one.
    pub(crate) fn run<R: Runner>(
        &mut self,
        runner: &mut R,
        stroke: &[StrokeSample],
    ) -> Result<PreviewInfo, SessionError> {
        self.shown = false;
        self.setup.restroke(stroke)?;
        let s = &self.setup;
        runner
            .run::<Unproject>(&s.params(), s.table(), s.items(), &mut self.unprojected)
            .map_err(TrajectoryError::from)?;
        let n = s.frame_count();
        let mut max_end_error = 0.0f32;
        if let Some(f) = &mut self.follow {
            f.place(&self.unprojected, n);
            f.solve(runner)?;
            max_end_error = f.end_error(n);
        }
        self.shown = true;
        Ok(PreviewInfo {
            first_frame: s.first_frame(),
            frames: n,
            max_end_error,
        })
    }

    /// Writes the previewed pose at `frame` (the nearest whole frame) into
    /// `out`; false, writing nothing, when the last preview failed or
    /// `frame` is outside its interval.
    pub(crate) fn pose_into(&mut self, rig: &Rig, frame: f32, out: &mut Pose) -> bool {
        let k = (frame - self.setup.first_frame() as f32).round();
        if !self.shown || k < 0.0 || k >= self.base.len() as f32 {
            return false;
        }
        let k = k as usize;
        match &mut self.follow {
            Some(f) => f.pose_into(rig, k, out),
            None => {
                let n = self.base.len();
                out.local.clone_from(&self.base[k].local);
                for (ci, &c) in self.setup.controllers().iter().enumerate() {
                    if let Some(t) = out.local.get_mut(c) {
                        t.translation = Vec3::from(self.unprojected[ci * n + k].local);
                    }
                }
            }
        }
        true
    }

    /// The edited clip of the last preview, keys reduced (the library's
    /// one-shot edit's `finish` steps on the preview's kernel outputs).
    pub(crate) fn commit(&self, rig: &Rig, clip: &Clip) -> Result<Clip, SessionError> {
        if !self.shown {
            return Err(SessionError::NothingToCommit);
        }
        let result = self.setup.finish(rig, clip, &[], &self.unprojected)?;
        result.check_kept_keys(rig, &self.request.options)?;
        let targets = result.effector_targets();
        match (&self.follow, result.animation) {
            (Some(f), _) => {
                let plan = FollowPlan::from_problem(
                    rig,
                    clip,
                    f.problem.clone(),
                    targets,
                    f.options.rdp_percent,
                );
                Ok(plan.finish(&f.solved)?.clip)
            }
            (None, EditedAnimation::Clip(edited)) => Ok(edited),
            (None, EditedAnimation::Layer(_)) => Err(SessionError::LayerOutput),
        }
    }
}

impl Follow {
    /// The chain batch of `setup`'s controllers, their ends aiming where
    /// they are until the first stroke moves them.
    fn new(
        rig: &Rig,
        clip: &Clip,
        setup: &EditSetup,
        base: &[Pose],
        options: &FollowOptions,
    ) -> Result<Self, SessionError> {
        let tree = ChainTree::new(rig, setup.controllers(), &options.chain)
            .map_err(|e| TrajectoryError::from(FabrikError::from(e)))?;
        let world: Vec<Vec<Vec3>> = base.iter().map(|p| p.world_positions(rig)).collect();
        let targets: Vec<EffectorTargets> = setup
            .controllers()
            .iter()
            .map(|&c| EffectorTargets {
                controller: c,
                targets: world.iter().map(|w| w[c]).collect(),
            })
            .collect();
        let ends = setup
            .controllers()
            .iter()
            .filter_map(|&c| tree.joint_of(c))
            .collect();
        let problem = FabrikProblem::new(
            rig,
            clip,
            &[],
            tree,
            &targets,
            setup.first_frame(),
            &options.fabrik,
        )
        .map_err(TrajectoryError::from)?;
        Ok(Self {
            options: *options,
            solved: vec![FabrikOut::default(); problem.output_len()],
            positions: Vec::with_capacity(problem.tree.len()),
            problem,
            ends,
            scratch: PoseScratch::default(),
        })
    }

    /// Aims each end at its unprojected position, frame by frame.
    fn place(&mut self, unprojected: &[UnprojectOut], n: usize) {
        for (ci, &j) in self.ends.iter().enumerate() {
            for k in 0..n {
                let target = Vec3::from(unprojected[ci * n + k].world);
                self.problem.set_target(k, j, target);
            }
        }
    }

    /// Runs kernel 2 (restarting stalled limited frames); fails on a frame
    /// the kernel rejected.
    fn solve<R: Runner>(&mut self, runner: &mut R) -> Result<(), SessionError> {
        self.problem
            .run_into(runner, &mut self.solved)
            .map_err(TrajectoryError::from)?;
        Ok(())
    }

    /// Frame `k`'s pose: its chains rotated onto the solved positions.
    fn pose_into(&mut self, rig: &Rig, k: usize, out: &mut Pose) {
        let p = &self.problem;
        let (j, stride) = (p.tree.len(), p.stride());
        self.positions.clear();
        self.positions.extend(
            self.solved[k * stride..k * stride + j]
                .iter()
                .map(|o| Vec3::from(o.position)),
        );
        pose_from_positions_into(
            rig,
            &p.poses[k],
            &p.tree,
            &self.positions,
            &mut self.scratch,
            out,
        );
    }

    /// Largest end-to-target distance of the last solve.
    fn end_error(&self, n: usize) -> f32 {
        let j = self.problem.stride();
        let mut worst = 0.0f32;
        for &e in &self.ends {
            for k in 0..n {
                let solved = Vec3::from(self.solved[k * j + e].position);
                let target = Vec3::from(self.problem.items[k * j + e].target);
                worst = worst.max(solved.distance(target));
            }
        }
        worst
    }
}
