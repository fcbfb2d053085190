//! Contacts as files and hosts write them (docs/contacts.md): controllers
//! by name, characters by whatever the caller names them with (a scene
//! file's names, a session's handles), read into [`Contact`]s once, here.

use crate::model::rig::Rig;
use crate::tools::contact::{Contact, ContactMode, ContactTo};
use glam::Vec3;
use serde::Deserialize;

/// One contact: `character`'s `controller` holds `to` over `frames`
/// (inclusive). `C` names a character.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec<C> {
    /// The character that holds on.
    pub character: C,
    /// Its controller, by name.
    pub controller: String,
    /// What it holds.
    pub to: ContactToSpec<C>,
    /// `[first, last]`.
    pub frames: [i32; 2],
    /// Leader/follower (default) or halfway.
    #[serde(default)]
    pub mode: ContactMode,
}

/// `{"character", "controller"}` of another character, or `{"point"}`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactToSpec<C> {
    /// The leading character.
    pub character: Option<C>,
    /// Its controller, by name.
    pub controller: Option<String>,
    /// A world point instead.
    pub point: Option<[f32; 3]>,
}

impl<C> ContactSpec<C> {
    /// The contact, `character` giving a character's index and `rig` its
    /// rig; the message says what was wrong (an unknown name, a `to` that
    /// is neither form).
    pub fn resolve<'r>(
        &self,
        character: impl Fn(&C) -> Result<usize, String>,
        rig: impl Fn(usize) -> Option<&'r Rig>,
    ) -> Result<Contact, String> {
        let controller = |c: usize, name: &str| -> Result<usize, String> {
            let rig = rig(c).ok_or_else(|| format!("character #{c} is not in the scene"))?;
            rig.require(name).map_err(|e| e.to_string())
        };
        let to = match (&self.to.character, &self.to.controller, self.to.point) {
            (Some(who), Some(name), None) => {
                let c = character(who)?;
                ContactTo::Controller {
                    character: c,
                    controller: controller(c, name)?,
                }
            }
            (None, None, Some(p)) => ContactTo::Point(Vec3::from(p)),
            _ => {
                return Err(
                    "`to` is either {\"character\", \"controller\"} or {\"point\": [x, y, z]}"
                        .into(),
                )
            }
        };
        let c = character(&self.character)?;
        Ok(Contact {
            character: c,
            controller: controller(c, &self.controller)?,
            to,
            first: self.frames[0],
            last: self.frames[1],
            mode: self.mode,
        })
    }
}
