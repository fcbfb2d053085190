//! Croquis CPU reference: the data model, every algorithm, and the reference
//! implementation of each data-parallel kernel.
//!
//! The kernels' semantics are defined here; the Vulkan backend in
//! `croquis-engine` must agree with them within each kernel's stated
//! tolerance.

pub mod angle_length;
pub mod bodyline;
pub mod camera;
pub mod chain;
pub mod clip;
pub mod curve;
pub mod demo;
pub mod error;
pub mod fabrik;
pub mod ghost;
pub mod import;
pub mod kernel;
pub mod kernels;
pub mod layout;
pub mod loa;
pub mod multi_select;
pub mod pose;
pub mod posing;
pub mod rig;
pub mod stroke;
pub mod surface;
pub mod svg;
pub mod trajectory;
pub mod transform;
