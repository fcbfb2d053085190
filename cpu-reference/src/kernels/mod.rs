//! The reference twins of `shaders/*.comp`, one module per shader.

pub mod project;
