//! Every `#[repr(C)]` Pod struct shared with a shader, in one place.
//!
//! Each struct names the GLSL header it mirrors; field names match the GLSL
//! member names so the engine's layout test can compare them with the
//! layout naga reflects from the compiled SPIR-V. Never use a bare `Vec3`
//! here: std430 aligns `vec3` to 16 bytes.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec4};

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

/// One frame's camera as the kernels see it. Mirrors `shaders/common/camera.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct CameraGpu {
    /// Projection × view (world → clip), Vulkan depth 0..1, NDC y up.
    pub view_proj: Mat4,
    /// Inverse of `view_proj` (clip → world), for screen rays.
    pub inv_view_proj: Mat4,
    /// Camera position (w = 1) for a perspective camera; for an orthographic
    /// one, w = 0 and xyz is unused.
    pub eye: Vec4,
    /// Unit view direction in world space (w = 0).
    pub forward: Vec4,
    /// Viewport width, height in pixels; z, w unused.
    pub viewport: Vec4,
}
field_layout!(CameraGpu { view_proj, inv_view_proj, eye, forward, viewport });

/// A world point to project with one of the table's cameras.
/// Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ProjectItem {
    /// World position (metres).
    pub position: [f32; 3],
    /// Index of the camera (usually the frame) in the camera table.
    pub camera: u32,
}
field_layout!(ProjectItem { position, camera });

/// A projected point. Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ScreenPoint {
    /// Pixel position, origin top-left, y down.
    pub pixel: [f32; 2],
    /// Depth in 0..1 (Vulkan clip depth).
    pub depth: f32,
    /// [`SCREEN_BEHIND`] and/or [`SCREEN_BAD_CAMERA`], or 0.
    pub flags: u32,
}
field_layout!(ScreenPoint { pixel, depth, flags });

/// Flag: the point is at or behind the camera plane; `pixel` is (0, 0).
pub const SCREEN_BEHIND: u32 = 1;
/// Flag: the item names a camera outside the table; `pixel` is (0, 0).
pub const SCREEN_BAD_CAMERA: u32 = 2;

/// Push constants of the projection kernel. Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ProjectParams {
    /// Number of cameras in the table (bounds check on the GPU).
    pub camera_count: u32,
    /// Padding to 16 bytes.
    pub pad: [u32; 3],
}
field_layout!(ProjectParams { camera_count, pad });
