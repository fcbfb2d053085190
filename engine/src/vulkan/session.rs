//! A kernel's resident GPU state: table, item and output buffers, descriptor
//! sets, one command buffer, a fence and a timestamp query pool.
//!
//! A host creates one per kernel and reuses it: the table (cameras, rest
//! chains…) is uploaded once and only the items travel on each run.

use crate::error::{vk_call, EngineError};
use crate::layout_check::check_kernel_layout;
use crate::vulkan::buffer::{Buffer, Direction};
use crate::vulkan::chunks::{plan, Chunk, ChunkLimits};
use crate::vulkan::device::Device;
use crate::vulkan::pipeline::{Pipeline, PipelineCache};
use ash::vk;
use croquis_reference::kernel::{work_count, Kernel};
use std::marker::PhantomData;
use std::sync::Arc;

/// What one run cost on the device.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuRunStats {
    /// Kernel time between the first and last dispatch, from timestamps.
    pub kernel_ns: Option<u64>,
    /// Number of dispatches the batch was split into.
    pub dispatches: usize,
}

/// Resident state of one kernel on the device.
pub(crate) struct VulkanSession<K: Kernel> {
    device: Arc<Device>,
    /// The plain build of the kernel's shader.
    pipeline: Arc<Pipeline>,
    /// Where variant pipelines come from.
    cache: Arc<PipelineCache>,
    /// Variants this session has used (and warmed), by define and value.
    variants: Vec<((&'static str, u32), Arc<Pipeline>)>,
    table: Buffer,
    /// The resident table as uploaded (its rows bound, and read by
    /// [`Kernel::variant`]).
    resident: Vec<K::Table>,
    items: Buffer,
    outs: Buffer,
    pool: vk::DescriptorPool,
    sets: Vec<vk::DescriptorSet>,
    command_pool: vk::CommandPool,
    command: vk::CommandBuffer,
    fence: vk::Fence,
    queries: Option<vk::QueryPool>,
    _kernel: PhantomData<fn() -> K>,
}

impl<K: Kernel> VulkanSession<K> {
    /// Creates the session and warms the pipeline with an empty dispatch
    /// (lavapipe compiles a shader at its first dispatch).
    pub(crate) fn new(
        device: &Arc<Device>,
        cache: &Arc<PipelineCache>,
        pipeline: Arc<Pipeline>,
        table: &[K::Table],
    ) -> Result<Self, EngineError> {
        check_kernel_layout::<K>(pipeline.shader).map_err(|detail| {
            EngineError::LayoutMismatch {
                kernel: K::NAME,
                detail,
            }
        })?;
        let name = K::NAME;
        let raw = &device.raw;
        let info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(device.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid create infos on a live device; every handle is
        // destroyed in Drop, null ones included.
        let command_pool = vk_call("vkCreateCommandPool", unsafe {
            raw.create_command_pool(&info, None)
        })?;
        let mut session = Self {
            device: device.clone(),
            pipeline,
            cache: cache.clone(),
            variants: Vec::new(),
            table: Buffer::new(device, &format!("{name}.table"), 16, Direction::Upload)?,
            resident: Vec::new(),
            items: Buffer::new(device, &format!("{name}.items"), 16, Direction::Upload)?,
            outs: Buffer::new(device, &format!("{name}.outs"), 16, Direction::Readback)?,
            pool: vk::DescriptorPool::null(),
            sets: Vec::new(),
            command_pool,
            command: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            queries: None,
            _kernel: PhantomData,
        };
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(command_pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: as above.
        session.command = vk_call("vkAllocateCommandBuffers", unsafe {
            raw.allocate_command_buffers(&alloc)
        })?
        .first()
        .copied()
        .unwrap_or_default();
        // SAFETY: as above.
        session.fence = vk_call("vkCreateFence", unsafe {
            raw.create_fence(&vk::FenceCreateInfo::default(), None)
        })?;
        if device.info.timestamp_period_ns.is_some() {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(2);
            // SAFETY: as above.
            session.queries = Some(vk_call("vkCreateQueryPool", unsafe {
                raw.create_query_pool(&info, None)
            })?);
        }
        device.name(session.command, name);
        device.name(session.fence, name);
        session.set_table(table)?;
        let plain = session.pipeline.clone();
        session.dispatch(&plain, &[], &bytemuck::Zeroable::zeroed())?;
        Ok(session)
    }

    /// Replaces the resident table.
    pub(crate) fn set_table(&mut self, table: &[K::Table]) -> Result<(), EngineError> {
        let bytes: &[u8] = bytemuck::cast_slice(table);
        if bytes.len() as u64 > self.device.info.max_storage_buffer_range {
            return Err(EngineError::TooLarge {
                kernel: K::NAME,
                what: "resident table",
                bytes: bytes.len() as u64,
                limit: self.device.info.max_storage_buffer_range,
            });
        }
        if bytes.len() as u64 > self.table.size {
            self.table = Buffer::new(
                &self.device,
                &format!("{}.table", K::NAME),
                bytes.len() as u64,
                Direction::Upload,
            )?;
        }
        self.table.bytes_mut()[..bytes.len()].copy_from_slice(bytes);
        self.resident.clear();
        self.resident.extend_from_slice(table);
        Ok(())
    }

    /// Runs the kernel on `items`, writing `out`.
    pub(crate) fn run(
        &mut self,
        params: &K::Params,
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<GpuRunStats, EngineError> {
        work_count::<K>(params, items, out.len())?;
        let pipeline = self.pipeline_for(params)?;
        let stats = self.dispatch(&pipeline, bytemuck::cast_slice(items), params)?;
        let out_bytes: &mut [u8] = bytemuck::cast_slice_mut(out);
        out_bytes.copy_from_slice(&self.outs.bytes()[..out_bytes.len()]);
        Ok(stats)
    }

    /// The pipeline a run with `params` uses: the variant that
    /// [`Kernel::variant`] names for the resident table when the shader
    /// table has it and the device can run it (built, checked and warmed
    /// with an empty dispatch on first use), else the plain build.
    fn pipeline_for(&mut self, params: &K::Params) -> Result<Arc<Pipeline>, EngineError> {
        let Some(variant) = K::variant(params, &self.resident) else {
            return Ok(self.pipeline.clone());
        };
        if let Some((_, p)) = self.variants.iter().find(|(v, _)| *v == variant) {
            return Ok(p.clone());
        }
        let Some(shader) = croquis_shaders::shader_variant(K::NAME, variant.0, variant.1)
            .filter(|s| !s.scalar_layout || self.device.info.scalar_block_layout)
        else {
            return Ok(self.pipeline.clone());
        };
        check_kernel_layout::<K>(shader).map_err(|detail| EngineError::LayoutMismatch {
            kernel: K::NAME,
            detail,
        })?;
        let pipeline = self.cache.get(shader)?;
        self.dispatch(&pipeline, &[], &bytemuck::Zeroable::zeroed())?;
        self.variants.push((variant, pipeline.clone()));
        Ok(pipeline)
    }

    /// Runs `pipeline` over `items`. Descriptor sets are allocated with the
    /// plain build's set layout; every variant is reflected from the same
    /// source, so its layouts are identically defined (compatible).
    fn dispatch(
        &mut self,
        pipeline: &Pipeline,
        items: &[u8],
        params: &K::Params,
    ) -> Result<GpuRunStats, EngineError> {
        let per_in = (K::inputs_per_work(params) * size_of::<K::Item>()) as u64;
        let per_out = (K::outputs_per_work(params) * size_of::<K::Out>()) as u64;
        let works = (items.len() as u64).checked_div(per_in).unwrap_or(0);
        let info = &self.device.info;
        let limits = ChunkLimits {
            max_range: info.max_storage_buffer_range,
            alignment: info.storage_offset_alignment,
            max_groups: u64::from(info.max_workgroup_count_x),
            workgroup: pipeline.works_per_group(),
        };
        let chunks = plan(works, per_in, per_out, &limits).ok_or(EngineError::TooLarge {
            kernel: K::NAME,
            what: "one work item",
            bytes: per_in.max(per_out),
            limit: info.max_storage_buffer_range,
        })?;
        // An empty batch still dispatches one empty chunk (the warm-up).
        let chunks = if chunks.is_empty() {
            vec![Chunk { first: 0, count: 0 }]
        } else {
            chunks
        };
        self.reserve(items.len() as u64, works * per_out)?;
        self.items.bytes_mut()[..items.len()].copy_from_slice(items);
        self.write_sets(&chunks, per_in, per_out)?;
        self.record(pipeline, &chunks, params)?;
        self.submit_and_wait()?;
        Ok(GpuRunStats {
            kernel_ns: self.read_timestamps(),
            dispatches: chunks.len(),
        })
    }

    fn reserve(&mut self, item_bytes: u64, out_bytes: u64) -> Result<(), EngineError> {
        if item_bytes > self.items.size {
            let size = item_bytes.next_power_of_two();
            self.items = Buffer::new(
                &self.device,
                &format!("{}.items", K::NAME),
                size,
                Direction::Upload,
            )?;
        }
        if out_bytes > self.outs.size {
            let size = out_bytes.next_power_of_two();
            self.outs = Buffer::new(
                &self.device,
                &format!("{}.outs", K::NAME),
                size,
                Direction::Readback,
            )?;
        }
        Ok(())
    }

    fn write_sets(
        &mut self,
        chunks: &[Chunk],
        per_in: u64,
        per_out: u64,
    ) -> Result<(), EngineError> {
        let raw = &self.device.raw;
        if self.sets.len() < chunks.len() {
            // SAFETY: the fence wait in the last run ended all use of the sets.
            unsafe { raw.destroy_descriptor_pool(self.pool, None) };
            self.pool = vk::DescriptorPool::null();
            self.sets.clear();
            let n = chunks.len() as u32;
            let sizes = [vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::STORAGE_BUFFER)
                .descriptor_count(3 * n)];
            let info = vk::DescriptorPoolCreateInfo::default()
                .max_sets(n)
                .pool_sizes(&sizes);
            // SAFETY: valid create info.
            self.pool = vk_call("vkCreateDescriptorPool", unsafe {
                raw.create_descriptor_pool(&info, None)
            })?;
            let layouts = vec![self.pipeline.set_layout; chunks.len()];
            let alloc = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(self.pool)
                .set_layouts(&layouts);
            // SAFETY: the pool was sized for these sets.
            self.sets = vk_call("vkAllocateDescriptorSets", unsafe {
                raw.allocate_descriptor_sets(&alloc)
            })?;
        }
        let table_range = (self.resident.len() * size_of::<K::Table>()).max(16) as u64;
        for (chunk, &set) in chunks.iter().zip(&self.sets) {
            let table = [vk::DescriptorBufferInfo {
                buffer: self.table.raw,
                offset: 0,
                range: table_range,
            }];
            let items = [range_info(
                &self.items,
                chunk.first * per_in,
                chunk.count * per_in,
            )];
            let outs = [range_info(
                &self.outs,
                chunk.first * per_out,
                chunk.count * per_out,
            )];
            let writes = [(0, &table), (1, &items), (2, &outs)].map(|(binding, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(binding)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .buffer_info(info)
            });
            // SAFETY: the buffers are live and the set is not in use.
            unsafe { raw.update_descriptor_sets(&writes, &[]) };
        }
        Ok(())
    }

    fn record(
        &self,
        pipeline: &Pipeline,
        chunks: &[Chunk],
        params: &K::Params,
    ) -> Result<(), EngineError> {
        let raw = &self.device.raw;
        let cmd = self.command;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the command buffer is not pending (fence waited); every
        // handle recorded is live until the fence signals.
        unsafe {
            vk_call(
                "vkResetCommandBuffer",
                raw.reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty()),
            )?;
            vk_call(
                "vkBeginCommandBuffer",
                raw.begin_command_buffer(cmd, &begin),
            )?;
            if let Some(q) = self.queries {
                raw.cmd_reset_query_pool(cmd, q, 0, 2);
                raw.cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, q, 0);
            }
            raw.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline.raw);
            let wg = pipeline.works_per_group();
            for (chunk, &set) in chunks.iter().zip(&self.sets) {
                raw.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    pipeline.layout,
                    0,
                    &[set],
                    &[],
                );
                let header = [chunk.count as u32, 0, 0, 0];
                let layout = pipeline.layout;
                raw.cmd_push_constants(
                    cmd,
                    layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::cast_slice(&header),
                );
                raw.cmd_push_constants(
                    cmd,
                    layout,
                    vk::ShaderStageFlags::COMPUTE,
                    16,
                    bytemuck::bytes_of(params),
                );
                raw.cmd_dispatch(cmd, chunk.count.div_ceil(wg).max(1) as u32, 1, 1);
            }
            let barrier = vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ);
            raw.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &[barrier],
                &[],
                &[],
            );
            if let Some(q) = self.queries {
                raw.cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, q, 1);
            }
            vk_call("vkEndCommandBuffer", raw.end_command_buffer(cmd))
        }
    }

    fn submit_and_wait(&self) -> Result<(), EngineError> {
        let raw = &self.device.raw;
        let cmds = [self.command];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: recorded above; the fence is unsignalled (reset after each wait).
        unsafe {
            vk_call(
                "vkQueueSubmit",
                raw.queue_submit(self.device.queue, &submit, self.fence),
            )?;
            let waited = raw.wait_for_fences(&[self.fence], true, u64::MAX);
            let reset = raw.reset_fences(&[self.fence]);
            vk_call("vkWaitForFences", waited)?;
            vk_call("vkResetFences", reset)
        }
    }

    fn read_timestamps(&self) -> Option<u64> {
        let (q, period) = (self.queries?, self.device.info.timestamp_period_ns?);
        let mut ticks = [0u64; 2];
        // SAFETY: both queries were written by the completed submission.
        let r = unsafe {
            self.device
                .raw
                .get_query_pool_results(q, 0, &mut ticks, vk::QueryResultFlags::TYPE_64)
        };
        r.ok()?;
        Some((ticks[1].saturating_sub(ticks[0]) as f64 * f64::from(period)) as u64)
    }
}

fn range_info(buffer: &Buffer, offset: u64, bytes: u64) -> vk::DescriptorBufferInfo {
    // A zero-sized range is invalid; an empty chunk binds 16 bytes it never reads.
    let range = if bytes == 0 {
        16.min(buffer.size)
    } else {
        bytes
    };
    vk::DescriptorBufferInfo {
        buffer: buffer.raw,
        offset,
        range,
    }
}

impl<K: Kernel> Drop for VulkanSession<K> {
    fn drop(&mut self) {
        let raw = &self.device.raw;
        // SAFETY: every submission was waited for; null handles are ignored.
        unsafe {
            let _ = raw.queue_wait_idle(self.device.queue);
            if let Some(q) = self.queries {
                raw.destroy_query_pool(q, None);
            }
            raw.destroy_fence(self.fence, None);
            raw.destroy_command_pool(self.command_pool, None);
            raw.destroy_descriptor_pool(self.pool, None);
        }
    }
}
