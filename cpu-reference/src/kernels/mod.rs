//! The reference twins of `shaders/*.comp`, one module per shader.

pub mod fabrik;
pub mod project;
pub mod score;
pub mod surface;
pub mod unproject;
