//! `croquis`: the command-line face of the engine.

mod demo_cmd;
mod kernel_cmd;
mod pose_cmd;
mod select_cmd;
mod surface_cmd;
mod trajectory_cmd;

use clap::{Parser, Subcommand, ValueEnum};
use croquis_engine::{BackendChoice, Engine, EngineError, EngineOptions, Ran};
use std::path::PathBuf;
use std::process::ExitCode;

/// Sketch-based character animation engine (CPU reference + Vulkan compute).
#[derive(Parser)]
#[command(name = "croquis", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Backend, device name and limits.
    Info {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Rig (controller hierarchy) tools.
    Rig {
        #[command(subcommand)]
        command: RigCommand,
    },
    /// Run the built-in demo scene and write its pictures and data.
    Demo {
        /// Output folder (created if needed; existing files are never overwritten).
        #[arg(long)]
        out: PathBuf,
    },
    /// Which character, ghost and bodyline a stroke selects (docs/select.md).
    Select(select_cmd::SelectArgs),
    /// Animate key lines of action (action surface or angle-length) and
    /// write the per-frame lines as JSON and SVG (docs/surface.md).
    Surface(surface_cmd::SurfaceArgs),
    /// Apply one trajectory edit (a drawn path) to a glTF or BVH clip and
    /// write the edited clip plus an SVG of the trails (docs/trajectory.md).
    Trajectory(trajectory_cmd::TrajectoryArgs),
    /// Pose the demo character with a drawn line of action (§2).
    Pose(pose_cmd::PoseArgs),
    /// Run one kernel on a JSON batch, or compare every backend on it.
    Kernel {
        /// Kernel name (e.g. `project`).
        name: String,
        /// Batch JSON (see docs/batches.md).
        #[arg(long)]
        input: PathBuf,
        /// Backend to run on.
        #[arg(long, value_enum, default_value_t = BackendArg::Cpu)]
        backend: BackendArg,
        /// Run every backend and compare; exit 1 past the kernel's tolerance.
        #[arg(long)]
        compare: bool,
        /// Where to write the outputs (default: stdout). Never overwritten.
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
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendArg {
    /// CPU reference, one thread.
    CpuSeq,
    /// CPU reference, rayon.
    Cpu,
    /// Vulkan compute.
    Vulkan,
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
    /// The engine failed.
    Engine(EngineError),
    /// A model error (rig, clip, import).
    Model(croquis_reference::error::ModelError),
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Usage(m) => write!(f, "{m}"),
            Self::Io(path, e) => write!(f, "{path}: {e}"),
            Self::Json(path, e) => write!(f, "{path}: {e}"),
            Self::Engine(e) => write!(f, "{e}"),
            Self::Model(e) => write!(f, "{e}"),
        }
    }
}

impl From<EngineError> for CliError {
    fn from(e: EngineError) -> Self {
        Self::Engine(e)
    }
}

impl From<croquis_reference::error::ModelError> for CliError {
    fn from(e: croquis_reference::error::ModelError) -> Self {
        Self::Model(e)
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("croquis: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Writes `text` to a new file; an existing file is never overwritten.
pub(crate) fn write_new(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| CliError::Io(path.display().to_string(), e))?;
    f.write_all(text.as_bytes())
        .map_err(|e| CliError::Io(path.display().to_string(), e))
}

fn run(cli: Cli) -> Result<bool, CliError> {
    match cli.command {
        Command::Info { json } => info(json),
        Command::Pose(args) => {
            println!("{}", pose_cmd::run(&args)?);
            Ok(true)
        }
        Command::Surface(args) => surface_cmd::run(&args),
        Command::Demo { out } => {
            let engine = Engine::from_env()?;
            Ok(demo_cmd::run(&engine, &out)? & validation_clean(&engine))
        }
        Command::Rig {
            command: RigCommand::Check { file },
        } => {
            let rig = croquis_reference::rig::Rig::from_json_file(&file)?;
            println!(
                "{}: ok, {} controllers, {} roots, {} leaves, {} fabrik effectors",
                file.display(),
                rig.len(),
                rig.roots().len(),
                rig.leaves().len(),
                rig.fabrik_effectors().len()
            );
            Ok(true)
        }
        Command::Trajectory(args) => {
            let engine = Engine::from_env()?;
            Ok(trajectory_cmd::run(&engine, &args)? & validation_clean(&engine))
        }
        Command::Select(args) => {
            let engine = Engine::from_env()?;
            Ok(select_cmd::run(&engine, &args)? & validation_clean(&engine))
        }
        Command::Kernel {
            name,
            input,
            backend,
            compare,
            output,
        } => {
            let mut options = EngineOptions::from_env()?;
            let (mode, needs_gpu) = match (compare, backend) {
                (true, _) => (kernel_cmd::Mode::Compare, false),
                (false, BackendArg::CpuSeq) => (kernel_cmd::Mode::Run(Ran::CpuSeq), false),
                (false, BackendArg::Cpu) => (kernel_cmd::Mode::Run(Ran::Cpu), false),
                (false, BackendArg::Vulkan) => (kernel_cmd::Mode::Run(Ran::Vulkan), true),
            };
            options.backend = if needs_gpu {
                BackendChoice::Vulkan
            } else {
                BackendChoice::Auto
            };
            let engine = Engine::new(&options)?;
            let (text, pass) = kernel_cmd::run(&engine, &name, &input, mode)?;
            match output {
                Some(path) => write_new(&path, &text)?,
                None => println!("{text}"),
            }
            Ok(pass & validation_clean(&engine))
        }
    }
}

/// Prints any validation-layer messages (`CROQUIS_VALIDATION=1`); false if any.
fn validation_clean(engine: &Engine) -> bool {
    let messages = engine.take_validation_messages();
    for m in &messages {
        eprintln!("croquis: Vulkan validation: {m}");
    }
    messages.is_empty()
}

fn info(json: bool) -> Result<bool, CliError> {
    let engine = Engine::from_env()?;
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
            println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        }
        (Some(d), false) => {
            println!(
                "backend: vulkan\ndevice: {} ({}, Vulkan {})",
                d.name, d.device_type, d.api_version
            );
            println!(
                "maxStorageBufferRange: {} bytes",
                d.max_storage_buffer_range
            );
            println!("maxComputeWorkGroupCount[0]: {}", d.max_workgroup_count_x);
            println!("unified memory (no staging copies): {}", d.unified_memory);
            println!(
                "timestamps: {}",
                d.timestamp_period_ns
                    .map_or("no".into(), |p| format!("{p} ns/tick"))
            );
            println!(
                "batches under {} work items stay on the CPU",
                engine.gpu_min_works()
            );
            println!("kernels: {}", kernels.join(", "));
        }
        (None, true) => {
            let v = serde_json::json!({ "backend": "cpu", "reason": engine.fallback_reason(), "kernels": kernels });
            println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        }
        (None, false) => {
            println!(
                "backend: cpu (rayon, {} threads)",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            );
            if let Some(r) = engine.fallback_reason() {
                println!("no Vulkan device: {r}");
            }
            println!("kernels: {}", kernels.join(", "));
        }
    }
    Ok(true)
}
