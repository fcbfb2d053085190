//! `croquis trajectory`: one trajectory edit (report §5) applied to a clip
//! read from glTF or BVH. When the edited controllers are FK ends (they
//! have a parent), their chains follow by FABRIK at every frame (§5.5):
//! the stroke is unprojected into per-frame targets (kernel 1), each chain
//! is solved at every frame (kernel 2), the positions become parent
//! rotations and those are reduced to keys — the library's
//! [`edit_following`], the same path as the demo. `--no-follow` moves the
//! controllers alone (translation keys). Writes the edited clip in the
//! input's format (or `--format`: glb, gltf, bvh, or the lossless JSON of
//! `docs/trajectory.md` with the edit records), the camera the stroke is
//! drawn in, and an SVG of the trails.

use crate::bodyline_arg;
use crate::input::{self, InputArgs};
use crate::pictures::EditPicture;
use crate::{check_new, print_steps, write_new, CliError};
use croquis_engine::batch::spec::{read_files, ChainStopSpec, EditSpec, TrajectorySpec};
use croquis_engine::export::OutputFormat;
use croquis_engine::export::{self, AnimationSlot, ExportOptions};
use croquis_engine::model::clip::{Clip, Layer};
use croquis_engine::model::rig::Rig;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::tools::bodyline::Bodyline;
use croquis_engine::tools::fabrik_restart::{DEFAULT_RESTARTS, MAX_RESTARTS};
use croquis_engine::tools::trajectory::{
    edit, edit_following, AxisLock, EditOptions, EditOutput, EditRequest, EditResult,
    EditedAnimation, FollowResult, Space, TrajectoryError,
};
use croquis_engine::Engine;
use glam::Vec2;
use std::path::{Path, PathBuf};

mod scene;

/// The drawing space.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum SpaceArg {
    /// World space.
    Global,
    /// Relative to `--relative-to`, held fixed.
    Local,
    /// Spread across the screen by `--dynamic-offset` per frame (the
    /// motion-trail variant, any model).
    Dynamic,
    /// Unrolled along the character's heading by `--stretch` world units
    /// per frame (SketchiMo's variant: in-place motions spread out).
    DynamicRoot,
    /// As the (animated) camera sees each frame.
    Camera,
}

/// Where an FK end's chain stops going up.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum ChainStopArg {
    /// The limb: below the nearest separator or branching ancestor (chest,
    /// pelvis).
    Branch,
    /// Below the nearest separator, else at the root (the report's rule).
    Separator,
    /// At the root: the whole body reaches.
    Root,
}

/// Arguments of `croquis trajectory`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  croquis trajectory walk.bvh --controller LeftWrist --first 90 --last 130 --offset 0,-40 --out edit/\n                       # the wrist's own trail, 40 px higher; the arm follows by FABRIK\n  \
croquis trajectory walk.bvh --bodyline LeftShoulder..LeftWrist --first 90 --last 130 \\\n      --stroke path.json --camera walk_camera.json --rhythm --out edit/\n  \
croquis trajectory edit/walk_trajectory.bvh --controller RightWrist ...   # chain a second edit\n\n\
A stroke file is [{\"x\": px, \"y\": px, \"t\": seconds}, ...] in the camera's pixels; without\n\
--camera that camera frames the clip over the interval, and is written to\n\
edit/<name>_trajectory_camera.json for the next stroke."
)]
pub(crate) struct TrajectoryArgs {
    /// The animated file: .glb, .gltf, .bvh or a Croquis clip .json (an
    /// earlier edit's output, so edits chain).
    #[arg(required_unless_present = "scene", conflicts_with = "scene")]
    input: Option<PathBuf>,
    /// Instead of one file, a scene JSON (docs/select.md): the edit is made
    /// on `--character` and the scene's `contacts` hold the characters
    /// together (docs/contacts.md).
    #[arg(long, requires = "character")]
    scene: Option<PathBuf>,
    /// With --scene: the character to edit, by its scene name.
    #[arg(long, requires = "scene")]
    character: Option<String>,
    #[command(flatten)]
    source: InputArgs,
    /// Controller to edit (repeat for several; the stroke is the first's).
    #[arg(long, required_unless_present = "bodyline")]
    controller: Vec<String>,
    /// The chain to edit, `BASE..END` or a file from `croquis select
    /// --save-bodyline`: END is edited, its chain followed from BASE
    /// (the same as --controller END --chain-base BASE).
    #[arg(long, conflicts_with_all = ["controller", "chain_base"])]
    bodyline: Option<String>,
    /// First frame of the edit interval.
    #[arg(long)]
    first: i32,
    /// Last frame of the edit interval.
    #[arg(long)]
    last: i32,
    /// Current frame (reference of local/dynamic spaces; default: --first).
    #[arg(long)]
    current: Option<i32>,
    /// Stroke JSON: an array of `{"x", "y", "t", "frame"?}` samples (pixels
    /// of --camera, else of the 1280×720 camera framing the interval).
    #[arg(long, conflicts_with = "offset")]
    stroke: Option<PathBuf>,
    /// Instead of a stroke file: redraw the controller's own trail shifted
    /// by `DX,DY` pixels (timestamps at the frame times).
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    offset: Option<[f32; 2]>,
    /// Drawing space.
    #[arg(long, value_enum, default_value_t = SpaceArg::Global)]
    space: SpaceArg,
    /// The controller held fixed in the local space.
    #[arg(long)]
    relative_to: Option<String>,
    /// Screen offset per frame of the dynamic space, `DX,DY` pixels.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true, default_value = "8,0")]
    dynamic_offset: [f32; 2],
    /// World units per frame of the dynamic-root space.
    #[arg(long, default_value_t = 0.02, allow_hyphen_values = true)]
    stretch: f32,
    /// Keep drawing rhythm (time the motion by the stroke's timestamps).
    #[arg(long)]
    rhythm: bool,
    /// Record mode (samples carry frames; they give the interval).
    #[arg(long)]
    record: bool,
    /// Start the interval at the current frame.
    #[arg(long)]
    start_at_current: bool,
    /// Keep existing keyframes (fit their tangents).
    #[arg(long)]
    keep_keys: bool,
    /// With --keep-keys, add keys where the error stays above tolerance.
    #[arg(long)]
    add_keys: bool,
    /// RDP / key-addition tolerance in percent (docs/trajectory.md).
    #[arg(long, default_value_t = 5.0)]
    tolerance: f32,
    /// Locked axes, e.g. `y` or `x,z`.
    #[arg(long, default_value = "")]
    lock: String,
    /// The locked axes are the controller's own.
    #[arg(long)]
    lock_local: bool,
    /// Make the edit an additive layer of translation offsets instead of a
    /// new clip (implies --no-follow; kept as a layer in JSON, baked onto
    /// the clip in glTF and BVH).
    #[arg(long)]
    layer: bool,
    /// Move the controllers alone by translation keys instead of carrying
    /// their chains along by FABRIK.
    #[arg(long)]
    no_follow: bool,
    /// Where each followed chain stops.
    #[arg(long, value_enum, default_value_t = ChainStopArg::Branch)]
    chain_stop: ChainStopArg,
    /// The chain's base controller (an ancestor of every edited controller;
    /// overrides --chain-stop).
    #[arg(long)]
    chain_base: Option<String>,
    /// FABRIK's fast mode for the followed chains: a refined reciprocal
    /// square root instead of a square root and a division, within 1e-4
    /// of the chain's reach of the exact solve (the default).
    #[arg(long)]
    fast_ik: bool,
    /// Solve without the rig's joint limits (`limits` in the `--rig` JSON,
    /// proposed by `croquis rig limits`); by default they are kept.
    #[arg(long)]
    no_limits: bool,
    /// Most restarts of a limited frame whose solve stalls against a limit
    /// short of its target, each from another start pose, after trying its
    /// neighbouring frames' solves and a search in the limits' coordinates
    /// from as many start poses (0 to 5; 0: no restart at all).
    #[arg(long, default_value_t = DEFAULT_RESTARTS,
          value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_RESTARTS)))]
    ik_restarts: u32,
    /// Camera JSON (`{"view", "projection", "viewport"}`, as written next to
    /// every output); default: a camera framing the clip over the interval.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Format of the edited file: glb, gltf, bvh or json (default: the
    /// input's). glTF and BVH have no layers: a --layer edit is baked onto
    /// its clip for them.
    #[arg(long)]
    format: Option<OutputFormat>,
    /// glTF: add the edited animation under this name beside the original
    /// instead of replacing it.
    #[arg(long)]
    as_new_animation: Option<String>,
    /// Output folder (created if needed; existing files are never overwritten).
    #[arg(long)]
    out: PathBuf,
    /// Also write the picture as PNG.
    #[arg(long)]
    png: bool,
}

fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}` is not DX,DY"))?;
    let p = |v: &str| v.trim().parse::<f32>().map_err(|e| format!("`{v}`: {e}"));
    Ok([p(a)?, p(b)?])
}

fn lock_of(spec: &str, local: bool) -> Result<AxisLock, CliError> {
    let mut lock = AxisLock {
        local,
        ..AxisLock::default()
    };
    for axis in spec.split(',').map(str::trim).filter(|a| !a.is_empty()) {
        match axis.to_ascii_lowercase().as_str() {
            "x" => lock.x = true,
            "y" => lock.y = true,
            "z" => lock.z = true,
            other => {
                return Err(CliError::Usage(format!(
                    "--lock: unknown axis `{other}` (x, y, z)"
                )))
            }
        }
    }
    Ok(lock)
}

/// The chain a bodyline names: its end nearest the leaves is edited, the
/// other is the chain's base; a bodyline through a common ancestor (hand
/// to hand) is two chains, not one.
fn chain_of(rig: &Rig, bodyline: &Bodyline, spec: &str) -> Result<(String, String), CliError> {
    let (a, b) = (bodyline.start(), bodyline.end());
    let (base, end) = if rig.ancestors(b).any(|c| c == a) {
        (a, b)
    } else if rig.ancestors(a).any(|c| c == b) {
        (b, a)
    } else {
        return Err(CliError::Usage(format!(
            "--bodyline `{spec}`: a trajectory edits one chain, and `{}` and `{}` meet at `{}`; edit each side from there",
            rig.name(a),
            rig.name(b),
            rig.common_ancestor(a, b).map_or("no common ancestor", |c| rig.name(c)),
        )));
    };
    Ok((rig.name(base).to_string(), rig.name(end).to_string()))
}

fn edit_error(e: TrajectoryError) -> CliError {
    CliError::Usage(format!("trajectory edit: {e}"))
}

/// The edit spec of the flags (the same spec a batch job holds, turned
/// into a request the same way), editing `controllers`.
fn spec_of(
    args: &TrajectoryArgs,
    controllers: Vec<String>,
    chain_base: Option<String>,
) -> Result<TrajectorySpec, CliError> {
    let current = args.current.unwrap_or(args.first);
    let space = match args.space {
        SpaceArg::Global => Space::Global,
        SpaceArg::Camera => Space::Camera,
        SpaceArg::Dynamic => Space::Dynamic {
            offset_px: args.dynamic_offset,
        },
        SpaceArg::DynamicRoot => Space::DynamicRoot {
            per_frame: args.stretch,
        },
        SpaceArg::Local => Space::Local {
            relative_to: args
                .relative_to
                .clone()
                .ok_or_else(|| CliError::Usage("--space local needs --relative-to NAME".into()))?,
        },
    };
    if args.stroke.is_none() && args.offset.is_none() {
        return Err(CliError::Usage(
            "give --stroke FILE or --offset DX,DY".into(),
        ));
    }
    Ok(TrajectorySpec {
        controllers,
        first: args.first,
        last: args.last,
        current: Some(current),
        offset: args.offset,
        stroke: args.stroke.clone(),
        camera: args.camera.clone(),
        space: Some(space),
        options: EditOptions {
            record_trajectory: args.record,
            keep_drawing_rhythm: args.rhythm,
            start_at_current_frame: args.start_at_current,
            keep_existing_keyframes: args.keep_keys,
            allow_keyframe_addition: args.add_keys,
            rdp_tolerance: args.tolerance,
            lock: lock_of(&args.lock, args.lock_local)?,
            output: if args.layer {
                EditOutput::Layer
            } else {
                EditOutput::NewClip
            },
        },
        follow: !args.no_follow,
        chain_stop: match args.chain_stop {
            ChainStopArg::Branch => ChainStopSpec::Branch,
            ChainStopArg::Separator => ChainStopSpec::Separator,
            ChainStopArg::Root => ChainStopSpec::Root,
        },
        chain_base,
        fast_ik: args.fast_ik,
        ignore_limits: args.no_limits,
        ik_restarts: (args.ik_restarts != DEFAULT_RESTARTS).then_some(args.ik_restarts),
        contacts: Vec::new(),
    })
}

/// The edited controllers and chain base of `--bodyline` or
/// `--controller`/`--chain-base`.
fn edited_of(rig: &Rig, args: &TrajectoryArgs) -> Result<(Vec<String>, Option<String>), CliError> {
    Ok(match &args.bodyline {
        Some(spec) => {
            let (base, end) = chain_of(rig, &bodyline_arg::parse(rig, spec)?, spec)?;
            (vec![end], Some(base))
        }
        None => (args.controller.clone(), args.chain_base.clone()),
    })
}

/// Runs the subcommand; returns whether every file was written.
pub(crate) fn run(engine: &mut Engine, args: &TrajectoryArgs) -> Result<bool, CliError> {
    let input = match (&args.input, &args.scene) {
        (_, Some(scene)) => return scene::run(engine, args, scene),
        (Some(input), None) => input,
        (None, None) => return Err(CliError::Usage("give the animated FILE or --scene".into())),
    };
    let scene = input::open(input, &args.source)?;
    let clip = &scene.clips[args.source.clip];
    let rig = &scene.rig;
    let (controllers, chain_base) = edited_of(rig, args)?;
    let current = args.current.unwrap_or(args.first);
    let spec = spec_of(args, controllers.clone(), chain_base)?;
    let files =
        read_files(&EditSpec::Trajectory(spec.clone()), Path::new("")).map_err(CliError::Usage)?;
    let (request, follow) = spec
        .request(rig, clip, &files)
        .map_err(|e| CliError::Usage(format!("trajectory edit: {e}")))?;
    if spec.follow && !args.layer {
        for name in &controllers {
            if rig.index_of(name).is_some_and(|c| rig.parent(c).is_none()) {
                out!("{name}: a root has no chain to carry; moved by translation keys");
            }
        }
    }

    let stem = input.file_stem().and_then(|s| s.to_str()).unwrap_or("clip");
    let format = OutputFormat::resolve(args.format, input);
    let clip_path = args
        .out
        .join(format!("{stem}_trajectory.{}", format.extension()));
    let camera_path = args.out.join(format!("{stem}_trajectory_camera.json"));
    let svg_path = args.out.join(format!("{stem}_trajectory.svg"));
    let mut outputs = vec![clip_path.clone(), camera_path.clone(), svg_path.clone()];
    if format == OutputFormat::Gltf {
        outputs.push(clip_path.with_extension("bin"));
    }
    if args.png {
        outputs.push(svg_path.with_extension("png"));
    }
    check_new(&outputs)?;
    scene.check_editable(args.source.clip)?;

    let solved = crate::progress::step("solving the edit", || match follow {
        Some(options) => {
            let done =
                edit_following(engine, rig, clip, &[], &request, &options).map_err(edit_error)?;
            Ok((done.edit, Some(done.follow)))
        }
        None => Ok::<_, CliError>((
            edit(engine, rig, clip, &[], &request).map_err(edit_error)?,
            None,
        )),
    });
    let (result, followed) = solved?;
    print_steps("trajectory", engine);

    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Io(args.out.display().to_string(), e))?;
    let (edited, layers): (&Clip, &[Layer]) = match (&followed, &result.animation) {
        (Some(f), _) => (&f.clip, &[]),
        (None, EditedAnimation::Clip(c)) => (c, &[]),
        (None, EditedAnimation::Layer(l)) => (clip, std::slice::from_ref(l)),
    };
    match format.export() {
        Some(format) => {
            let options = ExportOptions {
                format,
                source_clip: args.source.clip,
                slot: match &args.as_new_animation {
                    Some(name) => AnimationSlot::New(name.clone()),
                    None => AnimationSlot::Replace,
                },
            };
            let done = export::write(&scene, edited, layers, &options, &clip_path)?;
            for note in &done.notes {
                out!("export: {note}");
            }
        }
        None => write_new(
            &clip_path,
            &clip_json(rig, &result, followed.as_ref(), &request, input),
        )?,
    }
    let camera_json = serde_json::to_string_pretty(request.camera.at(current)).unwrap_or_default();
    write_new(&camera_path, &camera_json)?;
    let first = &result.controllers[0];
    let stroke_px: Vec<Vec2> = request.stroke.iter().map(StrokeSample::pos).collect();
    let after = match layers {
        [] => Some(edited.sample(rig, current as f32)),
        _ => None,
    };
    EditPicture {
        title: &format!(
            "trajectory: {} redrawn over frames {}..={} (skeletons at frame {current})",
            rig.name(first.controller),
            args.first,
            args.last
        ),
        rig,
        camera: request.camera.at(current),
        before: &clip.sample(rig, current as f32),
        after: after.as_ref(),
        old: &first.old_trail.pixels(),
        stroke: &stroke_px,
        new: &first.new_trail.pixels(),
    }
    .picture()
    .write(&svg_path, args.png)?;
    report(rig, &result, followed.as_ref());
    let png = match args.png {
        true => format!(" (and {})", svg_path.with_extension("png").display()),
        false => String::new(),
    };
    out!(
        "wrote {}, {} and {}{png}",
        clip_path.display(),
        camera_path.display(),
        svg_path.display()
    );
    Ok(true)
}

/// Prints what the edit did, per controller and per followed chain.
fn report(rig: &Rig, result: &EditResult, followed: Option<&FollowResult>) {
    let flagged = result
        .controllers
        .iter()
        .flat_map(|c| &c.flags)
        .filter(|&&f| f != 0)
        .count();
    for c in &result.controllers {
        let frames = format!(
            "frames {}..={}",
            result.first_frame,
            result.first_frame + c.targets.len() as i32 - 1
        );
        match followed {
            Some(_) => out!("{}: {frames}, chain followed by FABRIK", rig.name(c.controller)),
            None => out!(
                "{}: {frames}, {} translation keys in the interval, max fit error {:.4} (tolerance {:.4})",
                rig.name(c.controller),
                c.keys.interval_keys.len(),
                c.keys.max_error,
                c.keys.tolerance,
            ),
        }
    }
    if let Some(f) = followed {
        let keys: Vec<String> = f
            .keys
            .iter()
            .map(|&(c, n)| format!("{} {n}", rig.name(c)))
            .collect();
        out!(
            "chain: ends within {:.3e} of their targets, at most {} iterations per frame; rotation keys: {}",
            f.max_end_error,
            f.iterations.iter().max().copied().unwrap_or(0),
            keys.join(", ")
        );
        if f.unreached_frames > 0 {
            eprintln!(
                "croquis: at {} of {} frames the stroke was out of the chain's reach: the chain was stretched towards it as far as its bones (and the rig's joint limits) allow (raise --chain-base or --chain-stop, or draw closer)",
                f.unreached_frames,
                f.iterations.len()
            );
        }
    }
    if flagged > 0 {
        eprintln!("croquis: {flagged} frame(s) kept their old position (ray parallel to the plane or behind the camera)");
    }
}

/// The JSON clip format of `docs/trajectory.md`.
fn clip_json(
    rig: &Rig,
    result: &EditResult,
    followed: Option<&FollowResult>,
    request: &EditRequest,
    source: &Path,
) -> String {
    let (clip, layer): (Option<&Clip>, Option<&Layer>) = match (followed, &result.animation) {
        (Some(f), _) => (Some(&f.clip), None),
        (None, EditedAnimation::Clip(c)) => (Some(c), None),
        (None, EditedAnimation::Layer(l)) => (None, Some(l)),
    };
    let follow = followed.map(|f| {
        serde_json::json!({
            "rotation_keys": f.keys.iter().map(|&(c, n)| (rig.name(c), n)).collect::<Vec<_>>(),
            "max_end_error": f.max_end_error,
            "unreached_frames": f.unreached_frames,
            "iterations": f.iterations,
        })
    });
    let edits: Vec<serde_json::Value> = result
        .controllers
        .iter()
        .map(|c| {
            serde_json::json!({
                "controller": rig.name(c.controller),
                "first_frame": result.first_frame,
                "targets": c.targets.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
                "interval_keys": c.keys.interval_keys,
                "max_error": c.keys.max_error,
                "tolerance": c.keys.tolerance,
                "flags": c.flags,
            })
        })
        .collect();
    let rig_json: serde_json::Value =
        serde_json::from_str(&rig.to_json()).unwrap_or(serde_json::Value::Null);
    let json = serde_json::json!({
        "format": "croquis-trajectory-clip",
        "version": 1,
        "source": source.display().to_string(),
        "controllers": rig.names(),
        "rig": rig_json,
        "clip": clip,
        "layer": layer,
        "follow": follow,
        "camera": request.camera,
        "request": {
            "controllers": request.controllers,
            "first_frame": request.first_frame,
            "last_frame": request.last_frame,
            "current_frame": request.current_frame,
            "space": request.space,
            "options": request.options,
        },
        "edits": edits,
    });
    serde_json::to_string_pretty(&json).unwrap_or_default()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn lock_and_pair_parsing() {
        assert_eq!(parse_pair("-3,4.5"), Ok([-3.0, 4.5]), "pair");
        assert!(parse_pair("3").is_err(), "not a pair");
        let l = lock_of("x, Z", true).expect("valid");
        assert!(l.x && !l.y && l.z && l.local, "{l:?}");
        assert!(lock_of("w", false).is_err(), "unknown axis");
    }
}
