//! `croquis surface`: animate key lines of action (§4) and write the
//! per-frame lines of action as JSON plus a picture like the report's
//! figures 14/16. Input format: `docs/surface.md`.
//!
//! The bicubic-surface method runs kernel 4 through the engine's runner, so
//! the engine routes it (CPU for a short shot, the device for many frames);
//! the angle–length method is a per-frame decomposition with no
//! data-parallel kernel: it runs in the engine's library code on the CPU,
//! and the output says so (`kernel_steps` is empty).

use crate::bodyline_arg;
use crate::input::{self, InputArgs};
use crate::pictures::{lines_picture, Paint};
use crate::{check_new, write_new, CliError};
use croquis_engine::batch::spec::VIEWPORT;
use croquis_engine::export::OutputFormat;
use croquis_engine::tools::angle_length::{AngleLength, AngleLengthOptions, AngleMode};
use croquis_engine::tools::loa::{FrameLoa, KeyLoa, KeyLoaFile, LoaError, DEFAULT_ALPHA};
use croquis_engine::tools::posing::{LoaPoseOptions, RootTranslation};
use croquis_engine::tools::surface::ActionSurface;
use croquis_engine::tools::surface_pose::{key_loas_from_clip, pose_frames};
use croquis_engine::Engine;
use std::path::{Path, PathBuf};

/// How the key lines of action are interpolated.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum Method {
    /// Piecewise bicubic Bézier action surface (§4.3, kernel 4).
    Surface,
    /// Angle–length decomposition (§4.2).
    AngleLength,
}

/// How angle–length interpolates segment angles.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum Angles {
    /// Absolute angles, shortest way (the report's method; may flip a wrist).
    Shortest,
    /// Bends relative to the previous segment (avoids the flip).
    Relative,
}

/// Arguments of `croquis surface`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  croquis surface keys.json --svg lines.svg        # bare key curves (docs/surface.md)\n  \
croquis surface walk.bvh --bodyline FootL..Head --keys 0,12,24 --out re/\n                                                   # fit key lines to the clip, re-animate it\n  \
croquis surface walk.bvh --bodyline line.json --key-lines drawn.json --out re/\n                                                   # animate drawn key lines on the clip\n\n\
With --bodyline, INPUT is an animated file: its bodyline is fitted at the key frames\n\
(or --key-lines gives the keys), the lines are interpolated, and the bodyline is posed\n\
onto each frame's line and keyed; the re-animated clip, the lines, the camera and a\n\
picture go to --out."
)]
pub(crate) struct SurfaceArgs {
    /// Key lines of action JSON (see docs/surface.md), or with --bodyline
    /// an animated .glb, .gltf, .bvh or Croquis clip .json.
    input: PathBuf,
    #[command(flatten)]
    source: InputArgs,
    /// The bodyline whose line of action is animated, `START..END` or a
    /// file from `croquis select --save-bodyline` (INPUT is then a clip).
    #[arg(long)]
    bodyline: Option<String>,
    /// Key frames where the clip's line of action is fitted, e.g. `0,12,24`.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        conflicts_with = "key_lines",
        requires = "bodyline"
    )]
    keys: Vec<f32>,
    /// Drawn key lines of action (docs/surface.md) to animate the clip
    /// with, instead of lines fitted at --keys.
    #[arg(long, requires = "bodyline")]
    key_lines: Option<PathBuf>,
    /// First frame re-animated (default: the first key).
    #[arg(long, allow_negative_numbers = true, requires = "bodyline")]
    first: Option<f32>,
    /// Last frame re-animated (default: the last key).
    #[arg(long, allow_negative_numbers = true, requires = "bodyline")]
    last: Option<f32>,
    /// Camera JSON the key lines are drawn in (default: the file's framing
    /// camera, as `croquis inspect FILE --json` prints).
    #[arg(long, requires = "bodyline")]
    camera: Option<PathBuf>,
    /// Keep the root in place while posing each frame.
    #[arg(long, requires = "bodyline")]
    in_place: bool,
    /// Format of the re-animated clip: glb, gltf, bvh or json (default:
    /// INPUT's).
    #[arg(long, requires = "bodyline")]
    format: Option<OutputFormat>,
    /// Output folder for the re-animated clip (with --bodyline).
    #[arg(long, requires = "bodyline")]
    out: Option<PathBuf>,
    /// Interpolation method.
    #[arg(long, value_enum, default_value_t = Method::Surface)]
    method: Method,
    /// Points per line of action (surface method).
    #[arg(long, default_value_t = 32)]
    u_samples: u32,
    /// Segments per line when every key is a Bézier (angle-length method).
    #[arg(long, default_value_t = 16)]
    segments: usize,
    /// Angle interpolation (angle-length method).
    #[arg(long, value_enum, default_value_t = Angles::Shortest)]
    angles: Angles,
    /// Tangent weight of the §2.3.1 fit for polyline keys (surface method).
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f32,
    /// Frame step between output lines (key frames are always included).
    #[arg(long, default_value_t = 1.0)]
    step: f32,
    /// Most points the command may compute (frames × points per line or
    /// segments): bounds the memory a key file or flags can ask for.
    #[arg(long, default_value_t = 50_000_000)]
    max_points: u64,
    /// Where to write the per-frame JSON (default: stdout). Never overwritten.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Where to write the SVG picture (without --bodyline; with it, the
    /// picture goes to --out). Never overwritten.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Also write the picture as PNG (same name, .png).
    #[arg(long)]
    png: bool,
}

fn loa_error(path: &Path, e: LoaError) -> CliError {
    CliError::Usage(format!("{}: {e}", path.display()))
}

/// Every `step` frames from the first to the last key, plus the key frames;
/// refused before anything is allocated when the lines of `per_line`
/// points would exceed `max_points`.
fn frame_list(
    key_frames: &[f32],
    step: f32,
    per_line: u64,
    max_points: u64,
) -> Result<Vec<f32>, CliError> {
    if !(step.is_finite() && step > 0.0) {
        return Err(CliError::Usage(format!(
            "--step must be a positive number, got {step}"
        )));
    }
    let (first, last) = match (key_frames.first(), key_frames.last()) {
        (Some(&a), Some(&b)) => (a, b),
        _ => return Ok(Vec::new()),
    };
    let lines = ((f64::from(last) - f64::from(first)) / f64::from(step)).floor() + 1.0;
    let points = (lines + key_frames.len() as f64) * per_line.max(1) as f64;
    if points.is_nan() || points > max_points as f64 {
        return Err(CliError::Usage(format!(
            "{lines} lines of {per_line} points exceed --max-points {max_points}; raise it or use a larger --step"
        )));
    }
    let count = lines as usize - 1;
    let mut frames: Vec<f32> = (0..=count)
        .map(|i| (f64::from(first) + i as f64 * f64::from(step)) as f32)
        .chain(key_frames.iter().copied())
        .collect();
    frames.sort_by(f32::total_cmp);
    frames.dedup();
    Ok(frames)
}

fn key_file(path: &Path) -> Result<Vec<KeyLoa>, CliError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| CliError::Io(path.display().to_string(), e))?;
    let file: KeyLoaFile =
        serde_json::from_str(&text).map_err(|e| CliError::Json(path.display().to_string(), e))?;
    Ok(file.keys)
}

/// Runs the command: bare key curves, or a clip's bodyline with --bodyline.
pub(crate) fn run(engine: &mut Engine, args: &SurfaceArgs) -> Result<bool, CliError> {
    match &args.bodyline {
        Some(spec) => on_clip(engine, args, spec),
        None => {
            let keys = key_file(&args.input)?;
            let (_, lines) = interpolate(engine, args, &args.input, &keys)?;
            if let Some(svg) = &args.svg {
                lines_picture("surface: lines of action", VIEWPORT, &lines).write(svg, args.png)?;
            }
            Ok(true)
        }
    }
}

/// The key lines interpolated by `--method`; prints (or writes with
/// `--output`) the per-frame JSON and returns the key frames and lines.
fn interpolate(
    engine: &mut Engine,
    args: &SurfaceArgs,
    path: &Path,
    keys: &[KeyLoa],
) -> Result<(Vec<f32>, Vec<FrameLoa>), CliError> {
    let (method, key_frames, lines) = match args.method {
        Method::Surface => {
            let surface = ActionSurface::new(keys, args.alpha).map_err(|e| loa_error(path, e))?;
            let frames = frame_list(
                surface.key_frames(),
                args.step,
                u64::from(args.u_samples),
                args.max_points,
            )?;
            let lines = surface
                .evaluate(engine, &frames, args.u_samples)
                .map_err(|e| loa_error(path, e))?;
            ("surface", surface.key_frames().to_vec(), lines)
        }
        Method::AngleLength => {
            let options = AngleLengthOptions {
                segments: args.segments,
                angles: match args.angles {
                    Angles::Shortest => AngleMode::Shortest,
                    Angles::Relative => AngleMode::Relative,
                },
            };
            let al = AngleLength::new(keys, &options).map_err(|e| loa_error(path, e))?;
            let frames = frame_list(
                al.key_frames(),
                args.step,
                args.segments as u64 + 1,
                args.max_points,
            )?;
            ("angle_length", al.key_frames().to_vec(), al.frames(&frames))
        }
    };
    let steps: Vec<String> = engine.take_steps().iter().map(|s| s.to_string()).collect();
    if steps.is_empty() {
        eprintln!(
            "croquis surface: {method} has no data-parallel kernel; evaluated per frame on the CPU"
        );
    }
    for s in &steps {
        eprintln!("croquis surface: kernel {s}");
    }
    let json = serde_json::json!({
        "method": method,
        "kernel_steps": steps,
        "key_frames": key_frames,
        "frames": lines,
    });
    let text = serde_json::to_string_pretty(&json).unwrap_or_default();
    match &args.output {
        Some(p) => write_new(p, &text)?,
        None if args.bodyline.is_none() => out!("{text}"),
        None => {}
    }
    Ok((key_frames, lines))
}

/// `surface FILE --bodyline`: key lines fitted to (or drawn on) the clip,
/// interpolated, and the bodyline posed onto each frame's line and keyed.
fn on_clip(engine: &mut Engine, args: &SurfaceArgs, spec: &str) -> Result<bool, CliError> {
    let out = args.out.as_ref().ok_or_else(|| {
        CliError::Usage("surface --bodyline: give --out DIR for the re-animated clip".into())
    })?;
    let scene = input::open(&args.input, &args.source)?;
    let clip_index = args.source.clip;
    let (rig, clip) = (&scene.rig, &scene.clips[clip_index]);
    let bodyline = bodyline_arg::parse(rig, spec)?;
    let camera = input::camera(args.camera.as_deref(), &scene, clip_index)?;
    let keys = match &args.key_lines {
        Some(path) => key_file(path)?,
        None if args.keys.len() < 2 => {
            return Err(CliError::Usage(format!(
                "surface --bodyline: give two or more --keys frames (the clip spans {}), or --key-lines K.json",
                clip.frame_range().map_or("no frames".into(), |(a, b)| format!("frames {a} to {b}"))
            )))
        }
        None => key_loas_from_clip(rig, clip, &camera, &bodyline, &args.keys, args.alpha)
            .map_err(|e| loa_error(&args.input, e))?,
    };
    let (key_frames, lines) = interpolate(engine, args, &args.input, &keys)?;
    let (lo, hi) = (
        key_frames.first().copied().unwrap_or(0.0),
        key_frames.last().copied().unwrap_or(0.0),
    );
    let (first, last) = (args.first.unwrap_or(lo), args.last.unwrap_or(hi));
    if !(lo <= first && first <= last && last <= hi) {
        return Err(CliError::Usage(format!(
            "--first {first} --last {last}: the re-animated frames must lie within the keys, {lo} to {hi}"
        )));
    }
    let lines: Vec<FrameLoa> = lines
        .into_iter()
        .filter(|l| (first..=last).contains(&l.frame))
        .collect();
    let options = LoaPoseOptions {
        root: if args.in_place {
            RootTranslation::None
        } else {
            RootTranslation::Starts
        },
        ..LoaPoseOptions::default()
    };
    let done = crate::progress::step(&format!("posing {} frames", lines.len()), || {
        pose_frames(rig, clip, &camera, &bodyline, &lines, &options)
    })
    .map_err(|e| CliError::Usage(format!("surface: {e}")))?;

    let stem = args
        .input
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("clip");
    let format = OutputFormat::resolve(args.format, &args.input);
    let clip_path = out.join(format!("{stem}_surface.{}", format.extension()));
    let svg_path = out.join(format!("{stem}_surface.svg"));
    let camera_path = input::camera_path(&svg_path);
    let mut outputs = vec![clip_path.clone(), svg_path.clone(), camera_path.clone()];
    if args.png {
        outputs.push(svg_path.with_extension("png"));
    }
    if format == OutputFormat::Gltf {
        outputs.push(clip_path.with_extension("bin"));
    }
    check_new(&outputs)?;
    std::fs::create_dir_all(out).map_err(|e| CliError::Io(out.display().to_string(), e))?;
    crate::pose_cmd::write_clip(&scene, &done.clip, clip_index, format, &clip_path)?;
    write_new(
        &camera_path,
        &serde_json::to_string_pretty(&camera).unwrap_or_default(),
    )?;
    let middle = lines.get(lines.len() / 2);
    let frame = middle.map_or(first, |l| l.frame);
    let mut picture = crate::pose_cmd::picture(
        &format!("surface: the bodyline posed onto the animated line of action (frame {frame})"),
        rig,
        &clip.sample(rig, frame),
        &done.clip.sample(rig, frame),
        &camera,
        middle.map_or(&[][..], |l| &l.points),
        bodyline.controllers(),
    );
    picture.legend(Paint::Key, "key lines of action");
    for l in lines.iter().filter(|l| l.key) {
        picture.line(&l.points, Paint::Key, false);
    }
    picture.write(&svg_path, args.png)?;
    out!(
        "surface: bodyline {} posed onto {} lines of action (frames {first} to {last}, keys {key_frames:?}): {} channel keys; bodyline within {:.1} px of its lines (the clip was {:.1} px off them)",
        bodyline.names(rig).join(" -> "),
        lines.len(),
        done.keyed_channels,
        done.max_deviation_px,
        done.clip_deviation_px
    );
    out!(
        "wrote {}, {} and {}",
        clip_path.display(),
        svg_path.display(),
        camera_path.display()
    );
    Ok(true)
}
