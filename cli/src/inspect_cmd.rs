//! `croquis inspect FILE`: what a file holds, before any tool is run on
//! it: its controllers as a tree with their flags and animated channels,
//! its animations' frame ranges and rates, and the camera the tools draw
//! through by default.

use crate::CliError;
use clap::Args;
use croquis_engine::batch::spec::VIEWPORT;
use croquis_engine::import::{self, ImportOptions, ImportedScene};
use croquis_engine::model::camera::framing_camera;
use croquis_engine::model::clip::{Clip, ControllerTrack};
use croquis_engine::model::rig::Rig;
use serde_json::{json, Value};
use std::path::PathBuf;

/// `croquis inspect` arguments.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  croquis inspect CesiumMan.glb\n  croquis inspect walk.bvh --json > walk.json"
)]
pub(crate) struct InspectArgs {
    /// A glTF (.glb/.gltf), BVH, rig JSON or Croquis clip JSON file.
    file: PathBuf,
    /// Which animation's channels to list.
    #[arg(long, default_value_t = 0)]
    clip: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Prints the file's description.
pub(crate) fn run(args: &InspectArgs) -> Result<bool, CliError> {
    let scene = import::load(&args.file, &ImportOptions::default())?;
    let clip = scene.clips.get(args.clip).ok_or_else(|| {
        CliError::Usage(format!(
            "--clip {}: {} has {} animation(s) (0 to {})",
            args.clip,
            args.file.display(),
            scene.clips.len(),
            scene.clips.len().saturating_sub(1)
        ))
    })?;
    let description = describe(&scene, clip, args);
    if args.json {
        out!(
            "{}",
            serde_json::to_string_pretty(&description).unwrap_or_default()
        );
    } else {
        print_text(&scene, clip, &description, args);
    }
    Ok(true)
}

/// Key counts of a controller's channels: translation, rotation, scale.
fn channels(track: Option<&ControllerTrack>) -> [usize; 3] {
    let Some(t) = track else {
        return [0; 3];
    };
    let curves = |c: &[Option<croquis_engine::model::curve::Curve>; 3]| {
        c.iter()
            .flatten()
            .map(|c| c.keys().len())
            .max()
            .unwrap_or(0)
    };
    let rotation = t.rotation.as_ref().map_or(0, |r| r.keys().len());
    [curves(&t.translation), rotation, curves(&t.scale)]
}

fn describe(scene: &ImportedScene, clip: &Clip, args: &InspectArgs) -> Value {
    let rig = &scene.rig;
    let controllers: Vec<Value> = (0..rig.len())
        .map(|i| {
            let [t, r, s] = channels(clip.track(i));
            json!({
                "name": rig.name(i),
                "parent": rig.parent(i).map(|p| rig.name(p)),
                "limb": rig.limb(i),
                "separator": rig.is_separator(i),
                "flags": rig.flags(i),
                "keys": {"translation": t, "rotation": r, "scale": s},
            })
        })
        .collect();
    let animations: Vec<Value> = scene
        .clips
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let range = c.frame_range();
            json!({
                "index": i,
                "name": c.name,
                "frame_rate": c.frame_rate(),
                "first_frame": range.map(|r| r.0),
                "last_frame": range.map(|r| r.1),
            })
        })
        .collect();
    let (first, last) = clip
        .frame_range()
        .map_or((0, 0), |(a, b)| (a.floor() as i32, b.ceil() as i32));
    json!({
        "file": args.file.display().to_string(),
        "controllers": controllers,
        "animations": animations,
        "fabrik_effectors": rig.fabrik_effectors(),
        "camera": framing_camera(rig, clip, (first, last), VIEWPORT),
    })
}

fn print_text(scene: &ImportedScene, clip: &Clip, description: &Value, args: &InspectArgs) {
    let rig = &scene.rig;
    out!(
        "{}: {} controllers, {} animation(s)",
        args.file.display(),
        rig.len(),
        scene.clips.len()
    );
    for (i, c) in scene.clips.iter().enumerate() {
        let range = c.frame_range().map_or("no keys".into(), |(a, b)| {
            format!("frames {a}..{b} ({} frames)", (b - a).round() as i64 + 1)
        });
        out!(
            "animation {i} `{}`: {range} at {} fps",
            c.name,
            c.frame_rate()
        );
    }
    out!(
        "controllers of animation {} (keys: T translation, R rotation, S scale):",
        args.clip
    );
    for i in 0..rig.len() {
        out!("{}", controller_line(rig, clip, i));
    }
    if !rig.fabrik_effectors().is_empty() {
        let limbs: Vec<&String> = rig.fabrik_effectors().keys().collect();
        out!("FABRIK effectors: {limbs:?}");
    }
    out!(
        "default camera (1280×720, framing the animation; `--json` gives it as a camera file): {}",
        description["camera"]["projection"]
    );
}

/// One indented tree line: name, limb, flags that differ from the
/// defaults, animated channels.
fn controller_line(rig: &Rig, clip: &Clip, i: usize) -> String {
    let flags = rig.flags(i);
    let mut notes = Vec::new();
    if let Some(limb) = rig.limb(i) {
        notes.push(format!("limb {limb}"));
    }
    if rig.is_separator(i) {
        notes.push("separator".into());
    }
    for (on, default, name) in [
        (flags.twist, true, "twist"),
        (flags.stretch, false, "stretch"),
        (flags.fabrik_fix_to_child, false, "fabrik_fix_to_child"),
        (flags.maximal_bodylines, true, "maximal_bodylines"),
    ] {
        if on != default {
            notes.push(format!("{}{name}", if on { "" } else { "no " }));
        }
    }
    let keys: Vec<String> = ["T", "R", "S"]
        .iter()
        .zip(channels(clip.track(i)))
        .filter(|(_, n)| *n > 0)
        .map(|(c, n)| format!("{c}{n}"))
        .collect();
    if !keys.is_empty() {
        notes.push(keys.join(" "));
    }
    let indent = "  ".repeat(rig.depth(i));
    match notes.is_empty() {
        true => format!("{indent}{}", rig.name(i)),
        false => format!("{indent}{}  [{}]", rig.name(i), notes.join(", ")),
    }
}
