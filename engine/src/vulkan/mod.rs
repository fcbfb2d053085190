//! The Vulkan compute backend: one file per Vulkan concept.

pub(crate) mod buffer;
pub(crate) mod chunks;
pub(crate) mod device;
pub(crate) mod disk_cache;
pub(crate) mod pipeline;
pub(crate) mod session;

use crate::error::EngineError;
use croquis_reference::kernel::Kernel;
use device::Device;
use pipeline::PipelineCache;
use session::VulkanSession;
use std::sync::Arc;

/// An open device and the pipelines built on it so far.
pub(crate) struct VulkanBackend {
    device: Arc<Device>,
    pipelines: Arc<PipelineCache>,
}

impl VulkanBackend {
    /// Wraps an open device; compiled pipelines are cached in
    /// `cache_dir` across runs when it is given.
    pub(crate) fn new(device: Device, cache_dir: Option<&std::path::Path>) -> Self {
        let device = Arc::new(device);
        Self {
            pipelines: Arc::new(PipelineCache::new(&device, cache_dir)),
            device,
        }
    }

    /// Shader names the on-disk pipeline cache held when the device opened.
    pub(crate) fn cached_pipelines(&self) -> &[String] {
        self.pipelines.loaded()
    }

    /// The device.
    pub(crate) fn device(&self) -> &Arc<Device> {
        &self.device
    }

    /// A resident session for kernel `K`, its pipeline built (once) and
    /// warmed; the session builds and warms the shader variants its runs
    /// ask for ([`Kernel::variant`]) on first use, through the same cache.
    pub(crate) fn session<K: Kernel>(
        &self,
        table: &[K::Table],
    ) -> Result<VulkanSession<K>, EngineError> {
        let shader = croquis_shaders::shader(K::NAME).ok_or(EngineError::NoShader(K::NAME))?;
        let pipeline = self.pipelines.get(shader)?;
        VulkanSession::new(&self.device, &self.pipelines, pipeline, table)
    }
}
