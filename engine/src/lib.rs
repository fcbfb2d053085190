//! Croquis engine: the library hosts and the CLI depend on.
//!
//! - [`model`]: rigs, poses, curves, clips, cameras, strokes;
//! - [`import`]: rigs and clips from glTF 2.0 and BVH files;
//! - [`tools`]: the report's tools (bodyline selection, line-of-action
//!   posing, multi-character and ghost selection, action surfaces,
//!   trajectory edits with FABRIK following);
//! - [`Engine`]: the Vulkan compute backend and the CPU reference behind
//!   one [`Runner`]: every tool takes a runner, so every tool runs on every
//!   backend.
//!
//! Start with [`Engine::from_env`] (or [`Engine::new`] with
//! [`EngineOptions`]), load a file with [`import::load`], and hand the
//! engine to a tool, e.g. [`tools::trajectory::edit`].

pub mod batch;
#[cfg(any(test, feature = "demo"))]
pub mod demo;
mod engine;
mod error;
pub mod export;
pub mod import;
pub mod layout_check;
pub mod model;
pub mod session;
pub mod tools;
mod vulkan;

pub use croquis_reference::kernel::{CpuRunner, Kernel, Ran, RunError, Runner};
pub use croquis_reference::{kernel, kernels, layout};
pub use engine::{
    BackendChoice, Engine, EngineOptions, KernelSession, RunReport, Step, CPU_DEVICE_MIN_WORKS,
    DEFAULT_GPU_MIN_WORKS,
};
pub use error::EngineError;
pub use vulkan::device::{DeviceInfo, Validation};
pub use vulkan::session::GpuRunStats;
