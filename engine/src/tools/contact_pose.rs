//! Contacts held in a pose (report §3.3 at one frame): after a stroke
//! poses characters (`pose --scene`), every contact that is on at the
//! pose's frame brings its held end back to its leader, so posing one
//! character's arm drags the hand it holds along.
//!
//! The same contacts as a trajectory edit's ([`Contact`]), solved once
//! instead of per frame: each held character, after the characters it
//! holds on to, solves the chains above its held ends (stopped at the
//! nearest branch, as a held character's are in an edit) with FABRIK
//! through the runner, to the tolerance of a pin ([`HOLD_TOLERANCE`]).
//!
//! - **Follow**: the held end goes onto the leader's controller in the
//!   leader's pose as it is now (posed by the stroke, or held itself),
//!   plus the grip (their offset at the contact's first frame in the
//!   animations, as in an edit); a point contact goes onto the point.
//! - **Halfway**: the leader's controller first moves halfway towards
//!   where the held end is (less the grip), then the held end follows it,
//!   so both hands meet between where the pose put them.
//!
//! Contacts whose frames do not include the pose's frame are off and
//! leave their characters as posed.

use crate::model::pose::Pose;
use crate::tools::chain::{ChainOptions, ChainStop, ChainTree};
use crate::tools::contact::{
    check, grip, solve_order, Character, Contact, ContactError, ContactMode, ContactTo,
};
use crate::tools::fabrik::{
    pose_from_positions, EffectorTargets, FabrikError, FabrikOptions, FabrikProblem,
};
use crate::tools::hold::{HOLD_MAX_ITERATIONS, HOLD_TOLERANCE};
use crate::tools::trajectory::follow::chain_reach;
use croquis_reference::kernel::Runner;
use glam::Vec3;

/// A held end further than this × its chain's reach from its target is
/// reported out of reach: a hundred times the solve's tolerance, so an end
/// the solve stopped short of by rounding or the iteration cap is not.
pub const OUT_OF_REACH: f32 = 1e-4;

/// The poses once the contacts hold.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseContacts {
    /// Per character: its pose, moved where a contact held it.
    pub poses: Vec<Pose>,
    /// Per character: whether a contact moved it.
    pub moved: Vec<bool>,
    /// Per contact: the distance between the held end and where the
    /// contact holds it, `None` for a contact that is off at the frame.
    pub contact_error: Vec<Option<f32>>,
    /// `(character, controller)` of each end its chain could not bring to
    /// its target: the chain lies stretched towards it, as near as it can.
    pub out_of_reach: Vec<(usize, usize)>,
}

/// Holds `contacts` at `frame` on `poses` (one per character, as the
/// stroke left them); `characters` give the rigs and the animations the
/// grips are measured in. Every kernel runs through `runner`.
pub fn hold_contacts_in_pose<R: Runner>(
    runner: &mut R,
    characters: &[Character<'_>],
    mut poses: Vec<Pose>,
    frame: f32,
    contacts: &[Contact],
) -> Result<PoseContacts, ContactError> {
    if poses.len() != characters.len() {
        return Err(ContactError::PoseCount {
            poses: poses.len(),
            characters: characters.len(),
        });
    }
    check(characters, None, None, contacts)?;
    let on = |k: &Contact| (k.first as f32..=k.last as f32).contains(&frame);
    let active: Vec<Contact> = contacts.iter().copied().filter(on).collect();
    let mut moved = vec![false; characters.len()];
    for k in &active {
        if let (ContactMode::Halfway, ContactTo::Controller { character, .. }) = (k.mode, k.to) {
            moved[character] = true;
        }
    }
    let order = solve_order(moved, &active)?;
    let options = FabrikOptions {
        tolerance: HOLD_TOLERANCE,
        max_iterations: HOLD_MAX_ITERATIONS,
        ..FabrikOptions::default()
    };
    let mut moved = vec![false; characters.len()];
    let mut out_of_reach = Vec::new();
    for c in order {
        let targets = targets_of(characters, &poses, c, &active);
        if targets.is_empty() {
            continue;
        }
        let ch = characters[c];
        let ends: Vec<usize> = targets.iter().map(|t| t.controller).collect();
        let tree = ChainTree::new(
            ch.rig,
            &ends,
            &ChainOptions {
                stop: ChainStop::Branch,
            },
        )
        .map_err(FabrikError::from)?;
        let problem =
            FabrikProblem::from_poses(ch.rig, vec![poses[c].clone()], tree, &targets, 0, &options)?;
        let outs = problem.run(runner)?;
        let solved = problem.finish(ch.rig, &outs)?;
        let positions = &solved.solved[0];
        for t in &targets {
            let Some(j) = problem.tree.joint_of(t.controller) else {
                continue;
            };
            let reach = chain_reach(&problem.tree, positions, j);
            if positions[j].distance(t.targets[0]) > OUT_OF_REACH * reach {
                out_of_reach.push((c, t.controller));
            }
        }
        poses[c] = pose_from_positions(ch.rig, &problem.poses[0], &problem.tree, positions);
        moved[c] = true;
    }
    let contact_error = contacts
        .iter()
        .map(|k| {
            on(k).then(|| {
                let end = at(characters, &poses, k.character, k.controller);
                end.distance(hold_point(characters, &poses, k))
            })
        })
        .collect();
    Ok(PoseContacts {
        poses,
        moved,
        contact_error,
        out_of_reach,
    })
}

/// World position of character `c`'s `controller` in its current pose.
fn at(characters: &[Character<'_>], poses: &[Pose], c: usize, controller: usize) -> Vec3 {
    poses[c]
        .world_of(characters[c].rig, controller)
        .w_axis
        .truncate()
}

/// Where `k` holds its end: the leader's controller now plus the grip, or
/// the point.
fn hold_point(characters: &[Character<'_>], poses: &[Pose], k: &Contact) -> Vec3 {
    match k.to {
        ContactTo::Point(p) => p,
        ContactTo::Controller {
            character,
            controller,
        } => {
            at(characters, poses, character, controller)
                + grip(characters, k, character, controller)
        }
    }
}

/// The targets of character `c`'s ends: its held ends' hold points, and
/// for each halfway contact it leads, the midpoint between its controller
/// and the held end (less the grip); an end with several targets aims at
/// their mean.
fn targets_of(
    characters: &[Character<'_>],
    poses: &[Pose],
    c: usize,
    active: &[Contact],
) -> Vec<EffectorTargets> {
    let mut aims: Vec<(usize, Vec3)> = Vec::new();
    for k in active {
        if k.character == c {
            aims.push((k.controller, hold_point(characters, poses, k)));
        }
        if let (
            ContactMode::Halfway,
            ContactTo::Controller {
                character,
                controller,
            },
        ) = (k.mode, k.to)
        {
            if character == c {
                let held = at(characters, poses, k.character, k.controller)
                    - grip(characters, k, character, controller);
                let now = at(characters, poses, c, controller);
                aims.push((controller, (now + held) * 0.5));
            }
        }
    }
    let mut ends: Vec<usize> = aims.iter().map(|&(e, _)| e).collect();
    ends.sort_unstable();
    ends.dedup();
    ends.into_iter()
        .map(|end| {
            let mine: Vec<Vec3> = aims.iter().filter(|a| a.0 == end).map(|a| a.1).collect();
            EffectorTargets {
                controller: end,
                targets: vec![mine.iter().sum::<Vec3>() / mine.len() as f32],
            }
        })
        .collect()
}
