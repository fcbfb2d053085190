//! FABRIK at every frame of an edit interval (report §5.5).
//!
//! When a trajectory moves an FK end controller, its chain follows: at each
//! frame the chain's joints are placed by the batched kernel
//! ([`croquis_reference::kernels::fabrik`]), then every joint's new position becomes a
//! rotation of its parent joint's controller — the minimal rotation taking
//! the current bone onto the solved one, so the twist about the bone is
//! kept — written as rotation keys into a *new* [`Clip`] or an additive
//! [`Layer`]; the input clip is never modified.
//!
//! The steps are separate so that any backend can run the kernel:
//! [`FabrikProblem::new`] builds the Pod batch (frames × one chain tree),
//! [`FabrikProblem::run`] runs it through any [`Runner`] (restarting
//! stalled limited frames, [`crate::tools::fabrik_restart`]), and
//! [`FabrikProblem::finish`] turns the outputs into rotations. [`solve`]
//! does all three.
//!
//! One key per frame is written for now; the trajectory issue's key
//! reduction is meant to thin them.

use crate::model::clip::{Clip, Layer, RotationKey, RotationTrack};
use crate::model::error::ModelError;
use crate::model::limits::JointLimit;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::tools::chain::{ChainError, ChainTree};
use crate::tools::fabrik_restart::{run_with_restarts, DEFAULT_RESTARTS};
use croquis_reference::kernel::{Ran, RunError, Runner};
use croquis_reference::kernels::fabrik::{hinge_twist, limit_frame_basis};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_BAD_BATCH, FABRIK_FAST, FABRIK_ROOT,
    LINK_EFFECTOR, LINK_POLE,
};
use glam::{Mat3, Mat4, Quat, Vec3};

/// Default tolerance, relative to the chain's reach (summed bone lengths):
/// 0.1 mm on a 1 m arm.
pub const DEFAULT_TOLERANCE: f32 = 1e-4;
/// Default most iterations per frame; FABRIK usually needs far fewer.
pub const DEFAULT_MAX_ITERATIONS: u32 = 64;

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FabrikOptions {
    /// Stop when every effector is within `tolerance × reach` of its target.
    pub tolerance: f32,
    /// Most forward + backward passes per frame.
    pub max_iterations: u32,
    /// Keep each elbow/knee in the plane it had in the input pose unless
    /// the target forces otherwise (its input position is the pole point).
    pub bend_plane: bool,
    /// Fast mode ([`FABRIK_FAST`]): within 1e-4 of the chain's reach of
    /// the exact solve, not bit-identical to it.
    pub fast: bool,
    /// Keep the rig's joint limits ([`Rig::limits`]) in the solve; a
    /// limited joint and its neighbours then keep no bend plane (the hinge
    /// is the bend plane).
    pub limits: bool,
    /// Most restarts of a limited solve that stalls short of its targets
    /// (see [`crate::tools::fabrik_restart`]); 0: none.
    pub restarts: u32,
}

impl Default for FabrikOptions {
    fn default() -> Self {
        Self {
            tolerance: DEFAULT_TOLERANCE,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            bend_plane: true,
            fast: false,
            limits: true,
            restarts: DEFAULT_RESTARTS,
        }
    }
}

impl FabrikOptions {
    /// The kernel's parameters for a tree of `joints` joints.
    pub fn params(&self, joints: usize) -> FabrikParams {
        FabrikParams {
            joints: joints as u32,
            max_iterations: self.max_iterations,
            tolerance: self.tolerance,
            flags: if self.fast { FABRIK_FAST } else { 0 },
        }
    }
}

/// World targets of one end controller, one per frame of the interval.
#[derive(Clone, Debug, PartialEq)]
pub struct EffectorTargets {
    /// The end controller (one of the tree's ends).
    pub controller: usize,
    /// Target at each frame, starting at the interval's first frame.
    pub targets: Vec<Vec3>,
}

/// Why an interval cannot be solved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FabrikError {
    /// The chains could not be read from the rig.
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// The kernel run failed (inconsistent batch or backend failure).
    #[error(transparent)]
    Run(#[from] RunError),
    /// Writing keys failed (a non-finite rotation).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Targets were given for a controller that does not end a chain.
    #[error("controller `{name}` is not an end of the chain tree")]
    NotAnEnd {
        /// Its name.
        name: String,
    },
    /// Target lists of different lengths, or none at all.
    #[error("targets of `{name}` cover {found} frames, expected {expected}")]
    FrameCount {
        /// The end controller.
        name: String,
        /// Frames of the interval.
        expected: usize,
        /// Targets given.
        found: usize,
    },
    /// A target is NaN or infinite.
    #[error("target {frame} of `{name}` is not finite")]
    NonFiniteTarget {
        /// The end controller.
        name: String,
        /// Index of the frame in the interval.
        frame: usize,
    },
    /// Tolerance negative or not finite.
    #[error("tolerance {0} must be finite and non-negative")]
    Tolerance(f32),
    /// The outputs given to [`FabrikProblem::finish`] do not match the batch.
    #[error("expected {expected} output rows, got {found}")]
    OutputSize {
        /// Rows the batch writes.
        expected: usize,
        /// Rows given.
        found: usize,
    },
    /// The backend rejected the batch (`FABRIK_BAD_BATCH`).
    #[error("the kernel flagged frame {frame} of the batch as malformed")]
    Rejected {
        /// Index of the frame in the interval.
        frame: usize,
    },
}

/// Frames × one chain tree as a kernel batch, with what is needed to turn
/// the solved positions back into rotations.
#[derive(Clone, Debug)]
pub struct FabrikProblem {
    /// The chains.
    pub tree: ChainTree,
    /// First frame of the interval.
    pub first_frame: i32,
    /// The input pose at each frame (clip + layers).
    pub poses: Vec<Pose>,
    /// Kernel parameters.
    pub params: FabrikParams,
    /// Kernel table (the tree's shape).
    pub links: Vec<FabrikLink>,
    /// Kernel items: [`FabrikProblem::stride`] rows per frame, the tree's
    /// joints then one frame row per limited joint.
    pub items: Vec<FabrikJoint>,
    /// The limited joints: `(joint, its child joint, limit)`.
    limited: Vec<(usize, usize, JointLimit)>,
    /// Most restarts of a stalled frame.
    restarts: u32,
}

/// The tree joints whose controller has a limit in `rig` and exactly one
/// child in the tree (the bone the limit bounds).
fn limited_joints(rig: &Rig, tree: &ChainTree) -> Vec<(usize, usize, JointLimit)> {
    (0..tree.len())
        .filter_map(|k| {
            let limit = rig.limit(tree.controllers()[k])?;
            let mut kids = tree.children(k);
            match (kids.next(), kids.next()) {
                (Some(c), None) => Some((k, c, *limit)),
                _ => None,
            }
        })
        .collect()
}

/// The kernel table: the tree's shape with `limited` joints made hinges
/// or cones reading frame rows after the tree's joints (no bend plane on a
/// limited bone's ends).
fn limited_links(
    tree: &ChainTree,
    bend_plane: bool,
    limited: &[(usize, usize, JointLimit)],
) -> Vec<FabrikLink> {
    let mut links = tree.links(bend_plane);
    for (n, &(k, c, limit)) in limited.iter().enumerate() {
        let frame = (tree.len() + n) as u32;
        let parent = links[k].parent;
        let effector = links[k].flags & LINK_EFFECTOR;
        links[k] = match limit {
            JointLimit::Hinge { min, max, .. } => FabrikLink::hinge(
                parent,
                frame,
                f64::from(min).to_radians(),
                f64::from(max).to_radians(),
            ),
            JointLimit::Cone { angle, twist, .. } => {
                FabrikLink::cone(parent, frame, f64::from(angle).to_radians())
                    .with_twist(f64::from(twist.unwrap_or(0.0)).to_radians())
            }
        };
        links[k].flags |= effector;
        let ends = [Some(k), tree.parents()[k], Some(c)];
        for q in ends.into_iter().flatten() {
            links[q].flags &= !LINK_POLE;
        }
    }
    let frames = limited.len();
    links.extend(std::iter::repeat_n(FabrikLink::new(FABRIK_ROOT, 0), frames));
    links
}

impl FabrikProblem {
    /// Samples `clip` (with `layers`) at frames `first_frame..first_frame + n`
    /// (`n`: the targets' length) and builds the batch. Ends without
    /// targets are pinned where the input pose has them, so a chain edited
    /// earlier keeps its trajectory while another one moves.
    pub fn new(
        rig: &Rig,
        clip: &Clip,
        layers: &[Layer],
        tree: ChainTree,
        targets: &[EffectorTargets],
        first_frame: i32,
        options: &FabrikOptions,
    ) -> Result<Self, FabrikError> {
        let frames = targets.first().map_or(1, |t| t.targets.len());
        let poses = (0..frames)
            .map(|f| clip.sample_layered(rig, layers, (first_frame + f as i32) as f32))
            .collect();
        Self::from_poses(rig, poses, tree, targets, first_frame, options)
    }

    /// The batch for given input poses, one per frame (a pose tool's
    /// single pose, or frames sampled by [`FabrikProblem::new`]); every
    /// end's target list must cover `poses.len()` frames.
    pub fn from_poses(
        rig: &Rig,
        poses: Vec<Pose>,
        tree: ChainTree,
        targets: &[EffectorTargets],
        first_frame: i32,
        options: &FabrikOptions,
    ) -> Result<Self, FabrikError> {
        if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
            return Err(FabrikError::Tolerance(options.tolerance));
        }
        let frames = poses.len();
        let mut by_joint: Vec<Option<&[Vec3]>> = vec![None; tree.len()];
        for t in targets {
            let name = rig.names().get(t.controller).cloned().unwrap_or_default();
            let joint = tree
                .joint_of(t.controller)
                .filter(|j| tree.ends().contains(j))
                .ok_or_else(|| FabrikError::NotAnEnd { name: name.clone() })?;
            if t.targets.len() != frames {
                return Err(FabrikError::FrameCount {
                    name,
                    expected: frames,
                    found: t.targets.len(),
                });
            }
            if let Some(frame) = t.targets.iter().position(|v| !v.is_finite()) {
                return Err(FabrikError::NonFiniteTarget { name, frame });
            }
            by_joint[joint] = Some(&t.targets);
        }
        let limited = if options.limits {
            limited_joints(rig, &tree)
        } else {
            Vec::new()
        };
        let links = limited_links(&tree, options.bend_plane, &limited);
        let mut items = Vec::with_capacity(frames * links.len());
        for (f, pose) in poses.iter().enumerate() {
            let world = pose.world_positions(rig);
            for (j, &c) in tree.controllers().iter().enumerate() {
                let p = world[c];
                // Effectors aim at their target; pole joints at their own
                // input position (bend-plane preservation); others unused.
                let target = by_joint[j].map_or(p, |t| t[f]);
                items.push(FabrikJoint {
                    position: p.to_array(),
                    target: target.to_array(),
                });
            }
            for &(k, c, limit) in &limited {
                let (ck, cc) = (tree.controllers()[k], tree.controllers()[c]);
                let rest_world = pose.parent_world(rig, ck) * rig.rest(ck).to_mat4();
                let (rest, axis) = limit.world_frame(&rest_world, pose.local[cc].translation);
                items.push(FabrikJoint {
                    position: rest.to_array(),
                    target: axis.to_array(),
                });
            }
        }
        Ok(Self {
            params: options.params(links.len()),
            tree,
            first_frame,
            poses,
            links,
            items,
            limited,
            restarts: options.restarts,
        })
    }

    /// Runs the batch through `runner`, restarting the frames that stall
    /// short of their targets ([`run_with_restarts`]).
    pub fn run<R: Runner>(&self, runner: &mut R) -> Result<Vec<FabrikOut>, FabrikError> {
        let mut outs = vec![FabrikOut::default(); self.output_len()];
        self.run_into(runner, &mut outs)?;
        Ok(outs)
    }

    /// [`FabrikProblem::run`] into `outs` ([`FabrikProblem::output_len`]
    /// rows); fails on a frame the kernel rejected. Returns where the
    /// first solve ran and how many frames kept a restart.
    pub fn run_into<R: Runner>(
        &self,
        runner: &mut R,
        outs: &mut [FabrikOut],
    ) -> Result<(Ran, usize), FabrikError> {
        let ran = run_with_restarts(
            runner,
            &self.params,
            &self.links,
            &self.items,
            self.restarts,
            &[self.frames()],
            outs,
        )?;
        match outs
            .chunks_exact(self.stride())
            .position(|rows| rows[0].iterations == FABRIK_BAD_BATCH)
        {
            Some(frame) => Err(FabrikError::Rejected { frame }),
            None => Ok(ran),
        }
    }

    /// Rows per frame: the tree's joints, then the limited joints' frames.
    pub fn stride(&self) -> usize {
        self.links.len()
    }

    /// The limited joints of the batch, `(joint, child joint)` in tree
    /// indices, with their limits.
    pub fn limited(&self) -> &[(usize, usize, JointLimit)] {
        &self.limited
    }

    /// Most restarts of a stalled frame ([`FabrikOptions::restarts`]).
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Sets the most restarts of a stalled frame (a host comparing).
    pub fn set_restarts(&mut self, restarts: u32) {
        self.restarts = restarts;
    }

    /// Frames in the interval.
    pub fn frames(&self) -> usize {
        self.poses.len()
    }

    /// Moves the target of tree joint `joint` at frame `frame` of the
    /// interval (a host moving an end without rebuilding the batch);
    /// out-of-range indices change nothing.
    pub fn set_target(&mut self, frame: usize, joint: usize, target: Vec3) {
        let stride = self.stride();
        if joint < self.tree.len() {
            if let Some(item) = self.items.get_mut(frame * stride + joint) {
                item.target = target.to_array();
            }
        }
    }

    /// Output rows the kernel writes for this batch.
    pub fn output_len(&self) -> usize {
        self.items.len()
    }

    /// Turns the kernel's outputs into new local rotations, frame by frame.
    pub fn finish(&self, rig: &Rig, outs: &[FabrikOut]) -> Result<FabrikEdit, FabrikError> {
        let j = self.tree.len();
        if outs.len() != self.items.len() {
            return Err(FabrikError::OutputSize {
                expected: self.items.len(),
                found: outs.len(),
            });
        }
        let rotated: Vec<usize> = (0..j)
            .filter(|&k| self.tree.children(k).next().is_some())
            .map(|k| self.tree.controllers()[k])
            .collect();
        let mut rotations = vec![Vec::with_capacity(self.frames()); rotated.len()];
        let mut iterations = Vec::with_capacity(self.frames());
        let mut solved = Vec::with_capacity(self.frames());
        let frames = outs.chunks_exact(self.stride());
        for (f, (pose, rows)) in self.poses.iter().zip(frames).enumerate() {
            if rows[0].iterations == FABRIK_BAD_BATCH {
                return Err(FabrikError::Rejected { frame: f });
            }
            let positions: Vec<Vec3> = rows[..j].iter().map(|o| Vec3::from(o.position)).collect();
            let new_pose = pose_from_positions(rig, pose, &self.tree, &positions);
            for (r, &c) in rotations.iter_mut().zip(&rotated) {
                r.push(new_pose.local[c].rotation);
            }
            iterations.push(rows[0].iterations);
            solved.push(positions);
        }
        Ok(FabrikEdit {
            first_frame: self.first_frame,
            controllers: rotated,
            rotations,
            old_rotations: self
                .poses
                .iter()
                .map(|p| p.local.iter().map(|t| t.rotation).collect())
                .collect(),
            iterations,
            solved,
        })
    }
}

/// New rotations of an edit interval (see [`FabrikProblem::finish`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FabrikEdit {
    /// First frame of the interval.
    pub first_frame: i32,
    /// Controllers whose rotation changed (every joint with a child joint).
    pub controllers: Vec<usize>,
    /// `rotations[k][f]`: new local rotation of `controllers[k]` at frame `f`.
    pub rotations: Vec<Vec<Quat>>,
    /// Input local rotations, `[frame][controller]` (for layers).
    old_rotations: Vec<Vec<Quat>>,
    /// Iterations the kernel ran at each frame.
    pub iterations: Vec<u32>,
    /// Solved joint positions at each frame, by joint.
    pub solved: Vec<Vec<Vec3>>,
}

impl FabrikEdit {
    /// A copy of `base` whose rotated controllers get one key per frame of
    /// the interval (keys outside it are kept).
    pub fn to_clip(&self, base: &Clip) -> Result<Clip, ModelError> {
        let mut clip = base.clone();
        for (&c, rots) in self.controllers.iter().zip(&self.rotations) {
            let keys = rots.iter().enumerate().map(|(f, &q)| RotationKey {
                frame: (self.first_frame + f as i32) as f32,
                value: q,
            });
            let track = clip.track_mut(c);
            match &mut track.rotation {
                Some(r) => {
                    for k in keys {
                        r.set_key(k)?;
                    }
                }
                None => track.rotation = Some(RotationTrack::new(keys.collect())?),
            }
        }
        Ok(clip)
    }

    /// An additive layer holding the edit as rotation offsets (`old⁻¹·new`,
    /// applied after the base as [`Layer`] does), for the frames solved.
    pub fn to_layer(&self, name: &str) -> Result<Layer, ModelError> {
        let mut layer = Layer::new(name);
        for (&c, rots) in self.controllers.iter().zip(&self.rotations) {
            let keys = rots
                .iter()
                .zip(&self.old_rotations)
                .enumerate()
                .map(|(f, (&q, old))| RotationKey {
                    frame: (self.first_frame + f as i32) as f32,
                    value: (old[c].inverse() * q).normalize(),
                })
                .collect();
            layer.track_mut(c).rotation = Some(RotationTrack::new(keys)?);
        }
        Ok(layer)
    }
}

/// Builds, solves through `runner` and finishes an interval.
#[allow(clippy::too_many_arguments)]
pub fn solve<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    clip: &Clip,
    layers: &[Layer],
    tree: ChainTree,
    targets: &[EffectorTargets],
    first_frame: i32,
    options: &FabrikOptions,
) -> Result<FabrikEdit, FabrikError> {
    let problem = FabrikProblem::new(rig, clip, layers, tree, targets, first_frame, options)?;
    let outs = problem.run(runner)?;
    problem.finish(rig, &outs)
}

/// The rotation that best takes each `from` vector onto its `to` vector:
/// the minimal arc for one pair (no twist about the bone); for several
/// (a sub-base whose children are rigid to it) the least-squares fit,
/// found by the iterative polar method of Müller et al. (2016) from the
/// arc of the summed vectors.
pub fn best_rotation(pairs: &[(Vec3, Vec3)]) -> Quat {
    let arc = |a: Vec3, b: Vec3| match (a.try_normalize(), b.try_normalize()) {
        (Some(a), Some(b)) => Quat::from_rotation_arc(a, b),
        _ => Quat::IDENTITY,
    };
    let useful = || {
        pairs
            .iter()
            .filter(|(a, b)| a.length_squared() > 0.0 && b.length_squared() > 0.0)
    };
    let mut first_two = useful();
    match (first_two.next(), first_two.next()) {
        (None, _) => Quat::IDENTITY,
        (Some((a, b)), None) => arc(*a, *b),
        _ => {
            let sum_a = useful().map(|p| p.0.normalize()).sum::<Vec3>();
            let sum_b = useful().map(|p| p.1.normalize()).sum::<Vec3>();
            let mut q = arc(sum_a, sum_b);
            // Covariance A = Σ b ⊗ a (columns: Σ b * a.x, …).
            let mut cols = [Vec3::ZERO; 3];
            for (a, b) in useful() {
                let (a, b) = (a.normalize(), b.normalize());
                cols[0] += b * a.x;
                cols[1] += b * a.y;
                cols[2] += b * a.z;
            }
            for _ in 0..32 {
                let r = Mat3::from_quat(q);
                let num =
                    r.x_axis.cross(cols[0]) + r.y_axis.cross(cols[1]) + r.z_axis.cross(cols[2]);
                let den = (r.x_axis.dot(cols[0]) + r.y_axis.dot(cols[1]) + r.z_axis.dot(cols[2]))
                    .abs()
                    + 1e-9;
                let omega = num / den;
                let w = omega.length();
                if w < 1e-9 {
                    break;
                }
                q = (Quat::from_axis_angle(omega / w, w) * q).normalize();
            }
            q
        }
    }
}

/// Storage [`pose_from_positions_into`] reuses between calls.
#[derive(Clone, Debug, Default)]
pub struct PoseScratch {
    pairs: Vec<(Vec3, Vec3)>,
}

/// The pose whose chain joints lie at `positions` (by joint), obtained by
/// rotating each joint's controller, parents first, so that its child
/// joints land where they were solved (aimed from where the controller
/// actually is). Only rotations change, so every bone keeps its length;
/// controllers off the chain ride along rigidly.
pub fn pose_from_positions(rig: &Rig, pose: &Pose, tree: &ChainTree, positions: &[Vec3]) -> Pose {
    let mut out = Pose { local: Vec::new() };
    pose_from_positions_into(
        rig,
        pose,
        tree,
        positions,
        &mut PoseScratch::default(),
        &mut out,
    );
    out
}

/// [`pose_from_positions`] into `out`, reusing `out`'s and `scratch`'s
/// storage: allocates nothing once they have grown to the rig's size.
/// Only the matrices on the chain are formed (a joint's parent, itself
/// and the path down to its child joints), not the whole rig's.
pub fn pose_from_positions_into(
    rig: &Rig,
    pose: &Pose,
    tree: &ChainTree,
    positions: &[Vec3],
    scratch: &mut PoseScratch,
    out: &mut Pose,
) {
    out.local.clear();
    out.local
        .extend((0..rig.len()).map(|i| pose.local_of(rig, i)));
    for j in 0..tree.len() {
        if tree.children(j).next().is_none() {
            continue;
        }
        let c = tree.controllers()[j];
        let parent = out.parent_world(rig, c);
        let own = parent * out.local_of(rig, c).to_mat4();
        let origin = own.w_axis.truncate();
        scratch.pairs.clear();
        for k in tree.children(j) {
            let Some(&want) = positions.get(k) else {
                continue;
            };
            // The child joint's world matrix, from `c` down.
            let mut below = Mat4::IDENTITY;
            let mut x = tree.controllers()[k];
            while x != c {
                below = out.local_of(rig, x).to_mat4() * below;
                match rig.parent(x) {
                    Some(p) => x = p,
                    None => break,
                }
            }
            let now = (own * below).w_axis.truncate();
            scratch.pairs.push((now - origin, want - origin));
        }
        out.rotate_under(rig, &parent, c, best_rotation(&scratch.pairs));
        if let Some(roll) = frame_roll(rig, tree, positions, pose, out, j) {
            out.rotate_under(rig, &parent, c, roll);
        }
    }
}

/// The roll about the bone out of tree joint `j` into its one child `k`
/// that brings the frame of `k`'s limit, as `out` (`j` already turned onto
/// its bone) carries it, onto the frame the kernel solved in: the input's
/// frame turned straight onto that bone — the kernel turns a limited
/// joint's frame by the minimal rotation of the bone into it, where a
/// rotation hierarchy composes the turns of every bone above (an elbow's
/// frame turns with the collar too) — and, for a hinge below a cone with a
/// twist, rolled by the kernel's rule ([`hinge_twist`]). A hinge is
/// matched by its axis, a cone by its rest direction. `None` where `k` is
/// not limited or has no one child (`input`: the pose solved from).
fn frame_roll(
    rig: &Rig,
    tree: &ChainTree,
    positions: &[Vec3],
    input: &Pose,
    out: &Pose,
    j: usize,
) -> Option<Quat> {
    let only = |k: usize| {
        let mut kids = tree.children(k);
        match (kids.next(), kids.next()) {
            (Some(c), None) => Some(c),
            _ => None,
        }
    };
    let k = only(j)?;
    let end = only(k)?;
    let [cj, ck, ce] = [j, k, end].map(|i| tree.controllers()[i]);
    let limit = rig.limit(ck)?;
    let at = |i: usize| positions.get(i).copied();
    let v = (at(k)? - at(j)?).try_normalize()?;
    let world = |pose: &Pose, c: usize| {
        (pose.parent_world(rig, c) * pose.local_of(rig, c).to_mat4())
            .w_axis
            .truncate()
    };
    let u = (world(input, ck) - world(input, cj)).try_normalize()?;
    let frame = |pose: &Pose| {
        let rest_world = pose.parent_world(rig, ck) * rig.rest(ck).to_mat4();
        let (r, h) = limit.world_frame(&rest_world, pose.local_of(rig, ce).translation);
        let (r, h) = limit_frame_basis(r.to_array(), h.to_array());
        (Vec3::from(r), Vec3::from(h))
    };
    let turn = Quat::from_rotation_arc(u, v);
    let (r, h) = frame(input);
    let (mut r, mut h) = (turn * r, turn * h);
    if let (
        JointLimit::Hinge { .. },
        Some(&JointLimit::Cone {
            angle,
            twist: Some(twist),
            ..
        }),
    ) = (limit, rig.limit(cj))
    {
        let d = (at(end)? - at(k)?).try_normalize()?;
        let cone = FabrikLink::cone(0, 0, f64::from(angle).to_radians())
            .with_twist(f64::from(twist).to_radians());
        let (cos, sin) = hinge_twist(d.to_array(), v.to_array(), h.to_array(), &cone);
        let roll = Quat::from_axis_angle(v, sin.atan2(cos));
        (r, h) = (roll * r, roll * h);
    }
    let (now_r, now_h) = frame(out);
    let (from, to) = match limit {
        JointLimit::Hinge { .. } => (now_h, h),
        JointLimit::Cone { .. } => (now_r, r),
    };
    let across = |x: Vec3| (x - v * v.dot(x)).try_normalize();
    let (a, b) = (across(from)?, across(to)?);
    Some(Quat::from_axis_angle(v, v.dot(a.cross(b)).atan2(a.dot(b))))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn minimal_rotation_keeps_the_twist() {
        let a = Vec3::new(1.0, 0.2, 0.0);
        let b = Vec3::new(0.1, 1.0, 0.3);
        let q = best_rotation(&[(a, b)]);
        assert!(
            (q * a.normalize()).abs_diff_eq(b.normalize(), 1e-6),
            "aligns"
        );
        let (axis, _) = q.to_axis_angle();
        assert!(axis.dot(a).abs() < 1e-5, "no twist about the bone");
    }

    #[test]
    fn several_pairs_fit_a_rigid_rotation() {
        let truth = Quat::from_euler(glam::EulerRot::YXZ, 0.4, -0.3, 0.9);
        let from = [Vec3::X, Vec3::new(0.0, 1.0, 0.5), Vec3::new(-1.0, 0.2, 0.1)];
        let pairs: Vec<_> = from.iter().map(|&a| (a, truth * a)).collect();
        let q = best_rotation(&pairs);
        assert!(q.dot(truth).abs() > 1.0 - 1e-6, "{q} vs {truth}");
    }
}
