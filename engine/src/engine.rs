//! The facade hosts and the CLI use: picks a backend, opens kernel
//! sessions, and routes each run to the CPU or the device by size.

use crate::error::EngineError;
use crate::vulkan::device::{Device, DeviceInfo, Validation};
use crate::vulkan::session::{GpuRunStats, VulkanSession};
use crate::vulkan::VulkanBackend;
use croquis_reference::kernel::{run_par, run_seq, work_count, Kernel};

/// Which backend the engine should use (`CROQUIS_BACKEND`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// Vulkan when a device opens, else the CPU with a log line.
    #[default]
    Auto,
    /// CPU reference, one thread.
    CpuSeq,
    /// CPU reference, rayon.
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
            "cpu" => Ok(Self::Cpu),
            "vulkan" => Ok(Self::Vulkan),
            other => Err(format!(
                "unknown backend `{other}` (auto, cpu-seq, cpu, vulkan)"
            )),
        }
    }
}

/// Where a run actually went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ran {
    /// CPU, one thread.
    CpuSeq,
    /// CPU, rayon.
    Cpu,
    /// The Vulkan device.
    Vulkan,
}

/// Work items below which a run stays on the CPU when the engine routes by
/// size: a GPU round trip costs ~120 µs on lavapipe, which a small batch
/// finishes on the CPU long before. Override with `CROQUIS_GPU_MIN_WORKS`.
pub const DEFAULT_GPU_MIN_WORKS: usize = 4096;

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
    /// to the device.
    pub gpu_min_works: Option<usize>,
    /// Caps the bytes one dispatch binds per buffer below the device's
    /// `maxStorageBufferRange` (bounds per-dispatch memory; tests use it to
    /// force batch splitting on a device with a large limit).
    pub max_dispatch_bytes: Option<u64>,
}

impl EngineOptions {
    /// Options from `CROQUIS_BACKEND`, `CROQUIS_DEVICE`, `CROQUIS_VALIDATION`
    /// and `CROQUIS_GPU_MIN_WORKS`.
    pub fn from_env() -> Result<Self, EngineError> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let backend = match var("CROQUIS_BACKEND") {
            Some(b) => b.parse().map_err(EngineError::Unavailable)?,
            None => BackendChoice::Auto,
        };
        let validation = match var("CROQUIS_VALIDATION").as_deref() {
            Some("1") => Validation::Required,
            _ => Validation::Off,
        };
        let gpu_min_works = var("CROQUIS_GPU_MIN_WORKS").and_then(|v| v.parse().ok());
        Ok(Self {
            backend,
            validation,
            device_filter: var("CROQUIS_DEVICE"),
            gpu_min_works,
            max_dispatch_bytes: None,
        })
    }
}

/// The engine: an optional Vulkan backend plus the CPU reference.
pub struct Engine {
    choice: BackendChoice,
    vulkan: Option<VulkanBackend>,
    fallback: Option<String>,
    gpu_min_works: usize,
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
                    (Some(VulkanBackend::new(d)), None)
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
        Ok(Self {
            choice: options.backend,
            vulkan,
            fallback,
            gpu_min_works: options.gpu_min_works.unwrap_or(DEFAULT_GPU_MIN_WORKS),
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

    /// Opens a session for kernel `K` with its resident table.
    pub fn session<K: Kernel>(&self, table: &[K::Table]) -> Result<Session<K>, EngineError> {
        let gpu = match &self.vulkan {
            Some(v) => Some(v.session::<K>(table)?),
            None => None,
        };
        Ok(Session {
            table: table.to_vec(),
            gpu,
            choice: self.choice,
            gpu_min_works: self.gpu_min_works,
        })
    }
}

/// One kernel's state across runs (see [`VulkanSession`] for the device side).
pub struct Session<K: Kernel> {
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

impl<K: Kernel> Session<K> {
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
        let works = work_count::<K>(params, items, out.len())?;
        let ran = match (self.choice, self.gpu.is_some()) {
            (BackendChoice::CpuSeq, _) => Ran::CpuSeq,
            (BackendChoice::Cpu, _) | (BackendChoice::Auto, false) => Ran::Cpu,
            (BackendChoice::Vulkan, _) => Ran::Vulkan,
            (BackendChoice::Auto, true) if works < self.gpu_min_works => Ran::Cpu,
            (BackendChoice::Auto, true) => Ran::Vulkan,
        };
        self.run_on(ran, params, items, out)
    }

    /// Runs on the named backend, whatever the routing would pick.
    pub fn run_on(
        &mut self,
        ran: Ran,
        params: &K::Params,
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<RunReport, EngineError> {
        let gpu = match ran {
            Ran::CpuSeq => {
                run_seq::<K>(params, &self.table, items, out)?;
                None
            }
            Ran::Cpu => {
                run_par::<K>(params, &self.table, items, out)?;
                None
            }
            Ran::Vulkan => {
                let g = self
                    .gpu
                    .as_mut()
                    .ok_or(EngineError::Unavailable("no Vulkan device is open".into()))?;
                Some(g.run(params, items, out)?)
            }
        };
        Ok(RunReport { ran, gpu })
    }
}
