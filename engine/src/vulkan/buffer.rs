//! Persistently mapped storage buffers.
//!
//! Every buffer is host-visible and coherent: on a device with unified memory
//! (lavapipe, integrated GPUs) the kernels read the mapped memory directly, so
//! no staging copy exists; elsewhere the driver reads it over the bus.

use crate::error::{vk_call, EngineError};
use crate::vulkan::device::Device;
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// Which way the data flows, which picks the memory type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Direction {
    /// Written by the host, read by kernels.
    Upload,
    /// Written by kernels, read back by the host.
    Readback,
}

/// A storage buffer with its mapped allocation.
pub(crate) struct Buffer {
    device: Arc<Device>,
    pub(crate) raw: vk::Buffer,
    allocation: Option<Allocation>,
    /// Size in bytes.
    pub(crate) size: u64,
}

impl Buffer {
    /// Creates a mapped storage buffer of at least `size` bytes.
    pub(crate) fn new(
        device: &Arc<Device>,
        name: &str,
        size: u64,
        dir: Direction,
    ) -> Result<Self, EngineError> {
        let size = size.max(16);
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(vk::BufferUsageFlags::STORAGE_BUFFER)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid create info on a live device.
        let raw = vk_call("vkCreateBuffer", unsafe {
            device.raw.create_buffer(&info, None)
        })?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { device.raw.get_buffer_memory_requirements(raw) };
        let location = match dir {
            Direction::Upload => MemoryLocation::CpuToGpu,
            Direction::Readback => MemoryLocation::GpuToCpu,
        };
        let allocated = device.allocator.lock().ok().and_then(|mut a| {
            a.as_mut().map(|a| {
                a.allocate(&AllocationCreateDesc {
                    name,
                    requirements,
                    location,
                    linear: true,
                    allocation_scheme: AllocationScheme::GpuAllocatorManaged,
                })
            })
        });
        let allocation = match allocated {
            Some(Ok(a)) => a,
            other => {
                // SAFETY: not bound, not in use.
                unsafe { device.raw.destroy_buffer(raw, None) };
                let source = match other {
                    Some(Err(e)) => e,
                    _ => gpu_allocator::AllocationError::Internal("allocator unavailable".into()),
                };
                return Err(EngineError::Allocation {
                    name: name.into(),
                    source,
                });
            }
        };
        // SAFETY: the allocation outlives the binding (freed in Drop).
        let (memory, offset) = (unsafe { allocation.memory() }, allocation.offset());
        let buffer = Self {
            device: device.clone(),
            raw,
            allocation: Some(allocation),
            size,
        };
        // SAFETY: memory satisfies `requirements`; bound once.
        vk_call("vkBindBufferMemory", unsafe {
            device.raw.bind_buffer_memory(raw, memory, offset)
        })?;
        device.name(raw, name);
        Ok(buffer)
    }

    /// The mapped bytes.
    pub(crate) fn bytes(&self) -> &[u8] {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map_or(&[], |s| &s[..self.size as usize])
    }

    /// The mapped bytes, writable.
    pub(crate) fn bytes_mut(&mut self) -> &mut [u8] {
        let size = self.size as usize;
        self.allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .map_or(&mut [], |s| &mut s[..size])
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: callers wait for the queue before dropping buffers in use.
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let (Some(a), Ok(mut alloc)) = (self.allocation.take(), self.device.allocator.lock()) {
            if let Some(alloc) = alloc.as_mut() {
                let _ = alloc.free(a);
            }
        }
    }
}
