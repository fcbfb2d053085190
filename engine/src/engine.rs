//! The facade hosts and the CLI use: picks a backend, routes each run to
//! the CPU or the device by size, and keeps each kernel's table resident
//! on the device between runs. [`Engine`] is a [`Runner`], so every tool
//! runs through it.

use crate::error::EngineError;
use crate::vulkan::device::{Device, DeviceInfo, Validation};
use crate::vulkan::session::{GpuRunStats, VulkanSession};
use crate::vulkan::VulkanBackend;
use croquis_reference::kernel::{Checked, CpuRunner, Kernel, Ran, RunError, Runner};
use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::path::PathBuf;

/// Which backend the engine should use (`CROQUIS_BACKEND`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// Vulkan when a device opens, else the CPU with a log line.
    #[default]
    Auto,
    /// CPU reference, one thread.
    CpuSeq,
    /// CPU reference, rayon over the per-item function.
    CpuRayon,
    /// CPU, each kernel's fastest driver (FABRIK: SIMD blocks).
    Cpu,
    /// Vulkan only; no device is an error.
    Vulkan,
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "cpu-seq" => Ok(Self::CpuSeq),
            "cpu-rayon" => Ok(Self::CpuRayon),
            "cpu" => Ok(Self::Cpu),
            "vulkan" => Ok(Self::Vulkan),
            other => Err(format!(
                "unknown backend `{other}` (auto, cpu-seq, cpu-rayon, cpu, vulkan)"
            )),
        }
    }
}

/// Work items below which a run stays on the CPU when the engine routes by
/// size: a GPU round trip costs ~120 µs on lavapipe, which a small batch
/// finishes on the CPU long before. Override with `CROQUIS_GPU_MIN_WORKS`.
/// On a CPU-type device the default is [`CPU_DEVICE_MIN_WORKS`].
pub const DEFAULT_GPU_MIN_WORKS: usize = 4096;

/// The routing threshold by default on a CPU-type Vulkan device
/// (lavapipe): none, every batch stays on the CPU route. Such a device
/// computes on the same cores after a copy in and out, and was slower than
/// the CPU route for every kernel at every size measured (docs/batches.md);
/// an explicit threshold still sends batches to it.
pub const CPU_DEVICE_MIN_WORKS: usize = usize::MAX;

/// How to open an engine.
#[derive(Clone, Debug, Default)]
pub struct EngineOptions {
    /// Backend selection.
    pub backend: BackendChoice,
    /// Run under the Khronos validation layer.
    pub validation: Validation,
    /// Substring of the device name to pick (`CROQUIS_DEVICE`).
    pub device_filter: Option<String>,
    /// Routing threshold (see [`DEFAULT_GPU_MIN_WORKS`]); 0 sends everything
    /// to the device. `None`: the default for the device opened
    /// ([`CPU_DEVICE_MIN_WORKS`] on a CPU-type one).
    pub gpu_min_works: Option<usize>,
    /// Caps the bytes one dispatch binds per buffer below the device's
    /// `maxStorageBufferRange` (bounds per-dispatch memory; tests use it to
    /// force batch splitting on a device with a large limit).
    pub max_dispatch_bytes: Option<u64>,
    /// Folder where compiled GPU pipelines are kept across runs
    /// (`CROQUIS_CACHE_DIR`, else the user cache folder; `off` for none).
    /// `None`: compiled each time the engine opens.
    pub pipeline_cache_dir: Option<PathBuf>,
}

/// `CROQUIS_CACHE_DIR`, else `$XDG_CACHE_HOME/croquis`, else
/// `$HOME/.cache/croquis`; `off` (or no home) for none.
fn cache_dir_from_env() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    match var("CROQUIS_CACHE_DIR") {
        Some(v) if v == "off" => None,
        Some(v) => Some(PathBuf::from(v)),
        None => var("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".cache")))
            .map(|d| d.join("croquis")),
    }
}

impl EngineOptions {
    /// Options from `CROQUIS_BACKEND`, `CROQUIS_DEVICE`, `CROQUIS_VALIDATION`,
    /// `CROQUIS_GPU_MIN_WORKS` and `CROQUIS_CACHE_DIR` (`CROQUIS_SIMD` is
    /// checked too); a value
    /// a variable cannot take is an [`EngineError::Environment`], never
    /// silently the default.
    pub fn from_env() -> Result<Self, EngineError> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let bad =
            |var: &'static str, value: String, expected: &'static str| EngineError::Environment {
                var,
                value,
                expected,
            };
        let backend = match var("CROQUIS_BACKEND") {
            Some(b) => b.parse().map_err(|_| {
                bad(
                    "CROQUIS_BACKEND",
                    b,
                    "auto, cpu-seq, cpu-rayon, cpu or vulkan",
                )
            })?,
            None => BackendChoice::Auto,
        };
        let validation = match var("CROQUIS_VALIDATION").as_deref() {
            Some("1") => Validation::Required,
            Some("0") | None => Validation::Off,
            Some(other) => return Err(bad("CROQUIS_VALIDATION", other.into(), "0 or 1")),
        };
        // Read by the FABRIK SIMD driver itself; checked here so that a
        // typo is an error rather than the default build.
        if let Some(v) = var("CROQUIS_SIMD") {
            if !matches!(v.as_str(), "avx2" | "baseline") {
                return Err(bad("CROQUIS_SIMD", v, "avx2 or baseline"));
            }
        }
        let gpu_min_works =
            match var("CROQUIS_GPU_MIN_WORKS") {
                Some(v) => Some(v.trim().parse::<usize>().map_err(|_| {
                    bad("CROQUIS_GPU_MIN_WORKS", v, "a whole number of work items")
                })?),
                None => None,
            };
        Ok(Self {
            backend,
            validation,
            device_filter: var("CROQUIS_DEVICE"),
            gpu_min_works,
            max_dispatch_bytes: None,
            pipeline_cache_dir: cache_dir_from_env(),
        })
    }
}

/// The engine: an optional Vulkan backend plus the CPU reference.
pub struct Engine {
    choice: BackendChoice,
    vulkan: Option<VulkanBackend>,
    fallback: Option<String>,
    gpu_min_works: usize,
    /// One resident device session per kernel run through [`Runner`].
    resident: HashMap<TypeId, Box<dyn Any + Send>>,
    table_uploads: u64,
    steps: Vec<Step>,
}

/// Most [`Step`]s kept between two [`Engine::take_steps`]: a host that
/// never reads them keeps a bounded log.
const MAX_STEPS: usize = 256;

/// One kernel run through the engine's [`Runner`]: what ran where.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    /// Kernel name.
    pub kernel: &'static str,
    /// Work items in the batch.
    pub works: usize,
    /// Where it ran.
    pub ran: Ran,
    /// The CPU driver, when it ran on the CPU (`seq`, `rayon`, `simd-rayon`).
    pub driver: Option<&'static str>,
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({} works) on {}", self.kernel, self.works, self.ran)?;
        match self.driver {
            Some(d) => write!(f, " ({d})"),
            None => Ok(()),
        }
    }
}

/// A kernel's device session and a copy of the table it holds, so a run
/// re-uploads the table only when it changed.
struct Resident<K: Kernel> {
    session: VulkanSession<K>,
    table: Vec<u8>,
}

impl Engine {
    /// Opens the engine. With [`BackendChoice::Auto`], a missing device is
    /// not an error: the engine logs one line to stderr and uses the CPU.
    pub fn new(options: &EngineOptions) -> Result<Self, EngineError> {
        let wants_gpu = matches!(options.backend, BackendChoice::Auto | BackendChoice::Vulkan);
        let (vulkan, fallback) = if wants_gpu {
            match Device::open(options.validation, options.device_filter.as_deref()) {
                Ok(mut d) => {
                    if let Some(cap) = options.max_dispatch_bytes {
                        d.cap_storage_range(cap);
                    }
                    let cache = options.pipeline_cache_dir.as_deref();
                    (Some(VulkanBackend::new(d, cache)), None)
                }
                Err(e) if options.backend == BackendChoice::Auto => {
                    eprintln!("croquis: no Vulkan device ({e}); using the CPU reference");
                    (None, Some(e.to_string()))
                }
                Err(e) => return Err(e),
            }
        } else {
            (None, None)
        };
        let on_cpu_device = vulkan.as_ref().is_some_and(|v| v.device().info().is_cpu);
        let default_threshold = match on_cpu_device {
            true => CPU_DEVICE_MIN_WORKS,
            false => DEFAULT_GPU_MIN_WORKS,
        };
        Ok(Self {
            choice: options.backend,
            vulkan,
            fallback,
            gpu_min_works: options.gpu_min_works.unwrap_or(default_threshold),
            resident: HashMap::new(),
            table_uploads: 0,
            steps: Vec::with_capacity(MAX_STEPS),
        })
    }

    /// Opens with [`EngineOptions::from_env`].
    pub fn from_env() -> Result<Self, EngineError> {
        Self::new(&EngineOptions::from_env()?)
    }

    /// The device, when the Vulkan backend is open.
    pub fn device_info(&self) -> Option<&DeviceInfo> {
        self.vulkan.as_ref().map(|v| v.device().info())
    }

    /// Kernels whose GPU pipelines the on-disk cache held when the engine
    /// opened (empty without a device or a cache folder, or on a first run).
    pub fn cached_pipelines(&self) -> &[String] {
        self.vulkan.as_ref().map_or(&[], |v| v.cached_pipelines())
    }

    /// Why the engine fell back to the CPU, if it did.
    pub fn fallback_reason(&self) -> Option<&str> {
        self.fallback.as_deref()
    }

    /// Validation-layer messages since the last call (empty without a device).
    pub fn take_validation_messages(&self) -> Vec<String> {
        self.vulkan
            .as_ref()
            .map(|v| v.device().take_messages())
            .unwrap_or_default()
    }

    /// The routing threshold in work items.
    pub fn gpu_min_works(&self) -> usize {
        self.gpu_min_works
    }

    /// The kernel runs since the last call, oldest first (at most 256 are
    /// kept): what the CLI prints as "where each step ran".
    pub fn take_steps(&mut self) -> Vec<Step> {
        // The log keeps its full capacity, so logging a run never
        // allocates (a host's steady state allocates nothing).
        std::mem::replace(&mut self.steps, Vec::with_capacity(MAX_STEPS))
    }

    /// How many times [`Runner::run`] uploaded a kernel's table to the
    /// device: once per kernel while the table stays the same.
    pub fn table_uploads(&self) -> u64 {
        self.table_uploads
    }

    /// Where a batch of `works` items goes.
    fn route(&self, works: usize) -> Ran {
        route(
            self.choice,
            self.vulkan.is_some(),
            works,
            self.gpu_min_works,
        )
    }

    /// Runs `K` on the device through its resident session, uploading the
    /// table only when it differs from the one resident.
    fn run_resident<K: Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<(), EngineError> {
        let vulkan = self
            .vulkan
            .as_ref()
            .ok_or_else(|| EngineError::Unavailable("no Vulkan device is open".into()))?;
        let bytes: &[u8] = bytemuck::cast_slice(table);
        let entry = match self.resident.entry(TypeId::of::<K>()) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(v) => {
                self.table_uploads += 1;
                v.insert(Box::new(Resident::<K> {
                    session: vulkan.session::<K>(table)?,
                    table: bytes.to_vec(),
                }))
            }
        };
        let resident = entry
            .downcast_mut::<Resident<K>>()
            .ok_or(EngineError::NoShader(K::NAME))?;
        if resident.table != bytes {
            resident.session.set_table(table)?;
            resident.table.clear();
            resident.table.extend_from_slice(bytes);
            self.table_uploads += 1;
        }
        resident.session.run(params, items, out)?;
        Ok(())
    }

    /// Opens a session for kernel `K` with its resident table.
    pub fn session<K: Kernel>(&self, table: &[K::Table]) -> Result<KernelSession<K>, EngineError> {
        let gpu = match &self.vulkan {
            Some(v) => Some(v.session::<K>(table)?),
            None => None,
        };
        Ok(KernelSession {
            table: table.to_vec(),
            gpu,
            choice: self.choice,
            gpu_min_works: self.gpu_min_works,
        })
    }
}

/// Where `choice` sends a batch of `works` items.
fn route(choice: BackendChoice, has_gpu: bool, works: usize, gpu_min_works: usize) -> Ran {
    match (choice, has_gpu) {
        (BackendChoice::CpuSeq, _) => Ran::CpuSeq,
        (BackendChoice::CpuRayon, _) => Ran::CpuRayon,
        (BackendChoice::Cpu, _) | (BackendChoice::Auto, false) => Ran::Cpu,
        (BackendChoice::Vulkan, _) => Ran::Vulkan,
        (BackendChoice::Auto, true) if works < gpu_min_works => Ran::Cpu,
        (BackendChoice::Auto, true) => Ran::Vulkan,
    }
}

/// The CPU runner standing for a CPU [`Ran`].
fn cpu_runner(ran: Ran) -> CpuRunner {
    match ran {
        Ran::CpuSeq => CpuRunner::Seq,
        Ran::CpuRayon => CpuRunner::Rayon,
        _ => CpuRunner::Fast,
    }
}

/// The CPU driver name a CPU run of `K` uses.
fn driver<K: Kernel>(ran: Ran) -> Option<&'static str> {
    match ran {
        Ran::CpuSeq => Some("seq"),
        Ran::CpuRayon => Some("rayon"),
        Ran::Cpu => Some(K::CPU_DRIVER),
        Ran::Vulkan => None,
    }
}

impl From<EngineError> for RunError {
    fn from(e: EngineError) -> Self {
        match e {
            EngineError::Batch(b) => RunError::Batch(b),
            other => RunError::Backend {
                backend: "vulkan",
                source: Box::new(other),
            },
        }
    }
}

impl Runner for Engine {
    /// Routes by the engine's choice and the batch size; on the device, the
    /// kernel's session and table stay resident between runs.
    fn run<K: Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<Ran, RunError> {
        let batch = Checked::<K>::new(params, table, items, out.len())?;
        let works = batch.works();
        let ran = self.route(works);
        match ran {
            Ran::Vulkan => self.run_resident::<K>(params, table, items, out)?,
            cpu => {
                cpu_runner(cpu).run_checked(&batch, out)?;
            }
        }
        if self.steps.len() < MAX_STEPS {
            self.steps.push(Step {
                kernel: K::NAME,
                works,
                ran,
                driver: driver::<K>(ran),
            });
        }
        Ok(ran)
    }
}

/// One kernel's explicit device state across runs, for callers that manage
/// residency themselves and want device statistics (benches, equivalence
/// tests); tools use the engine's [`Runner`] instead.
pub struct KernelSession<K: Kernel> {
    table: Vec<K::Table>,
    gpu: Option<VulkanSession<K>>,
    choice: BackendChoice,
    gpu_min_works: usize,
}

/// What a run did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunReport {
    /// Where it ran.
    pub ran: Ran,
    /// Device statistics when it ran on Vulkan.
    pub gpu: Option<GpuRunStats>,
}

impl<K: Kernel> KernelSession<K> {
    /// Replaces the resident table on every backend.
    pub fn set_table(&mut self, table: &[K::Table]) -> Result<(), EngineError> {
        if let Some(g) = &mut self.gpu {
            g.set_table(table)?;
        }
        self.table.clear();
        self.table.extend_from_slice(table);
        Ok(())
    }

    /// The resident table.
    pub fn table(&self) -> &[K::Table] {
        &self.table
    }

    /// Whether this session can run on the device.
    pub fn has_gpu(&self) -> bool {
        self.gpu.is_some()
    }

    /// Runs where the engine's choice and the batch size say.
    pub fn run(
        &mut self,
        params: &K::Params,
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<RunReport, EngineError> {
        let batch = Checked::<K>::new(params, &self.table, items, out.len())?;
        let ran = route(
            self.choice,
            self.gpu.is_some(),
            batch.works(),
            self.gpu_min_works,
        );
        run_checked_on(&mut self.gpu, ran, &batch, out)
    }

    /// Runs on the named backend, whatever the routing would pick.
    pub fn run_on(
        &mut self,
        ran: Ran,
        params: &K::Params,
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<RunReport, EngineError> {
        let batch = Checked::<K>::new(params, &self.table, items, out.len())?;
        run_checked_on(&mut self.gpu, ran, &batch, out)
    }
}

/// A [`KernelSession`]'s run of a batch it checked (its resident table)
/// on `ran`, with the batch error kept typed.
fn run_checked_on<K: Kernel>(
    gpu: &mut Option<VulkanSession<K>>,
    ran: Ran,
    batch: &Checked<K>,
    out: &mut [K::Out],
) -> Result<RunReport, EngineError> {
    let gpu = match ran {
        Ran::Vulkan => {
            let g = gpu
                .as_mut()
                .ok_or(EngineError::Unavailable("no Vulkan device is open".into()))?;
            Some(g.run(batch.params(), batch.items(), out)?)
        }
        cpu => {
            match cpu_runner(cpu).run_checked(batch, out) {
                Ok(_) => {}
                Err(RunError::Batch(b)) => return Err(EngineError::Batch(b)),
                Err(other) => return Err(EngineError::Unavailable(other.to_string())),
            }
            None
        }
    };
    Ok(RunReport { ran, gpu })
}
