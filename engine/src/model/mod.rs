//! The data model: controller hierarchies ([`rig`]), poses, animation
//! curves and clips, cameras and strokes. Everything a tool reads or
//! writes is one of these; none of it runs a kernel.

pub mod camera;
pub mod clip;
pub mod curve;
pub mod error;
pub mod limits;
pub mod pose;
pub mod rig;
pub mod stroke;
pub mod transform;
