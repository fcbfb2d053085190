//! Contacts as a host gives them (docs/python.md): a list of dicts that
//! name controllers, read into the engine's [`Contact`]s.

use crate::errors::argument;
use croquis_engine::session::Session;
use croquis_engine::tools::contact::{Contact, ContactMode, ContactTo};
use pyo3::PyResult;
use serde::Deserialize;

/// One contact dict: the scene JSON's contact (docs/contacts.md) with
/// session handles for characters.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactDict {
    character: usize,
    controller: String,
    to: ToDict,
    frames: [i32; 2],
    #[serde(default)]
    mode: ContactMode,
}

/// `{"character", "controller"}` or `{"point"}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ToDict {
    character: Option<usize>,
    controller: Option<String>,
    point: Option<[f32; 3]>,
}

/// The contacts of `json` (a list of contact dicts), their controller
/// names looked up in the session's rigs.
pub(crate) fn parse(session: &Session, json: &str) -> PyResult<Vec<Contact>> {
    let dicts: Vec<ContactDict> =
        serde_json::from_str(json).map_err(|e| argument(format!("contacts: {e}")))?;
    let controller = |i: usize, character: usize, name: &str| -> PyResult<usize> {
        let rig = session
            .rig(character)
            .map_err(|e| argument(format!("contact {i}: {e}")))?;
        rig.require(name)
            .map_err(|e| argument(format!("contact {i}: {e}")))
    };
    dicts
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let to = match (&d.to.character, &d.to.controller, d.to.point) {
                (Some(c), Some(name), None) => ContactTo::Controller {
                    character: *c,
                    controller: controller(i, *c, name)?,
                },
                (None, None, Some(p)) => ContactTo::Point(p.into()),
                _ => {
                    return Err(argument(format!(
                        "contact {i}: `to` is {{\"character\", \"controller\"}} or {{\"point\"}}"
                    )))
                }
            };
            Ok(Contact {
                character: d.character,
                controller: controller(i, d.character, &d.controller)?,
                to,
                first: d.frames[0],
                last: d.frames[1],
                mode: d.mode,
            })
        })
        .collect()
}
