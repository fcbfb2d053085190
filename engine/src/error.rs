//! The engine's one error type.

use ash::vk;
use croquis_reference::kernel::BatchError;

/// Everything the engine can fail at, each naming what failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EngineError {
    /// The Vulkan loader (libvulkan) could not be loaded.
    #[error("Vulkan loader not found: {0}")]
    Loader(String),
    /// A Vulkan call returned an error.
    #[error("{call} failed: {result}")]
    Vulkan {
        /// The Vulkan entry point that failed.
        call: &'static str,
        /// Its result code.
        result: vk::Result,
    },
    /// No device matched: none present, none Vulkan 1.2+, or the
    /// `CROQUIS_DEVICE` filter matched none.
    #[error("no usable Vulkan device: {0}")]
    NoDevice(String),
    /// Validation was required but the Khronos layer is not installed.
    #[error("VK_LAYER_KHRONOS_validation was required but is not installed")]
    NoValidationLayer,
    /// A GPU memory allocation failed.
    #[error("GPU allocation `{name}` failed: {source}")]
    Allocation {
        /// Debug name of the allocation.
        name: String,
        /// What gpu-allocator said.
        source: gpu_allocator::AllocationError,
    },
    /// The kernel has no compiled shader.
    #[error("no compiled shader named `{0}`")]
    NoShader(&'static str),
    /// The Rust Pod layout and the shader's reflected std430 layout differ.
    #[error("layout mismatch in kernel `{kernel}`: {detail}")]
    LayoutMismatch {
        /// Kernel name.
        kernel: &'static str,
        /// The first difference found.
        detail: String,
    },
    /// The batch is malformed (see [`BatchError`]).
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// One row is larger than the device's storage-buffer range, or the
    /// resident table is, so the batch cannot be split to fit.
    #[error("kernel `{kernel}`: {what} of {bytes} bytes exceeds maxStorageBufferRange {limit}")]
    TooLarge {
        /// Kernel name.
        kernel: &'static str,
        /// Which buffer.
        what: &'static str,
        /// Its size.
        bytes: u64,
        /// The device limit.
        limit: u64,
    },
    /// A `CROQUIS_*` environment variable holds a value it cannot take.
    #[error("{var}={value:?} is not valid: expected {expected}")]
    Environment {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// What it takes.
        expected: &'static str,
    },
    /// The Vulkan backend was asked for but is not available.
    #[error("the Vulkan backend is unavailable: {0}")]
    Unavailable(String),
}

/// Maps a `vk::Result` to an error naming the call.
pub(crate) fn vk_call<T>(call: &'static str, r: Result<T, vk::Result>) -> Result<T, EngineError> {
    r.map_err(|result| EngineError::Vulkan { call, result })
}
