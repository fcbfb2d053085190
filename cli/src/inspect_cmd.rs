//! `croquis inspect FILE`: what a file holds, before any tool is run on
//! it: its controllers as a tree with their flags and animated channels,
//! its animations' frame ranges and rates, and the camera the tools draw
//! through by default.

use crate::input::{self, InputArgs};
use crate::CliError;
use clap::Args;
use croquis_engine::import::{ImportedScene, Source, Up};
use croquis_engine::kernels::project::project_point;
use croquis_engine::model::camera::Camera;
use croquis_engine::model::clip::{Clip, ControllerTrack};
use croquis_engine::model::rig::Rig;
use serde_json::{json, Value};
use std::path::PathBuf;

/// `croquis inspect` arguments.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  croquis inspect CesiumMan.glb\n  croquis inspect walk.bvh --frame 40          # with each controller's pixel at frame 40\n  croquis inspect walk.bvh --json > walk.json"
)]
pub(crate) struct InspectArgs {
    /// A glTF (.glb/.gltf), BVH, rig JSON or Croquis clip JSON file.
    file: PathBuf,
    #[command(flatten)]
    input: InputArgs,
    /// Also give each controller's pixel position at this frame in the
    /// default camera: where to start and end a stroke.
    #[arg(long, allow_negative_numbers = true)]
    frame: Option<f32>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Each controller's pixel in `camera` at `frame` (`None` behind it).
fn pixels(
    scene: &ImportedScene,
    clip: &Clip,
    camera: &Camera,
    frame: f32,
) -> Vec<Option<[f32; 2]>> {
    let cam = camera.to_gpu();
    clip.sample(&scene.rig, frame)
        .world_positions(&scene.rig)
        .iter()
        .map(|&w| {
            let s = project_point(&cam, w);
            (s.flags == 0).then_some(s.pixel)
        })
        .collect()
}

/// Prints the file's description.
pub(crate) fn run(args: &InspectArgs) -> Result<bool, CliError> {
    let scene = input::open(&args.file, &args.input)?;
    let clip = &scene.clips[args.input.clip];
    let description = describe(&scene, clip, args)?;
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

fn describe(scene: &ImportedScene, clip: &Clip, args: &InspectArgs) -> Result<Value, CliError> {
    let rig = &scene.rig;
    let camera = input::camera(None, scene, args.input.clip)?;
    let at = match args.frame {
        Some(f) if !f.is_finite() => {
            return Err(CliError::Usage(format!("--frame {f} is not a number")))
        }
        Some(f) => Some(pixels(scene, clip, &camera, f)),
        None => None,
    };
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
                "pixel": at.as_ref().map(|p| p[i]),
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
    Ok(json!({
        "file": args.file.display().to_string(),
        "controllers": controllers,
        "animations": animations,
        "fabrik_effectors": rig.fabrik_effectors(),
        "frame": args.frame,
        "camera": camera,
    }))
}

fn print_text(scene: &ImportedScene, clip: &Clip, description: &Value, args: &InspectArgs) {
    let rig = &scene.rig;
    out!(
        "{}: {} controllers, {} animation(s)",
        args.file.display(),
        rig.len(),
        scene.clips.len()
    );
    // A hint for BVH only: glTF is Y up by its spec (and a quadruped's
    // extents, Fox's, would read as lying down).
    if matches!(scene.source, Source::Bvh(_)) && Up::guess(rig) != Up::Y {
        out!("looks Z-up: pass --up z");
    }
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
        args.input.clip
    );
    if let Some(f) = args.frame {
        out!("(x, y): pixels at frame {f} in the default camera");
    }
    for i in 0..rig.len() {
        let pixel = match description["controllers"][i]["pixel"].as_array() {
            Some(p) => format!(
                "  ({:.0}, {:.0})",
                p[0].as_f64().unwrap_or(f64::NAN),
                p[1].as_f64().unwrap_or(f64::NAN)
            ),
            None if args.frame.is_some() => "  (behind the camera)".into(),
            None => String::new(),
        };
        out!("{}{pixel}", controller_line(rig, clip, i));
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
