//! Contacts in the session (docs/contacts.md): one trajectory edit on a
//! character with its contacts held, committed to every character it moved.

use super::{Session, SessionError, TrajectoryEdit};
use crate::tools::contact::{edit_with_contacts, Character, Contact};
use crate::tools::contact_spec::ContactSpec;
use croquis_reference::kernel::Runner;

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
        let characters: Vec<Character<'_>> = self
            .characters
            .iter()
            .map(|c| Character {
                rig: &c.rig,
                clip: &c.clip,
            })
            .collect();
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
