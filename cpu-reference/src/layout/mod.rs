//! Every `#[repr(C)]` Pod struct shared with a shader, one file per
//! shader header (`shaders/common/<name>.glsl` ↔ `layout/<name>.rs`).
//!
//! Each struct names the GLSL header it mirrors; field names match the GLSL
//! member names so the engine's layout test can compare them with the
//! layout naga reflects from the compiled SPIR-V. Never use a bare `Vec3`
//! here: std430 aligns `vec3` to 16 bytes.

/// Field names and byte offsets of a Pod struct, for the layout test.
pub trait FieldLayout {
    /// `(name, offset)` of every field, in declaration order.
    const FIELDS: &'static [(&'static str, usize)];
}

/// Lists a struct's fields with their offsets (see [`FieldLayout`]).
#[macro_export]
macro_rules! field_layout {
    ($ty:ty { $($field:ident),* $(,)? }) => {
        impl $crate::layout::FieldLayout for $ty {
            const FIELDS: &'static [(&'static str, usize)] =
                &[$((stringify!($field), core::mem::offset_of!($ty, $field))),*];
        }
    };
}

mod camera;
mod fabrik;
mod project;
mod score;
mod surface;
mod unproject;

pub use camera::*;
pub use fabrik::*;
pub use project::*;
pub use score::*;
pub use surface::*;
pub use unproject::*;
