//! Croquis engine: the Vulkan compute backend and the facade that routes
//! every kernel to Vulkan or to the CPU reference.
//!
//! Start with [`Engine`]: open it (from the environment or explicit
//! [`EngineOptions`]), open a [`Session`] per kernel with its resident table,
//! and run batches on it.

pub mod engine;
pub mod error;
pub mod layout_check;
pub mod vulkan;

pub use engine::{BackendChoice, Engine, EngineOptions, Ran, RunReport, Session};
pub use error::EngineError;
pub use vulkan::device::{DeviceInfo, Validation};
