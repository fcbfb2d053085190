//! `croquis`: the command-line face of the engine.

/// `println!` that never panics: a closed pipe (`croquis … | head`) ends
/// the process quietly, any other write error (a full disk) ends it with
/// the error and exit code 1.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::emit(format_args!($($arg)*))
    };
}

mod batch_cmd;
mod bodyline_arg;
mod demo_cmd;
mod ghosts_cmd;
mod input;
mod inspect_cmd;
mod kernel_cmd;
mod pictures;
mod pose_cmd;
mod progress;
mod scene_contacts;
mod select_cmd;
mod strokes;
mod surface_cmd;
mod svg;
mod trajectory_cmd;

use clap::{Parser, Subcommand, ValueEnum};
use croquis_engine::{BackendChoice, Engine, EngineError, EngineOptions, Ran, RunError};
use std::path::PathBuf;
use std::process::ExitCode;

/// Sketch-based character animation engine (CPU reference + Vulkan compute).
#[derive(Parser)]
#[command(
    name = "croquis",
    version,
    after_help = "Getting started (any glTF or BVH):\n  \
croquis demo --out demo/                                 # the built-in character, every tool\n  \
croquis inspect walk.bvh --frame 40                      # controllers, frames, pixels to draw at\n  \
croquis select walk.bvh --frame 40 --stroke-file s.json --svg sel.svg --save-bodyline line.json\n  \
croquis pose walk.bvh --frame 40 --bodyline line.json --stroke-file loa.json --svg pose.svg\n  \
croquis trajectory pose.bvh --controller LeftWrist --first 30 --last 60 --offset 0,-40 --out edit/\n  \
croquis surface edit/pose_trajectory.bvh --bodyline line.json --keys 30,45,60 --out surf/\n\n\
`croquis help COMMAND` shows each command's examples."
)]
struct Cli {
    /// Where kernels run: auto (Vulkan for large batches when a device
    /// opens, else the CPU), cpu-seq, cpu-rayon, cpu (fastest CPU driver),
    /// vulkan. Default: `CROQUIS_BACKEND`, else auto.
    #[arg(long, global = true, value_enum)]
    backend: Option<BackendFlag>,
    #[command(subcommand)]
    command: Command,
}

/// `--backend` values.
#[derive(Clone, Copy, ValueEnum)]
enum BackendFlag {
    /// Vulkan for batches past the routing threshold, else the CPU.
    Auto,
    /// CPU reference, one thread.
    CpuSeq,
    /// CPU reference under rayon.
    CpuRayon,
    /// Each kernel's fastest CPU driver (FABRIK: SIMD).
    Cpu,
    /// Every batch on the Vulkan device.
    Vulkan,
}

impl From<BackendFlag> for BackendChoice {
    fn from(b: BackendFlag) -> Self {
        match b {
            BackendFlag::Auto => Self::Auto,
            BackendFlag::CpuSeq => Self::CpuSeq,
            BackendFlag::CpuRayon => Self::CpuRayon,
            BackendFlag::Cpu => Self::Cpu,
            BackendFlag::Vulkan => Self::Vulkan,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Backend, device name and limits.
    Info {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// What a file holds: controllers (tree, flags, animated channels),
    /// animations (frame range, rate) and the default camera.
    Inspect(inspect_cmd::InspectArgs),
    /// Rig (controller hierarchy) tools.
    Rig {
        #[command(subcommand)]
        command: RigCommand,
    },
    /// Run the built-in demo scene and write its pictures (SVG and PNG)
    /// and data.
    #[command(after_help = "Example:\n  croquis demo --out demo/     # then open demo/*.png")]
    Demo {
        /// Output folder (created if needed; existing files are never overwritten).
        #[arg(long)]
        out: PathBuf,
    },
    /// How a character's ghosts (keyframes) are laid out, in scroll or
    /// loop mode, pictured (docs/select.md).
    #[command(allow_negative_numbers = true)]
    Ghosts(ghosts_cmd::GhostsArgs),
    /// Which character, ghost and bodyline a stroke selects (docs/select.md).
    #[command(allow_negative_numbers = true)]
    Select(select_cmd::SelectArgs),
    /// Animate key lines of action (action surface or angle-length):
    /// bare key curves, or a clip's bodyline re-animated (docs/surface.md).
    #[command(allow_negative_numbers = true)]
    Surface(surface_cmd::SurfaceArgs),
    /// Apply one trajectory edit (a drawn path) to a clip and write the
    /// edited clip, its camera and a picture (docs/trajectory.md).
    #[command(allow_negative_numbers = true)]
    Trajectory(trajectory_cmd::TrajectoryArgs),
    /// Pose a character (a file, or the demo's) with a drawn line of
    /// action (§2) and key the pose.
    #[command(allow_negative_numbers = true)]
    Pose(pose_cmd::PoseArgs),
    /// Re-animate many clips from a manifest: one engine, kernel work
    /// pooled across jobs, resumable, shardable (docs/batch.md). Exit 0
    /// all done, 2 some jobs failed, 1 invalid manifest.
    #[command(allow_negative_numbers = true)]
    Batch(batch_cmd::BatchArgs),
    /// Print a shell completion script, e.g. `croquis completions bash >
    /// ~/.local/share/bash-completion/completions/croquis`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Run one kernel on a JSON batch, or compare every backend on it.
    #[command(
        after_help = "Examples:\n  croquis kernel fabrik --input chains.json --compare      # every backend against cpu-seq\n  \
croquis --backend vulkan kernel project --input points.json --output screen.bin\n\n\
Kernels: project, unproject, fabrik, score, surface. A batch is\n\
{\"params\": {...}, \"table\": [...], \"items\": [...]} or, for large batches, \"items_file\": raw rows;\n\
each kernel's fields are in docs/batches.md."
    )]
    Kernel {
        /// Kernel name.
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(kernel_cmd::KERNELS))]
        name: String,
        /// Batch JSON (see docs/batches.md).
        #[arg(long)]
        input: PathBuf,
        /// Run every backend and compare; exit 1 past the kernel's tolerance.
        #[arg(long)]
        compare: bool,
        /// Where to write the outputs (default: stdout): JSON, or raw output
        /// rows for a `.bin` path. Never overwritten.
        #[arg(long)]
        output: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum RigCommand {
    /// Validate a controller hierarchy JSON; exit 1 with the error.
    Check {
        /// The rig JSON file.
        file: PathBuf,
    },
    /// Write a file's skeleton as a rig JSON, to add limbs, separators,
    /// flags and FABRIK effectors to and pass back as `--rig` (docs/rig.md).
    #[command(
        after_help = "Example:\n  croquis rig export walk.bvh --out walk_rig.json\n  \
(edit walk_rig.json: \"limb\", \"flags\", \"fabrik_effectors\")\n  \
croquis pose walk.bvh --rig walk_rig.json ..."
    )]
    Export {
        /// A glTF, BVH or Croquis JSON file.
        file: PathBuf,
        /// Where to write the rig JSON (never overwritten).
        #[arg(long)]
        out: PathBuf,
    },
    /// Propose joint limits (knee and elbow hinges, hip and shoulder cones)
    /// from a skeleton's names and rest pose, and write the rig JSON with
    /// them, to edit and pass back as `--rig` (docs/rig.md).
    #[command(
        after_help = "Example:\n  croquis rig limits walk.bvh --out walk_rig.json\n  \
(edit the \"limits\" of walk_rig.json)\n  \
croquis trajectory walk.bvh --rig walk_rig.json ..."
    )]
    Limits {
        /// A glTF, BVH or Croquis JSON file.
        file: PathBuf,
        /// A rig JSON to start from (its limits are replaced).
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Where to write the rig JSON (never overwritten).
        #[arg(long)]
        out: PathBuf,
    },
}

/// What a command can fail with.
#[derive(Debug)]
pub(crate) enum CliError {
    /// Wrong arguments.
    Usage(String),
    /// A file could not be read or written.
    Io(String, std::io::Error),
    /// A JSON file is malformed.
    Json(String, serde_json::Error),
    /// The engine failed to open.
    Engine(EngineError),
    /// A kernel run failed.
    Run(RunError),
    /// A model error (rig, clip, import).
    Model(croquis_engine::model::error::ModelError),
    /// An export failed.
    Export(croquis_engine::export::ExportError),
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Usage(m) => write!(f, "{m}"),
            Self::Io(path, e) => write!(f, "{path}: {e}"),
            Self::Json(path, e) => write!(f, "{path}: {e}"),
            Self::Engine(e) => write!(f, "{e}"),
            Self::Run(e) => write!(f, "{e}"),
            Self::Model(e) => write!(f, "{e}"),
            Self::Export(e) => write!(f, "export: {e}"),
        }
    }
}

impl From<EngineError> for CliError {
    fn from(e: EngineError) -> Self {
        Self::Engine(e)
    }
}

impl From<croquis_engine::export::ExportError> for CliError {
    fn from(e: croquis_engine::export::ExportError) -> Self {
        Self::Export(e)
    }
}

impl From<croquis_engine::model::error::ModelError> for CliError {
    fn from(e: croquis_engine::model::error::ModelError) -> Self {
        Self::Model(e)
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("croquis: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Writes `text` to a new file (never over an existing one, never
/// half-written: [`croquis_engine::export::write_new`]).
pub(crate) fn write_new(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    croquis_engine::export::write_new(path, text.as_bytes())
        .map_err(|e| CliError::Io(path.display().to_string(), e))
}

/// Fails when any of `paths` exists, before a command writes the first of
/// them: a command never stops half-way through its outputs.
pub(crate) fn check_new(paths: &[std::path::PathBuf]) -> Result<(), CliError> {
    match paths.iter().find(|p| p.exists()) {
        Some(p) => Err(CliError::Usage(format!(
            "{} exists; outputs are never overwritten (choose another --out)",
            p.display()
        ))),
        None => Ok(()),
    }
}

/// Writes one line to stdout for [`out!`].
pub(crate) fn emit(line: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = writeln!(stdout, "{line}").and_then(|()| stdout.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("croquis: writing to stdout: {e}");
        std::process::exit(1);
    }
}

/// Prints where each kernel step of `tool` ran since the last call.
pub(crate) fn print_steps(tool: &str, engine: &mut Engine) {
    for step in engine.take_steps() {
        out!("{tool}: kernel {step}");
    }
}

/// The engine the command line asks for: `--backend`, else the environment.
fn open_engine(backend: Option<BackendFlag>) -> Result<Engine, CliError> {
    let mut options = EngineOptions::from_env()?;
    if let Some(b) = backend {
        options.backend = b.into();
    }
    Ok(Engine::new(&options)?)
}

fn run(cli: Cli) -> Result<ExitCode, CliError> {
    let backend = cli.backend;
    let ok = match cli.command {
        Command::Batch(args) => {
            let mut options = EngineOptions::from_env()?;
            if let Some(b) = backend {
                options.backend = b.into();
            }
            let name = format!("{:?}", options.backend);
            let mut engine = Engine::new(&options)?;
            let outcome = batch_cmd::run(&mut engine, &args, &name)?;
            return Ok(match (outcome, validation_clean(&engine)) {
                (batch_cmd::Outcome::AllDone, true) => ExitCode::SUCCESS,
                (batch_cmd::Outcome::AllDone, false) => ExitCode::FAILURE,
                (batch_cmd::Outcome::SomeFailed, _) => ExitCode::from(2),
            });
        }
        Command::Info { json } => info(&open_engine(backend)?, json),
        Command::Inspect(args) => inspect_cmd::run(&args),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "croquis", &mut script);
            out!("{}", String::from_utf8_lossy(&script).trim_end());
            Ok(true)
        }
        Command::Pose(args) => {
            let mut engine = open_engine(backend)?;
            out!("{}", pose_cmd::run(&mut engine, &args)?);
            print_steps("pose", &mut engine);
            Ok(validation_clean(&engine))
        }
        Command::Surface(args) => {
            let mut engine = open_engine(backend)?;
            Ok(surface_cmd::run(&mut engine, &args)? & validation_clean(&engine))
        }
        Command::Demo { out } => {
            let mut engine = open_engine(backend)?;
            Ok(demo_cmd::run(&mut engine, &out)? & validation_clean(&engine))
        }
        Command::Rig {
            command: RigCommand::Check { file },
        } => {
            let rig = croquis_engine::model::rig::Rig::from_json_file(&file)?;
            out!(
                "{}: ok, {} controllers, {} roots, {} leaves, {} fabrik effectors",
                file.display(),
                rig.len(),
                rig.roots().len(),
                rig.leaves().len(),
                rig.fabrik_effectors().len()
            );
            Ok(true)
        }
        Command::Rig {
            command: RigCommand::Export { file, out },
        } => {
            let scene = croquis_engine::import::load(&file, &Default::default())?;
            write_new(&out, &scene.rig.to_json())?;
            out!(
                "wrote {} ({} controllers); edit it and pass it as --rig",
                out.display(),
                scene.rig.len()
            );
            Ok(true)
        }
        Command::Rig {
            command: RigCommand::Limits { file, rig, out },
        } => {
            let input = input::InputArgs {
                rig,
                ..Default::default()
            };
            let mut scene = input::open(&file, &input)?;
            let limits = croquis_engine::tools::limits::propose(&scene.rig);
            if limits.is_empty() {
                return Err(CliError::Usage(format!(
                    "{}: no controller is named like a knee, elbow, hip or shoulder \
                     (CMU, Mixamo or knee/elbow/thigh/upperarm names); write \
                     \"limits\" by hand (docs/rig.md)",
                    file.display()
                )));
            }
            for (name, limit) in &limits {
                out!(
                    "{name}: {}",
                    serde_json::to_string(limit).unwrap_or_default()
                );
            }
            scene.rig.set_limits(limits)?;
            write_new(&out, &scene.rig.to_json())?;
            out!(
                "wrote {} ({} limits); edit them and pass the file as --rig",
                out.display(),
                scene.rig.limits().len()
            );
            Ok(true)
        }
        Command::Trajectory(args) => {
            let mut engine = open_engine(backend)?;
            Ok(trajectory_cmd::run(&mut engine, &args)? & validation_clean(&engine))
        }
        Command::Ghosts(args) => {
            out!("{}", ghosts_cmd::run(&args)?);
            Ok(true)
        }
        Command::Select(args) => {
            let mut engine = open_engine(backend)?;
            Ok(select_cmd::run(&mut engine, &args)? & validation_clean(&engine))
        }
        Command::Kernel {
            name,
            input,
            compare,
            output,
        } => {
            let mut options = EngineOptions::from_env()?;
            // One named backend (default: the fastest CPU driver), or all.
            let ran = match backend {
                Some(BackendFlag::CpuSeq) => Ran::CpuSeq,
                Some(BackendFlag::CpuRayon) => Ran::CpuRayon,
                Some(BackendFlag::Vulkan) => Ran::Vulkan,
                Some(BackendFlag::Cpu | BackendFlag::Auto) | None => Ran::Cpu,
            };
            let (mode, needs_gpu) = match compare {
                true => (kernel_cmd::Mode::Compare, false),
                false => (kernel_cmd::Mode::Run(ran), ran == Ran::Vulkan),
            };
            options.backend = if needs_gpu {
                BackendChoice::Vulkan
            } else {
                BackendChoice::Auto
            };
            let engine = Engine::new(&options)?;
            let to = match output {
                Some(path) if path.extension().is_some_and(|e| e == "bin") => {
                    kernel_cmd::Output::Raw(path)
                }
                Some(path) => kernel_cmd::Output::Json(Some(path)),
                None => kernel_cmd::Output::Json(None),
            };
            let (text, pass) = kernel_cmd::run(&engine, &name, &input, mode, &to)?;
            match to {
                kernel_cmd::Output::Json(Some(path)) => write_new(&path, &text)?,
                _ => out!("{text}"),
            }
            Ok(pass & validation_clean(&engine))
        }
    }?;
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Prints any validation-layer messages (`CROQUIS_VALIDATION=1`); false if any.
fn validation_clean(engine: &Engine) -> bool {
    let messages = engine.take_validation_messages();
    for m in &messages {
        eprintln!("croquis: Vulkan validation: {m}");
    }
    messages.is_empty()
}

fn info(engine: &Engine, json: bool) -> Result<bool, CliError> {
    let kernels = kernel_cmd::KERNELS;
    match (engine.device_info(), json) {
        (Some(d), true) => {
            let v = serde_json::json!({
                "backend": "vulkan",
                "device": d.name, "device_type": d.device_type, "api_version": d.api_version,
                "max_storage_buffer_range": d.max_storage_buffer_range,
                "max_workgroup_count_x": d.max_workgroup_count_x,
                "storage_offset_alignment": d.storage_offset_alignment,
                "timestamp_period_ns": d.timestamp_period_ns,
                "unified_memory": d.unified_memory,
                "gpu_min_works": engine.gpu_min_works(),
                "kernels": kernels,
            });
            out!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        }
        (Some(d), false) => {
            out!(
                "backend: vulkan\ndevice: {} ({}, Vulkan {})",
                d.name,
                d.device_type,
                d.api_version
            );
            out!(
                "maxStorageBufferRange: {} bytes",
                d.max_storage_buffer_range
            );
            out!("maxComputeWorkGroupCount[0]: {}", d.max_workgroup_count_x);
            out!("unified memory (no staging copies): {}", d.unified_memory);
            out!(
                "timestamps: {}",
                d.timestamp_period_ns
                    .map_or("no".into(), |p| format!("{p} ns/tick"))
            );
            out!(
                "batches under {} work items stay on the CPU",
                engine.gpu_min_works()
            );
            out!("kernels: {}", kernels.join(", "));
        }
        (None, true) => {
            let v = serde_json::json!({ "backend": "cpu", "reason": engine.fallback_reason(), "kernels": kernels });
            out!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        }
        (None, false) => {
            out!(
                "backend: cpu (rayon, {} threads)",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            );
            if let Some(r) = engine.fallback_reason() {
                out!("no Vulkan device: {r}");
            }
            out!("kernels: {}", kernels.join(", "));
        }
    }
    Ok(true)
}
