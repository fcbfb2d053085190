//! Compute pipelines built from the reflected shader table.

use crate::error::{vk_call, EngineError};
use crate::vulkan::device::Device;
use crate::vulkan::disk_cache::DiskCache;
use ash::vk;
use croquis_shaders::Shader;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A compute pipeline and the layouts its descriptor sets and push
/// constants need, all derived from naga's reflection of the shader.
pub(crate) struct Pipeline {
    device: Arc<Device>,
    pub(crate) shader: &'static Shader,
    pub(crate) set_layout: vk::DescriptorSetLayout,
    pub(crate) layout: vk::PipelineLayout,
    pub(crate) raw: vk::Pipeline,
}

impl Pipeline {
    /// Builds the pipeline for one reflected shader through `cache`.
    pub(crate) fn new(
        device: &Arc<Device>,
        shader: &'static Shader,
        cache: vk::PipelineCache,
    ) -> Result<Self, EngineError> {
        if shader.scalar_layout && !device.info.scalar_block_layout {
            return Err(EngineError::Unavailable(format!(
                "shader `{}` needs the scalarBlockLayout feature, which {} lacks",
                shader.name, device.info.name
            )));
        }
        if shader.push_constant_size > device.info.max_push_constants {
            return Err(EngineError::TooLarge {
                kernel: shader.name,
                what: "push-constant block",
                bytes: u64::from(shader.push_constant_size),
                limit: u64::from(device.info.max_push_constants),
            });
        }
        let bindings: Vec<_> = shader
            .bindings
            .iter()
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b.binding)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let raw_device = &device.raw;
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: valid create info on a live device.
        let set_layout = vk_call("vkCreateDescriptorSetLayout", unsafe {
            raw_device.create_descriptor_set_layout(&info, None)
        })?;
        let mut pipeline = Self {
            device: device.clone(),
            shader,
            set_layout,
            layout: vk::PipelineLayout::null(),
            raw: vk::Pipeline::null(),
        };
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .size(shader.push_constant_size)];
        let layouts = [set_layout];
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: as above.
        pipeline.layout = vk_call("vkCreatePipelineLayout", unsafe {
            raw_device.create_pipeline_layout(&info, None)
        })?;
        let info = vk::ShaderModuleCreateInfo::default().code(shader.spirv);
        // SAFETY: the SPIR-V was validated by naga at build time.
        let module = vk_call("vkCreateShaderModule", unsafe {
            raw_device.create_shader_module(&info, None)
        })?;
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(pipeline.layout)];
        // SAFETY: as above; the module may be destroyed once the pipeline exists.
        let created = unsafe {
            let r = raw_device.create_compute_pipelines(cache, &info, None);
            raw_device.destroy_shader_module(module, None);
            r
        };
        pipeline.raw = match created {
            Ok(p) => p.first().copied().unwrap_or_default(),
            Err((_, result)) => {
                return Err(EngineError::Vulkan {
                    call: "vkCreateComputePipelines",
                    result,
                })
            }
        };
        device.name(pipeline.raw, shader.name);
        device.name(pipeline.layout, shader.name);
        Ok(pipeline)
    }

    /// Threads per workgroup along x.
    pub(crate) fn workgroup_size(&self) -> u32 {
        self.shader.workgroup_size[0].max(1)
    }

    /// Work items one workgroup covers: threads × works per invocation.
    pub(crate) fn works_per_group(&self) -> u64 {
        u64::from(self.workgroup_size()) * u64::from(self.shader.works_per_invocation.max(1))
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: sessions using this pipeline hold an Arc to it and wait for
        // their fence before dropping; null handles are ignored by Vulkan.
        unsafe {
            self.device.raw.destroy_pipeline(self.raw, None);
            self.device.raw.destroy_pipeline_layout(self.layout, None);
            self.device
                .raw
                .destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

/// The pipelines built so far on one device, by shader table name (plain
/// builds and variants alike), shared by the backend and its sessions so
/// that each shader is built once however many sessions use it, and
/// compiled once across runs through the [`DiskCache`].
pub(crate) struct PipelineCache {
    device: Arc<Device>,
    built: Mutex<HashMap<&'static str, Arc<Pipeline>>>,
    disk: DiskCache,
    dir: Option<PathBuf>,
}

impl PipelineCache {
    /// An empty table for `device`, its compiles cached in `dir` (`None`:
    /// in memory only, and no first-compile notice).
    pub(crate) fn new(device: &Arc<Device>, dir: Option<&Path>) -> Self {
        Self {
            device: device.clone(),
            built: Mutex::default(),
            disk: DiskCache::open(device, dir),
            dir: dir.map(Path::to_path_buf),
        }
    }

    /// Shader names the on-disk cache held when the device opened.
    pub(crate) fn loaded(&self) -> &[String] {
        self.disk.loaded()
    }

    /// The pipeline of `shader`, built on first request.
    pub(crate) fn get(&self, shader: &'static Shader) -> Result<Arc<Pipeline>, EngineError> {
        let mut built = self
            .built
            .lock()
            .map_err(|_| EngineError::Unavailable("pipeline cache poisoned".into()))?;
        if let Some(p) = built.get(shader.name) {
            return Ok(p.clone());
        }
        if self.disk.note_build(shader.name) {
            if let Some(dir) = &self.dir {
                // Before the wait, not after: lavapipe's JIT can take tens
                // of seconds on the first run.
                eprintln!(
                    "croquis: compiling GPU kernel `{}` (first run on this device; cached in {})…",
                    shader.name,
                    dir.display()
                );
            }
        }
        let p = Arc::new(Pipeline::new(&self.device, shader, self.disk.raw)?);
        built.insert(shader.name, p.clone());
        Ok(p)
    }
}
