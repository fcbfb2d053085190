//! Contacts between characters (report §3.3: two characters holding hands,
//! "IK constraints activated or deactivated dynamically"), without fusing
//! their rigs.
//!
//! A [`Contact`] pins one character's controller to another character's
//! controller, or to a world point (a prop), over a frame range of a
//! trajectory edit. [`edit_with_contacts`] makes the edit on one character
//! and solves every character a contact touches with the same batched
//! FABRIK kernel, each contact end an extra effector with per-frame
//! targets:
//!
//! - the edited character first: its edited ends aim at the stroke, its own
//!   contacts (a foot on a prop, a hand on a still character) are extra
//!   ends of the same tree;
//! - then each follower, once its leaders are solved: its contact end aims
//!   at where the leader's controller ends up in the leader's *keyed*
//!   clip, plus the grip (their offset at the contact's first frame), so
//!   the contact holds in what the animator plays back.
//!
//! [`ContactMode::Halfway`] is the report's second case: both hands meet
//! halfway between the stroke and where the follower's hand was. Before a
//! contact's range the follower keeps its animation; after it, its end
//! holds where the contact left it until the interval ends. Contact ends
//! are keyed at every frame of the interval (no RDP), so the contact holds
//! at every frame, not only at kept keys, and their trees solve to a tenth
//! of the solver's tolerance ([`CONTACT_TOLERANCE`]).

use crate::model::clip::Clip;
use crate::model::rig::Rig;
use crate::tools::chain::{ChainOptions, ChainStop, ChainTree};
use crate::tools::fabrik::{EffectorTargets, FabrikError, FabrikOptions, FabrikProblem};
use crate::tools::trajectory::follow::{FollowOptions, FollowPlan, FollowResult};
use crate::tools::trajectory::{edit, EditOutput, EditRequest, EditResult, TrajectoryError};
use croquis_reference::kernel::Runner;
use glam::Vec3;

/// A tree with contact ends solves to this fraction of the solver's
/// tolerance (1e-5 × its reach by default).
pub const CONTACT_TOLERANCE: f32 = 0.1;

/// How the two ends of a contact move.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactMode {
    /// The follower's end goes where the leader's goes (leader/follower).
    #[default]
    Follow,
    /// Both meet halfway between the stroke and the follower's own path;
    /// the leader must be the edited controller.
    Halfway,
}

/// What a contact holds on to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactTo {
    /// A controller of another character: `(character, controller)`.
    Controller {
        /// Index of the leading character.
        character: usize,
        /// Its controller.
        controller: usize,
    },
    /// A world point (a prop); the follower's end goes onto it.
    Point(Vec3),
}

/// One contact: `character`'s `controller` held to `to` over frames
/// `first..=last` (inside the edit interval).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Index of the following character.
    pub character: usize,
    /// Its controller that holds on (it needs a parent: it ends a chain).
    pub controller: usize,
    /// What it holds.
    pub to: ContactTo,
    /// First frame the contact is on.
    pub first: i32,
    /// Last frame the contact is on.
    pub last: i32,
    /// Leader/follower or halfway.
    pub mode: ContactMode,
}

/// One character of the scene: its placed rig (the scene placement in its
/// root parent) and the clip a contact may re-key.
#[derive(Clone, Copy, Debug)]
pub struct Character<'a> {
    /// The rig, placed in the scene.
    pub rig: &'a Rig,
    /// Its animation.
    pub clip: &'a Clip,
}

/// The edit and every character it moved.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactEdit {
    /// The translation edit of the edited character (targets, trails).
    pub edit: EditResult,
    /// Per character: its re-keyed clip and solve, `None` when nothing
    /// moved it.
    pub solved: Vec<Option<FollowResult>>,
    /// Per contact: the largest distance over its frames between the
    /// follower's end and where the contact holds it (leader + grip, or the
    /// point), in the keyed clips.
    pub contact_error: Vec<f32>,
}

/// Why contacts cannot be solved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ContactError {
    /// The edit itself failed.
    #[error(transparent)]
    Edit(#[from] TrajectoryError),
    /// A chain could not be built or solved.
    #[error(transparent)]
    Solve(#[from] FabrikError),
    /// A character or controller index past the scene's.
    #[error("contact {contact}: {what} is not in the scene")]
    NotInScene {
        /// Index of the contact.
        contact: usize,
        /// What was missing.
        what: String,
    },
    /// The contact's end is a root: there is no chain to carry it.
    #[error(
        "contact {contact}: `{name}` is a root; a contact end needs a parent (a chain to move)"
    )]
    RootEnd {
        /// Index of the contact.
        contact: usize,
        /// The controller.
        name: String,
    },
    /// The frame range ends before it starts.
    #[error("contact {contact}: frames {first}..={last} end before they start")]
    Reversed {
        /// Index of the contact.
        contact: usize,
        /// First frame asked for.
        first: i32,
        /// Last frame asked for.
        last: i32,
    },
    /// The frame range leaves the edit interval.
    #[error("contact {contact}: frames {first}..={last} must lie inside the edit interval {interval_first}..={interval_last}")]
    Frames {
        /// Index of the contact.
        contact: usize,
        /// First frame asked for.
        first: i32,
        /// Last frame asked for.
        last: i32,
        /// First frame of the edit.
        interval_first: i32,
        /// Last frame of the edit.
        interval_last: i32,
    },
    /// The follower is the controller the stroke drives.
    #[error("contact {contact}: `{name}` is the edited controller; the stroke already drives it (make it the leader)")]
    EditedEnd {
        /// Index of the contact.
        contact: usize,
        /// The controller.
        name: String,
    },
    /// A character holds on to itself.
    #[error(
        "contact {contact}: a character cannot hold its own controller (pin it to a point instead)"
    )]
    SameCharacter {
        /// Index of the contact.
        contact: usize,
    },
    /// Two contacts of one end overlap in time.
    #[error("contacts {a} and {b} hold `{name}` over overlapping frames")]
    Overlap {
        /// The earlier contact.
        a: usize,
        /// The later one.
        b: usize,
        /// The controller.
        name: String,
    },
    /// Halfway with a leader that is not the edited controller.
    #[error(
        "contact {contact}: halfway meets the leader's new place, so its leader must be a controller (in an edit, the edited one)"
    )]
    HalfwayLeader {
        /// Index of the contact.
        contact: usize,
    },
    /// A world point is NaN or infinite.
    #[error("contact {contact}: the point is not finite")]
    NonFinitePoint {
        /// Index of the contact.
        contact: usize,
    },
    /// A pose per character was expected.
    #[error("{poses} poses for {characters} characters")]
    PoseCount {
        /// Poses given.
        poses: usize,
        /// Characters in the scene.
        characters: usize,
    },
    /// Characters follow each other in a circle.
    #[error("contacts form a cycle between characters {0:?}: one of them must lead")]
    Cycle(Vec<usize>),
}

/// The trajectory edit `request` on `characters[edited]`, its chains
/// following (§5.5), and every contact held at every frame of the edit's
/// interval. Every kernel runs through `runner`.
pub fn edit_with_contacts<R: Runner>(
    runner: &mut R,
    characters: &[Character<'_>],
    edited: usize,
    request: &EditRequest,
    follow: &FollowOptions,
    contacts: &[Contact],
) -> Result<ContactEdit, ContactError> {
    let Some(lead) = characters.get(edited) else {
        return Err(ContactError::NotInScene {
            contact: 0,
            what: format!("edited character #{edited}"),
        });
    };
    if request.options.output == EditOutput::Layer {
        return Err(TrajectoryError::FollowNeedsClip.into());
    }
    let edit = edit(runner, lead.rig, lead.clip, &[], request)?;
    let interval = (
        edit.first_frame,
        edit.first_frame + edit.frame_count() as i32 - 1,
    );
    let edited_ends: Vec<usize> = edit.controllers.iter().map(|c| c.controller).collect();
    check(
        characters,
        Some((edited, &edited_ends)),
        Some(interval),
        contacts,
    )?;
    let mut moved = vec![false; characters.len()];
    moved[edited] = true;
    let order = solve_order(moved, contacts)?;

    let mut solved: Vec<Option<FollowResult>> = vec![None; characters.len()];
    for &c in &order {
        let ch = characters[c];
        let mut targets = if c == edited {
            halfway_targets(characters, edited, &edit, contacts)
        } else {
            Vec::new()
        };
        let mine: Vec<(usize, &Contact)> = contacts
            .iter()
            .enumerate()
            .filter(|(_, k)| k.character == c)
            .collect();
        let mut ends: Vec<usize> = mine.iter().map(|(_, k)| k.controller).collect();
        ends.sort_unstable();
        ends.dedup();
        for end in ends {
            let held: Vec<&Contact> = mine
                .iter()
                .map(|(_, k)| *k)
                .filter(|k| k.controller == end)
                .collect();
            targets.push(EffectorTargets {
                controller: end,
                targets: contact_targets(characters, &solved, ch, end, &held, interval),
            });
        }
        // A held character moves its limbs only (the nearest branching
        // ancestor or separator stops each chain).
        let chain = match c == edited {
            true => follow.chain,
            false => ChainOptions {
                stop: ChainStop::Branch,
            },
        };
        let ends: Vec<usize> = targets.iter().map(|t| t.controller).collect();
        let tree = ChainTree::new(ch.rig, &ends, &chain).map_err(FabrikError::from)?;
        // A held end is seen against the other hand, not against a stroke:
        // its tree solves tighter, and keeps a key per frame (no RDP).
        let (fabrik, rdp) = match mine.is_empty() {
            true => (follow.fabrik, follow.rdp_percent),
            false => (
                FabrikOptions {
                    tolerance: follow.fabrik.tolerance * CONTACT_TOLERANCE,
                    ..follow.fabrik
                },
                0.0,
            ),
        };
        let problem =
            FabrikProblem::new(ch.rig, ch.clip, &[], tree, &targets, interval.0, &fabrik)?;
        let plan = FollowPlan::from_problem(ch.rig, ch.clip, problem, targets, rdp);
        let outs = plan.run(runner)?;
        solved[c] = Some(plan.finish(&outs)?);
    }
    let contact_error = contacts
        .iter()
        .map(|k| contact_error(characters, &solved, k, interval))
        .collect();
    Ok(ContactEdit {
        edit,
        solved,
        contact_error,
    })
}

/// Refuses what cannot be solved, before any kernel runs. `edit` is the
/// edited character and its stroke-driven controllers (`None` for a pose,
/// where a halfway contact may lead from any controller); `interval` the
/// frames a contact must lie in (`None`: any frames, in order).
pub(crate) fn check(
    characters: &[Character<'_>],
    edit: Option<(usize, &[usize])>,
    interval: Option<(i32, i32)>,
    contacts: &[Contact],
) -> Result<(), ContactError> {
    let (edited, edited_ends) = edit.unwrap_or((usize::MAX, &[]));
    let (lo, hi) = interval.unwrap_or((i32::MIN, i32::MAX));
    let missing = |contact: usize, what: String| ContactError::NotInScene { contact, what };
    for (i, k) in contacts.iter().enumerate() {
        let ch = characters
            .get(k.character)
            .ok_or_else(|| missing(i, format!("character #{}", k.character)))?;
        if k.controller >= ch.rig.len() {
            return Err(missing(i, format!("controller #{}", k.controller)));
        }
        if ch.rig.parent(k.controller).is_none() {
            return Err(ContactError::RootEnd {
                contact: i,
                name: ch.rig.name(k.controller).into(),
            });
        }
        if k.character == edited && edited_ends.contains(&k.controller) {
            return Err(ContactError::EditedEnd {
                contact: i,
                name: ch.rig.name(k.controller).into(),
            });
        }
        if k.first > k.last {
            return Err(ContactError::Reversed {
                contact: i,
                first: k.first,
                last: k.last,
            });
        }
        if k.first < lo || k.last > hi {
            return Err(ContactError::Frames {
                contact: i,
                first: k.first,
                last: k.last,
                interval_first: lo,
                interval_last: hi,
            });
        }
        match k.to {
            ContactTo::Point(p) if !p.is_finite() => {
                return Err(ContactError::NonFinitePoint { contact: i })
            }
            ContactTo::Point(_) if k.mode == ContactMode::Halfway => {
                return Err(ContactError::HalfwayLeader { contact: i })
            }
            ContactTo::Point(_) => {}
            ContactTo::Controller {
                character,
                controller,
            } => {
                let leader = characters
                    .get(character)
                    .ok_or_else(|| missing(i, format!("character #{character}")))?;
                if controller >= leader.rig.len() {
                    return Err(missing(i, format!("controller #{controller}")));
                }
                if character == k.character {
                    return Err(ContactError::SameCharacter { contact: i });
                }
                let leads_the_edit = character == edited && edited_ends.contains(&controller);
                if k.mode == ContactMode::Halfway && edit.is_some() && !leads_the_edit {
                    return Err(ContactError::HalfwayLeader { contact: i });
                }
            }
        }
        for (j, other) in contacts.iter().enumerate().take(i) {
            let same_end = other.character == k.character && other.controller == k.controller;
            if same_end && other.first <= k.last && k.first <= other.last {
                return Err(ContactError::Overlap {
                    a: j,
                    b: i,
                    name: ch.rig.name(k.controller).into(),
                });
            }
        }
    }
    Ok(())
}

/// The characters to solve, each after the characters it follows: those
/// `moved` marks (the edited one) and every follower (a character that
/// only leads keeps its animation and is not solved).
pub(crate) fn solve_order(
    mut moved: Vec<bool>,
    contacts: &[Contact],
) -> Result<Vec<usize>, ContactError> {
    let count = moved.len();
    for k in contacts {
        moved[k.character] = true;
    }
    let leaders = |c: usize| {
        contacts
            .iter()
            .filter(move |k| k.character == c)
            .filter_map(|k| match k.to {
                ContactTo::Controller { character, .. } => Some(character),
                ContactTo::Point(_) => None,
            })
    };
    let mut order = Vec::new();
    let mut done = vec![false; count];
    while order.len() < moved.iter().filter(|&&m| m).count() {
        let ready: Vec<usize> = (0..count)
            .filter(|&c| moved[c] && !done[c])
            .filter(|&c| leaders(c).all(|l| !moved[l] || done[l]))
            .collect();
        if ready.is_empty() {
            let stuck = (0..count).filter(|&c| moved[c] && !done[c]).collect();
            return Err(ContactError::Cycle(stuck));
        }
        for c in ready {
            done[c] = true;
            order.push(c);
        }
    }
    Ok(order)
}

/// World position of `controller` at `frame` in `clip`.
pub(crate) fn position(rig: &Rig, clip: &Clip, controller: usize, frame: i32) -> Vec3 {
    clip.sample(rig, frame as f32)
        .world_of(rig, controller)
        .w_axis
        .truncate()
}

/// World position of `controller` at each frame of `interval` in `clip`.
fn path(rig: &Rig, clip: &Clip, controller: usize, interval: (i32, i32)) -> Vec<Vec3> {
    (interval.0..=interval.1)
        .map(|f| position(rig, clip, controller, f))
        .collect()
}

/// The follower's offset from the leader's `controller` at the contact's
/// first frame, in the animations before the edit.
pub(crate) fn grip(
    characters: &[Character<'_>],
    k: &Contact,
    leader: usize,
    controller: usize,
) -> Vec3 {
    let (l, f) = (characters[leader], characters[k.character]);
    position(f.rig, f.clip, k.controller, k.first) - position(l.rig, l.clip, controller, k.first)
}

/// The clip a character plays after the characters solved so far.
fn final_clip<'a>(
    characters: &[Character<'a>],
    solved: &'a [Option<FollowResult>],
    c: usize,
) -> &'a Clip {
    solved[c].as_ref().map_or(characters[c].clip, |s| &s.clip)
}

/// Where a contact holds its follower at each frame of the interval, from
/// the leaders' final clips; `None` outside its range. The grip is the
/// follower's offset from the leader at the contact's first frame, in the
/// animations before the edit.
fn hold_points(
    characters: &[Character<'_>],
    solved: &[Option<FollowResult>],
    k: &Contact,
    interval: (i32, i32),
) -> Vec<Option<Vec3>> {
    let leader = match k.to {
        ContactTo::Point(p) => vec![p; (interval.0..=interval.1).count()],
        ContactTo::Controller {
            character,
            controller,
        } => {
            let l = characters[character];
            let grip = grip(characters, k, character, controller);
            path(
                l.rig,
                final_clip(characters, solved, character),
                controller,
                interval,
            )
            .into_iter()
            .map(|p| p + grip)
            .collect()
        }
    };
    (interval.0..=interval.1)
        .zip(leader)
        .map(|(f, p)| (k.first..=k.last).contains(&f).then_some(p))
        .collect()
}

/// Per-frame targets of one follower end held by `held` (non-overlapping
/// contacts): its own path before the first, each contact's hold point
/// inside its range, the last hold point after a range.
fn contact_targets(
    characters: &[Character<'_>],
    solved: &[Option<FollowResult>],
    ch: Character<'_>,
    end: usize,
    held: &[&Contact],
    interval: (i32, i32),
) -> Vec<Vec3> {
    let mut targets = path(ch.rig, ch.clip, end, interval);
    let mut ranges: Vec<(i32, Vec<Option<Vec3>>)> = held
        .iter()
        .map(|k| (k.first, hold_points(characters, solved, k, interval)))
        .collect();
    ranges.sort_by_key(|(first, _)| *first);
    let mut last_hold = None;
    let mut next = 0;
    for (i, target) in targets.iter_mut().enumerate() {
        let frame = interval.0 + i as i32;
        while next < ranges.len() && ranges[next].0 <= frame {
            next += 1;
        }
        let current = next.checked_sub(1).and_then(|r| ranges[r].1[i]);
        if let Some(p) = current {
            last_hold = Some(p);
        }
        if let Some(p) = current.or(last_hold) {
            *target = p;
        }
    }
    targets
}

/// The edited ends' targets, each halfway contact pulling its leader's
/// target halfway towards the follower over the contact's range.
fn halfway_targets(
    characters: &[Character<'_>],
    edited: usize,
    edit: &EditResult,
    contacts: &[Contact],
) -> Vec<EffectorTargets> {
    let interval = (
        edit.first_frame,
        edit.first_frame + edit.frame_count() as i32 - 1,
    );
    let mut targets = edit.effector_targets();
    for k in contacts.iter().filter(|k| k.mode == ContactMode::Halfway) {
        let ContactTo::Controller {
            character,
            controller,
        } = k.to
        else {
            continue;
        };
        let Some(t) = targets
            .iter_mut()
            .find(|t| character == edited && t.controller == controller)
        else {
            continue;
        };
        let f = characters[k.character];
        let grip = grip(characters, k, character, controller);
        let own = path(f.rig, f.clip, k.controller, interval);
        for frame in k.first..=k.last {
            let i = (frame - interval.0) as usize;
            t.targets[i] = (t.targets[i] + own[i] - grip) * 0.5;
        }
    }
    targets
}

/// Largest distance over `k`'s range between the follower's end and its
/// hold point, in the final clips.
fn contact_error(
    characters: &[Character<'_>],
    solved: &[Option<FollowResult>],
    k: &Contact,
    interval: (i32, i32),
) -> f32 {
    let f = characters[k.character];
    let ends = path(
        f.rig,
        final_clip(characters, solved, k.character),
        k.controller,
        interval,
    );
    hold_points(characters, solved, k, interval)
        .into_iter()
        .zip(ends)
        .filter_map(|(hold, end)| hold.map(|h| h.distance(end)))
        .fold(0.0, f32::max)
}
