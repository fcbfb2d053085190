//! `croquis surface`: animate key lines of action (§4) and write the
//! per-frame lines of action as JSON plus a picture like the report's
//! figures 14/16. Input format: `docs/surface.md`.
//!
//! The bicubic-surface method runs kernel 4 through the engine's runner, so
//! the engine routes it (CPU for a short shot, the device for many frames);
//! the angle–length method is a per-frame decomposition with no
//! data-parallel kernel: it runs in the engine's library code on the CPU,
//! and the output says so (`kernel_steps` is empty).

use crate::pictures::figure_svg;
use crate::{write_new, CliError};
use croquis_engine::tools::angle_length::{AngleLength, AngleLengthOptions, AngleMode};
use croquis_engine::tools::loa::{KeyLoaFile, LoaError, DEFAULT_ALPHA};
use croquis_engine::tools::surface::ActionSurface;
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
pub(crate) struct SurfaceArgs {
    /// Key lines of action JSON (see docs/surface.md).
    keys: PathBuf,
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
    /// Where to write the SVG picture. Never overwritten.
    #[arg(long)]
    svg: Option<PathBuf>,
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

/// Runs the command; prints or writes the JSON and writes the SVG.
pub(crate) fn run(engine: &mut Engine, args: &SurfaceArgs) -> Result<bool, CliError> {
    let path = &args.keys;
    let text =
        std::fs::read_to_string(path).map_err(|e| CliError::Io(path.display().to_string(), e))?;
    let file: KeyLoaFile =
        serde_json::from_str(&text).map_err(|e| CliError::Json(path.display().to_string(), e))?;
    let (method, key_frames, lines) = match args.method {
        Method::Surface => {
            let surface =
                ActionSurface::new(&file.keys, args.alpha).map_err(|e| loa_error(path, e))?;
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
            let al = AngleLength::new(&file.keys, &options).map_err(|e| loa_error(path, e))?;
            let frames = frame_list(
                al.key_frames(),
                args.step,
                args.segments as u64 + 1,
                args.max_points,
            )?;
            ("angle_length", al.key_frames().to_vec(), al.frames(&frames))
        }
    };
    if let Some(svg) = &args.svg {
        write_new(svg, &figure_svg(&lines))?;
    }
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
        None => out!("{text}"),
    }
    Ok(true)
}
