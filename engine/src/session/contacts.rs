//! Contacts in the session (docs/contacts.md): one trajectory edit, or one
//! line-of-action pose, on a character with its contacts held, committed
//! to every character it moved.

use super::Character as Loaded;
use super::{check_frame, Session, SessionError, TrajectoryEdit};
use crate::model::camera::Camera;
use crate::model::clip::Clip;
use crate::model::pose::Pose;
use crate::tools::contact::{edit_with_contacts, Character, Contact};
use crate::tools::contact_pose::hold_contacts_in_pose;
use crate::tools::contact_spec::ContactSpec;
use crate::tools::hold::Holds;
use crate::tools::pose_steps::{PoseSteps, Step};
use crate::tools::sketch_pose::SketchOptions;
use croquis_reference::kernel::Runner;
use glam::Vec2;

/// What [`Session::commit_with_contacts`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactCommit {
    /// The characters whose clips changed (the edited one first), each
    /// with one new entry on its own undo stack.
    pub moved: Vec<usize>,
    /// Per contact: the largest distance between the held end and where
    /// the contact holds it, in the committed clips.
    pub contact_error: Vec<f32>,
}

impl<R: Runner> Session<R> {
    /// Contacts as a host writes them (docs/contacts.md): a JSON list of
    /// `{"character", "controller", "to", "frames", "mode"}` objects,
    /// characters by session handle, controllers by name.
    pub fn contacts_from_json(&self, json: &str) -> Result<Vec<Contact>, SessionError> {
        let specs: Vec<ContactSpec<usize>> =
            serde_json::from_str(json).map_err(|e| SessionError::ContactSpec(e.to_string()))?;
        specs
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                spec.resolve(|&c| Ok(c), |c| self.rig(c).ok())
                    .map_err(|what| SessionError::ContactSpec(format!("contact {i}: {what}")))
            })
            .collect()
    }

    /// Solves `edit` on `character` with `contacts` held (their character
    /// indices are the session's handles, their rigs placed as loaded) and
    /// commits the clip of every character it moved: the clips
    /// `croquis trajectory --scene` writes. Contacts move chains, so the
    /// edit needs its follow options. On an error nothing changes; a
    /// preview in progress is dropped either way.
    pub fn commit_with_contacts(
        &mut self,
        character: usize,
        edit: &TrajectoryEdit,
        contacts: &[Contact],
    ) -> Result<ContactCommit, SessionError> {
        self.preview = None;
        self.character(character)?;
        let follow = edit.follow.as_ref().ok_or_else(|| {
            SessionError::Setup("contacts move chains: give the edit its follow options".into())
        })?;
        let characters = placed(&self.characters);
        let solved = edit_with_contacts(
            &mut self.runner,
            &characters,
            character,
            &edit.request,
            follow,
            contacts,
        )?;
        let mut moved: Vec<usize> = Vec::new();
        for (i, result) in solved.solved.into_iter().enumerate() {
            if let Some(result) = result {
                self.push_edit(i, result.clip);
                moved.push(i);
            }
        }
        // The edited character is solved first; say so in the order too.
        moved.sort_by_key(|&i| i != character);
        Ok(ContactCommit {
            moved,
            contact_error: solved.contact_error,
        })
    }
}

/// What [`Session::pose_line_with_contacts`] did.
#[derive(Clone, Debug)]
pub struct PoseContactCommit {
    /// What the line posed.
    pub step: Step,
    /// The characters keyed (the posed one first), each with one new
    /// entry on its own undo stack.
    pub moved: Vec<usize>,
    /// Per contact: the distance between its held end and where it is
    /// held at the frame, `None` for a contact off at the frame.
    pub contact_error: Vec<Option<f32>>,
    /// `(character, controller)` of each held end out of its chain's reach.
    pub out_of_reach: Vec<(usize, usize)>,
}

impl<R: Runner> Session<R> {
    /// Keys the pose a line of action draws at `frame` of `character` (as
    /// [`Session::pose_line`], starting from the clip) while the `contacts`
    /// that are on at `frame` hold other characters to it
    /// ([`hold_contacts_in_pose`]): `pose --scene`'s contacts for a host.
    /// Every character the line or a contact moved is keyed at `frame`,
    /// one edit each; grips are measured in the clips before the pose. On
    /// an error nothing changes. The next line starts afresh from the clip.
    #[allow(clippy::too_many_arguments)]
    pub fn pose_line_with_contacts(
        &mut self,
        character: usize,
        frame: f32,
        camera: &Camera,
        points: &[Vec2],
        options: &SketchOptions,
        holds: &Holds,
        contacts: &[Contact],
    ) -> Result<PoseContactCommit, SessionError> {
        check_frame(frame)?;
        self.character(character)?;
        let rig = self.characters[character].rig.clone();
        let mut steps = PoseSteps::new(self.characters[character].clip.sample(&rig, frame));
        let step = steps.step(&mut self.runner, &rig, camera, points, None, options, holds)?;
        let characters = placed(&self.characters);
        let mut poses: Vec<Pose> = characters
            .iter()
            .map(|c| c.clip.sample(c.rig, frame))
            .collect();
        poses[character] = steps.pose().clone();
        let held = hold_contacts_in_pose(&mut self.runner, &characters, poses, frame, contacts)?;
        let mut moved = vec![character];
        moved.extend((0..held.moved.len()).filter(|&c| held.moved[c] && c != character));
        let mut keyed = Vec::with_capacity(moved.len());
        for &c in &moved {
            let ch = &self.characters[c];
            let mut clip = Clip::clone(&ch.clip);
            clip.key_pose(&ch.rig, frame, &held.poses[c])?;
            keyed.push(clip);
        }
        for (&c, clip) in moved.iter().zip(keyed) {
            self.push_edit(c, clip);
        }
        Ok(PoseContactCommit {
            step,
            moved,
            contact_error: held.contact_error,
            out_of_reach: held.out_of_reach,
        })
    }
}

/// The session's characters as the contact tools take them: placed rigs
/// and committed clips.
fn placed(characters: &[Loaded]) -> Vec<Character<'_>> {
    characters
        .iter()
        .map(|c| Character {
            rig: &c.rig,
            clip: &c.clip,
        })
        .collect()
}
