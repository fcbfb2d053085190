//! Croquis CPU reference: the data model, every algorithm, and the reference
//! implementation of each data-parallel kernel.
//!
//! The kernels' semantics are defined here; the Vulkan backend in
//! `croquis-engine` must agree with them within each kernel's stated
//! tolerance.

pub mod camera;
pub mod clip;
pub mod curve;
pub mod demo;
pub mod error;
pub mod import;
pub mod kernel;
pub mod kernels;
pub mod layout;
pub mod pose;
pub mod rig;
pub mod stroke;
pub mod svg;
pub mod transform;
