//! The Vulkan compute backend: one file per Vulkan concept.

pub mod buffer;
pub mod chunks;
pub mod device;
pub mod pipeline;
pub mod session;

use crate::error::EngineError;
use croquis_reference::kernel::Kernel;
use device::Device;
use pipeline::Pipeline;
use session::VulkanSession;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// An open device and the pipelines built on it so far.
pub struct VulkanBackend {
    device: Arc<Device>,
    pipelines: Mutex<HashMap<&'static str, Arc<Pipeline>>>,
}

impl VulkanBackend {
    /// Wraps an open device.
    pub fn new(device: Device) -> Self {
        Self {
            device: Arc::new(device),
            pipelines: Mutex::default(),
        }
    }

    /// The device.
    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }

    /// A resident session for kernel `K`, its pipeline built (once) and warmed.
    pub fn session<K: Kernel>(&self, table: &[K::Table]) -> Result<VulkanSession<K>, EngineError> {
        let pipeline = self.pipeline(K::NAME)?;
        VulkanSession::new(&self.device, pipeline, table)
    }

    fn pipeline(&self, name: &'static str) -> Result<Arc<Pipeline>, EngineError> {
        let shader = croquis_shaders::shader(name).ok_or(EngineError::NoShader(name))?;
        let mut cache = self
            .pipelines
            .lock()
            .map_err(|_| EngineError::Unavailable("pipeline cache poisoned".into()))?;
        if let Some(p) = cache.get(name) {
            return Ok(p.clone());
        }
        let p = Arc::new(Pipeline::new(&self.device, shader)?);
        cache.insert(name, p.clone());
        Ok(p)
    }
}
