//! Mirrors `shaders/common/project.glsl`.

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

/// A world point to project with one of the table's cameras.
/// Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectItem {
    /// World position (metres).
    pub position: [f32; 3],
    /// Index of the camera (usually the frame) in the camera table.
    pub camera: u32,
}
field_layout!(ProjectItem { position, camera });

/// A projected point. Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScreenPoint {
    /// Pixel position, origin top-left, y down.
    pub pixel: [f32; 2],
    /// Depth in 0..1 (Vulkan clip depth).
    pub depth: f32,
    /// [`SCREEN_BEHIND`] and/or [`SCREEN_BAD_CAMERA`], or 0.
    pub flags: u32,
}
field_layout!(ScreenPoint {
    pixel,
    depth,
    flags
});

/// Flag: the point is at or behind the camera plane; `pixel` is (0, 0).
pub const SCREEN_BEHIND: u32 = 1;
/// Flag: the item names a camera outside the table; `pixel` is (0, 0).
pub const SCREEN_BAD_CAMERA: u32 = 2;

/// Push constants of the projection kernel. Mirrors `shaders/common/project.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectParams {
    /// Number of cameras in the table (bounds check on the GPU).
    pub camera_count: u32,
    /// Padding to 16 bytes.
    pub pad: [u32; 3],
}
field_layout!(ProjectParams { camera_count, pad });

/// Clip-space w below which a point counts as behind the camera.
pub const MIN_CLIP_W: f32 = 1e-6;
