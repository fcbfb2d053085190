//! A scene file's `contacts` (docs/contacts.md), read for `trajectory
//! --scene` and `pose --scene`: names resolved against the scene, and each
//! contact described for the report.

use crate::select_cmd::SourceFile;
use crate::CliError;
use croquis_engine::tools::contact::{Character, Contact, ContactMode, ContactTo};
use croquis_engine::tools::contact_spec::ContactSpec;
use croquis_engine::tools::select::Scene;

/// The index of the scene character called `name`.
pub(crate) fn character_index(scene: &Scene, name: &str) -> Result<usize, CliError> {
    scene
        .characters
        .iter()
        .position(|c| c.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = scene.characters.iter().map(|c| c.name.as_str()).collect();
            CliError::Usage(format!(
                "character `{name}` is not in the scene (it has: {})",
                names.join(", ")
            ))
        })
}

/// Each scene character's placed rig with the animation the scene shows.
pub(crate) fn characters<'a>(scene: &'a Scene, sources: &'a [SourceFile]) -> Vec<Character<'a>> {
    scene
        .characters
        .iter()
        .zip(sources)
        .map(|(c, s)| Character {
            rig: &c.rig,
            clip: &s.imported.clips[s.clip],
        })
        .collect()
}

/// The scene file's contacts, their names resolved.
pub(crate) fn contacts_of(
    scene: &Scene,
    specs: &[ContactSpec<String>],
) -> Result<Vec<Contact>, CliError> {
    specs
        .iter()
        .enumerate()
        .map(|(i, c)| {
            c.resolve(
                |name| character_index(scene, name).map_err(|e| e.to_string()),
                |index| scene.characters.get(index).map(|c| &c.rig),
            )
            .map_err(|what| CliError::Usage(format!("contact {i}: {what}")))
        })
        .collect()
}

/// `b LeftWrist holds a RightWrist over frames 200..=240 (follow)`.
pub(crate) fn describe(scene: &Scene, k: &Contact) -> String {
    let name = |c: usize, controller: usize| {
        let ch = &scene.characters[c];
        format!("{} {}", ch.name, ch.rig.name(controller))
    };
    let to = match k.to {
        ContactTo::Controller {
            character,
            controller,
        } => name(character, controller),
        ContactTo::Point(p) => format!("point {p}"),
    };
    let mode = match k.mode {
        ContactMode::Follow => "follow",
        ContactMode::Halfway => "halfway",
    };
    format!(
        "{} holds {to} over frames {}..={} ({mode})",
        name(k.character, k.controller),
        k.first,
        k.last
    )
}
