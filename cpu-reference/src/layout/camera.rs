//! Mirrors `shaders/common/camera.glsl`.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec4};
use serde::{Deserialize, Serialize};

/// One frame's camera as the kernels see it. Mirrors `shaders/common/camera.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
field_layout!(CameraGpu {
    view_proj,
    inv_view_proj,
    eye,
    forward,
    viewport
});
