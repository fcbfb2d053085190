//! What stays put while a bodyline is posed: environment constraints
//! (report §2.4.2) and pinned controllers (§8).
//!
//! Posing turns the bodyline's controllers, and everything below them
//! rides along: the other leg swings when the pelvis turns, a hand posed
//! by the previous line moves with the chest. After the free pose,
//! [`hold`] brings each held controller back to where it was before,
//! with FABRIK (kernel 2, through the runner) on the few joints above it
//! that the bodyline does not pose, and gives it back its world rotation
//! (a planted foot stays flat).
//!
//! - A limb whose IK constraint is on ([`Holds::ik_limbs`], a
//!   `fabrik_effectors` key) keeps its FK end on the IK target, its
//!   position before the pose. Outside the bodyline this is the planted
//!   foot; inside it the limb was posed freely first, so the solve starts
//!   from the posed limb and its bend plane (the pole vector the report
//!   moves into the hip–knee–ankle plane): the knee keeps the line's
//!   shape as far as the target allows. The chain is the limb's own
//!   controllers.
//! - A pin ([`Holds::pins`]) keeps a controller that is not on the
//!   bodyline where it was; its chain climbs from it through controllers
//!   that are neither posed, held, separators nor branching (a branch
//!   would drag its other children along).
//!
//! A target out of the chain's reach is reached as nearly as FABRIK can
//! ([`HeldController::distance`] says how near): the report's "when the
//! constraint allows".

use crate::model::pose::{rotation_of, Pose};
use crate::model::rig::Rig;
use crate::tools::chain::{ChainError, ChainOptions, ChainStop, ChainTree};
use crate::tools::fabrik::{
    pose_from_positions, EffectorTargets, FabrikError, FabrikOptions, FabrikProblem,
};
use crate::tools::fabrik_restart::DEFAULT_RESTARTS;
use croquis_reference::kernel::Runner;
use glam::{Quat, Vec3};

/// Tolerance of the hold solve, relative to the chain's reach: tighter
/// than a trajectory's, since a pin is meant not to move at all.
pub const HOLD_TOLERANCE: f32 = 1e-6;
/// Most FABRIK iterations of a hold solve.
pub const HOLD_MAX_ITERATIONS: u32 = 256;

/// What stays put while a bodyline is posed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Holds {
    /// Controllers kept where they are (§8), none of them on the bodyline.
    pub pins: Vec<usize>,
    /// Limbs (`fabrik_effectors` keys) whose IK constraint is on (§2.4.2).
    pub ik_limbs: Vec<String>,
    /// Pins set by default (a multi-step pose's earlier ends): kept where
    /// their chain allows, reported with `kept: false` where it does not,
    /// instead of failing.
    pub soft_pins: Vec<usize>,
}

impl Holds {
    /// Every limb of `rig` with an IK controller, constraint on.
    pub fn all_ik(rig: &Rig) -> Vec<String> {
        rig.fabrik_effectors()
            .iter()
            .filter(|(_, e)| e.ik_controller.is_some())
            .map(|(limb, _)| limb.clone())
            .collect()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.pins.is_empty() && self.ik_limbs.is_empty() && self.soft_pins.is_empty()
    }
}

/// Why the held controllers cannot be kept.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HoldError {
    /// A pin on the bodyline being posed: the line moves it.
    #[error(
        "`{name}` is pinned but on the bodyline being posed; unpin it or pose another bodyline"
    )]
    PinOnBodyline {
        /// The pinned controller.
        name: String,
    },
    /// A pin index past the rig's controllers.
    #[error("pin #{index} is not in the rig ({len} controllers)")]
    NoSuchPin {
        /// The index given.
        index: usize,
        /// Controllers in the rig.
        len: usize,
    },
    /// A pin the pose moves with no free joint above it to bring it back.
    #[error(
        "pinned `{name}` hangs from `{parent}`, which this pose moves, with no free joint in \
         between; unpin it, or pose in place"
    )]
    CannotHold {
        /// The pinned controller.
        name: String,
        /// Its parent.
        parent: String,
    },
    /// A limb named in `ik_limbs` that the rig does not declare.
    #[error("limb `{0}` has no fabrik_effectors entry (`croquis rig export` lists the rig's)")]
    UnknownLimb(String),
    /// A pin inside a limb whose IK constraint is on: the IK owns it.
    #[error(
        "`{name}` is pinned inside limb `{limb}`, whose IK constraint is on; use one or the other"
    )]
    PinInIkLimb {
        /// The pinned controller.
        name: String,
        /// The limb.
        limb: String,
    },
    /// The chain could not be built.
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// The solve failed.
    #[error(transparent)]
    Fabrik(#[from] FabrikError),
}

/// How one held controller came out.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldController {
    /// The controller.
    pub controller: usize,
    /// Its limb when held by an IK constraint, `None` for a pin.
    pub limb: Option<String>,
    /// Where it was before the pose (the target).
    pub target: Vec3,
    /// How far from the target the pose leaves it (0 when the pose did not
    /// move it).
    pub distance: f32,
    /// FABRIK iterations spent (0 when nothing moved).
    pub iterations: u32,
    /// False for a soft pin the pose moved with no free joint to bring it
    /// back.
    pub kept: bool,
    /// Whether the target was within the chain's reach: the place is kept
    /// to the solve's tolerance; otherwise `distance` is as near as the
    /// chain stretches.
    pub reached: bool,
}

impl HeldController {
    /// Whether the pose moved it at all (else nothing was solved).
    pub fn moved(&self) -> bool {
        self.iterations > 0 || self.distance > 0.0
    }
}

/// The pose with its held controllers back in place.
#[derive(Clone, Debug, PartialEq)]
pub struct Held {
    /// The pose.
    pub pose: Pose,
    /// One entry per held controller, in the order they were solved.
    pub held: Vec<HeldController>,
}

/// One controller to bring back, with the top of its chain.
struct Job {
    controller: usize,
    base: usize,
    limb: Option<String>,
    soft: bool,
}

/// Brings the controllers `holds` names back to their world transform in
/// `before` after `posed` moved them (see the module docs); `on_line`
/// are the controllers just posed.
pub fn hold<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    before: &Pose,
    posed: Pose,
    on_line: &[usize],
    holds: &Holds,
) -> Result<Held, HoldError> {
    let jobs = jobs(rig, on_line, holds)?;
    let world_before = before.world_matrices(rig);
    let options = FabrikOptions {
        tolerance: HOLD_TOLERANCE,
        max_iterations: HOLD_MAX_ITERATIONS,
        bend_plane: true,
        fast: false,
        limits: true,
        restarts: DEFAULT_RESTARTS,
    };
    let mut pose = posed;
    let mut held = Vec::with_capacity(jobs.len());
    for job in jobs {
        let c = job.controller;
        let target = world_before[c].w_axis.truncate();
        let now = pose.world_of(rig, c).w_axis.truncate();
        let mut entry = HeldController {
            controller: c,
            limb: job.limb,
            target,
            distance: 0.0,
            iterations: 0,
            kept: true,
            reached: true,
        };
        // Recomputing a world position along another product order can
        // differ by a few ulps: that is not a move.
        if now.distance(target) <= 4.0 * f32::EPSILON * target.length().max(1.0) {
            held.push(entry);
            continue;
        }
        if job.base == c && job.soft {
            entry.distance = now.distance(target);
            entry.kept = false;
            entry.reached = false;
            held.push(entry);
            continue;
        }
        if job.base == c {
            let parent = rig.parent(c).map_or("", |p| rig.name(p));
            return Err(HoldError::CannotHold {
                name: rig.name(c).into(),
                parent: parent.into(),
            });
        }
        let tree = ChainTree::single(
            rig,
            c,
            &ChainOptions {
                stop: ChainStop::At(job.base),
            },
        )?;
        let targets = [EffectorTargets {
            controller: c,
            targets: vec![target],
        }];
        let problem = FabrikProblem::from_poses(rig, vec![pose], tree, &targets, 0, &options)?;
        let outs = problem.run(runner)?;
        let positions: Vec<Vec3> = outs.iter().map(|o| Vec3::from(o.position)).collect();
        pose = pose_from_positions(rig, &problem.poses[0], &problem.tree, &positions);
        restore_rotation(rig, &mut pose, c, rotation_of(&world_before[c]));
        let reach: f32 = (0..problem.tree.len())
            .filter_map(|j| {
                let p = problem.tree.parents()[j]?;
                Some(
                    Vec3::from(problem.items[j].position)
                        .distance(Vec3::from(problem.items[p].position)),
                )
            })
            .sum();
        entry.distance = pose.world_of(rig, c).w_axis.truncate().distance(target);
        entry.iterations = outs[0].iterations;
        entry.reached = entry.distance <= 1e-4 * reach.max(f32::MIN_POSITIVE);
        held.push(entry);
    }
    Ok(Held { pose, held })
}

/// The held controllers with their chains' tops, parents first so a
/// chain hanging below another is solved after it.
fn jobs(rig: &Rig, line: &[usize], holds: &Holds) -> Result<Vec<Job>, HoldError> {
    let on_line = |c: usize| line.contains(&c);
    let mut jobs = Vec::new();
    let mut ik_controllers = Vec::new();
    for limb in &holds.ik_limbs {
        let end = rig
            .fabrik_effectors()
            .get(limb)
            .and_then(|e| rig.index_of(&e.fk_controller))
            .ok_or_else(|| HoldError::UnknownLimb(limb.clone()))?;
        let members = rig.limb_controllers(limb);
        // The limb's top: the member of the end's path whose parent is not
        // in the limb (the hip for a leg).
        let base = std::iter::once(end)
            .chain(rig.ancestors(end))
            .take_while(|c| members.contains(c))
            .last()
            .unwrap_or(end);
        ik_controllers.extend(members.iter().map(|&c| (c, limb.clone())));
        jobs.push(Job {
            controller: end,
            base,
            limb: Some(limb.clone()),
            soft: false,
        });
    }
    let pinned = |c: usize| holds.pins.contains(&c) || holds.soft_pins.contains(&c);
    let in_ik = |c: usize| ik_controllers.iter().find(|(x, _)| *x == c);
    let soft = holds
        .soft_pins
        .iter()
        .filter(|&&c| {
            c < rig.len() && !on_line(c) && !holds.pins.contains(&c) && in_ik(c).is_none()
        })
        .map(|&c| (c, true));
    let explicit: Vec<(usize, bool)> = holds.pins.iter().map(|&c| (c, false)).collect();
    for (pin, soft) in explicit.into_iter().chain(soft) {
        if pin >= rig.len() {
            return Err(HoldError::NoSuchPin {
                index: pin,
                len: rig.len(),
            });
        }
        if on_line(pin) {
            return Err(HoldError::PinOnBodyline {
                name: rig.name(pin).into(),
            });
        }
        if let Some((_, limb)) = in_ik(pin) {
            return Err(HoldError::PinInIkLimb {
                name: rig.name(pin).into(),
                limb: limb.clone(),
            });
        }
        let mut base = pin;
        while let Some(p) = rig.parent(base) {
            let stops = on_line(p)
                || pinned(p)
                || rig.is_separator(p)
                || rig.children(p).len() > 1
                || in_ik(p).is_some();
            if stops {
                break;
            }
            base = p;
        }
        jobs.push(Job {
            controller: pin,
            base,
            limb: None,
            soft,
        });
    }
    jobs.sort_by_key(|j| j.controller);
    Ok(jobs)
}

/// Gives controller `c` the world rotation `want`.
fn restore_rotation(rig: &Rig, pose: &mut Pose, c: usize, want: Quat) {
    let parent = pose.parent_world(rig, c);
    let now = rotation_of(&(parent * pose.local_of(rig, c).to_mat4()));
    pose.rotate_under(rig, &parent, c, want * now.inverse());
}
