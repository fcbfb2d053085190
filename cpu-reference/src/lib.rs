//! Croquis kernels' contract and CPU reference.
//!
//! - [`kernel`]: the [`Kernel`](kernel::Kernel) trait every data-parallel
//!   kernel implements, the [`Runner`](kernel::Runner) seam through which
//!   all code runs a batch, and the CPU runners.
//! - [`kernels`]: each kernel's per-item function, the reference its GPU
//!   twin `shaders/<name>.comp` must agree with.
//! - [`layout`]: the `#[repr(C)]` Pod rows and constants shared with the
//!   shaders.
//!
//! The data model and the tools built on these kernels live in
//! `croquis-engine`, with the Vulkan backend.

pub mod kernel;
pub mod kernels;
pub mod layout;
