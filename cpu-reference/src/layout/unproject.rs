//! Mirrors `shaders/common/unproject.glsl`: the rows of kernel 1, the
//! per-frame trajectory unprojection (report §5.3).

use super::CameraGpu;
use bytemuck::{Pod, Zeroable};
use glam::Mat4;
use serde::{Deserialize, Serialize};

/// One frame of the edit interval as the kernel sees it: the camera that
/// displays the frame and the space the trail is drawn in (§5.1).
/// Mirrors `shaders/common/unproject.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnprojectFrame {
    /// The camera the stroke was drawn over for this frame.
    pub camera: CameraGpu,
    /// World → drawing space at this frame (affine; identity for the
    /// global and camera spaces).
    pub to_space: Mat4,
    /// Drawing space → world: the inverse of `to_space`.
    pub from_space: Mat4,
}
field_layout!(UnprojectFrame {
    camera,
    to_space,
    from_space
});

/// |n · d| below which a ray counts as parallel to a plane (the kernel's
/// flag [`UNPROJECT_PARALLEL`] and the model's `Ray::hit_plane` alike).
/// Mirrors `PARALLEL_EPS` in `shaders/common/unproject.glsl`.
pub const PARALLEL_EPS: f32 = 1e-6;

/// `UnprojectItem::mode`: plane through the old position whose normal is
/// the camera's view direction (no axis locked).
pub const MODE_CAMERA_PLANE: u32 = 0;
/// Plane through the old position, normal = `axis` (one locked axis).
pub const MODE_AXIS_PLANE: u32 = 1;
/// Line through the old position along `axis` (two locked axes): the point
/// of the line whose screen position is nearest the stroke point, in
/// perspective too (`kernels::unproject::line_hit`).
pub const MODE_AXIS_LINE: u32 = 2;

/// One controller at one frame. Mirrors `shaders/common/unproject.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnprojectItem {
    /// World → parent-local at this frame (inverse of the parent's world
    /// matrix), so the kernel also returns the animation-curve value.
    pub parent_inv: Mat4,
    /// Old world position of the controller at this frame.
    pub position: [f32; 3],
    /// Row of the frame table ([`UnprojectFrame`]).
    pub frame: u32,
    /// World-space lock axis for [`MODE_AXIS_PLANE`] (the plane normal) and
    /// [`MODE_AXIS_LINE`] (the line direction); unused otherwise. Need not
    /// be unit length.
    pub axis: [f32; 3],
    /// [`MODE_CAMERA_PLANE`], [`MODE_AXIS_PLANE`] or [`MODE_AXIS_LINE`].
    pub mode: u32,
    /// The stroke point assigned to this frame (pixels, top-left, y down).
    pub pixel: [f32; 2],
    /// Padding to a 16-byte multiple.
    pub pad: [u32; 2],
}
field_layout!(UnprojectItem {
    parent_inv,
    position,
    frame,
    axis,
    mode,
    pixel,
    pad
});

/// The controller's new position. Mirrors `shaders/common/unproject.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnprojectOut {
    /// New world position; the old one when `flags` is not 0.
    pub world: [f32; 3],
    /// 0, or the `UNPROJECT_*` flags saying why the old position was kept.
    pub flags: u32,
    /// `world` in the parent's space (the translation curves' value).
    pub local: [f32; 3],
    /// Ray parameter of the hit in drawing space: `hit = near + t·dir` with
    /// `kernels::unproject::pixel_ray`'s near point and (unnormalised)
    /// direction, so `t ≥ 0` beyond the near plane (line mode: of the
    /// hit's foot on that ray, the hit being off it); 0 when flagged.
    pub t: f32,
}
field_layout!(UnprojectOut {
    world,
    flags,
    local,
    t
});

/// Flag: the ray is parallel to the plane (or, in line mode, the view runs
/// along the line); the old position is kept.
pub const UNPROJECT_PARALLEL: u32 = 1;
/// Flag: the plane is hit before the near plane (behind the camera); the
/// old position is kept.
pub const UNPROJECT_BEHIND: u32 = 2;
/// Flag: the item's frame is outside the table; the old position is kept.
pub const UNPROJECT_BAD_FRAME: u32 = 4;
/// Flag: the result is not finite (degenerate camera or space matrix); the
/// old position is kept.
pub const UNPROJECT_NON_FINITE: u32 = 8;
/// Flag: `mode` is not one of the `MODE_*` values; the old position is kept.
pub const UNPROJECT_BAD_MODE: u32 = 16;

/// Push constants of the unprojection kernel.
/// Mirrors `shaders/common/unproject.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnprojectParams {
    /// Rows in the frame table (bounds check on the GPU).
    pub frame_count: u32,
    /// Padding to 16 bytes.
    pub pad: [u32; 3],
}
field_layout!(UnprojectParams { frame_count, pad });
