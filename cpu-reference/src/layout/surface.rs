//! Mirrors `shaders/common/surface.glsl`: the rows of kernel 4, bicubic
//! Bézier action-surface evaluation (§4.3).

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

/// One bicubic Bézier patch of an action surface, valid over the frames
/// `[frame0, frame1]`. Mirrors `shaders/common/surface.glsl`.
///
/// `points[4 * j + i]` is `Pᵢⱼ`: `i` runs along the curve (u), `j` in time
/// (t). Column `j = 0` is the first key curve, `j = 3` the second, `j = 1,
/// 2` the two intermediate curves.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfacePatch {
    /// The 16 control points `Pᵢⱼ` in pixels, curve by curve.
    pub points: [[f32; 2]; 16],
    /// Frame at which `t = 0` (the first key).
    pub frame0: f32,
    /// Frame at which `t = 1` (the second key).
    pub frame1: f32,
    /// `1 / (frame1 − frame0)`, computed on the host: a GPU division is
    /// not correctly rounded, a multiplication is.
    pub inv_span: f32,
    /// Padding to a 16-byte multiple.
    pub pad: f32,
}
field_layout!(SurfacePatch {
    points,
    frame0,
    frame1,
    inv_span,
    pad
});

/// One work item: a whole line of action of one patch at one frame.
/// Mirrors `shaders/common/surface.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceItem {
    /// Index of the patch in the table.
    pub patch_index: u32,
    /// The frame to evaluate (clamped to the patch's span).
    pub frame: f32,
}
field_layout!(SurfaceItem { patch_index, frame });

/// One sample of a line of action. Mirrors `shaders/common/surface.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfacePoint {
    /// `S(u, t)` in pixels; (0, 0) when `flags` is not 0.
    pub pixel: [f32; 2],
    /// The sample's curve parameter u in [0, 1].
    pub u: f32,
    /// [`SURFACE_BAD_PATCH`] or [`SURFACE_BAD_FRAME`], or 0.
    pub flags: u32,
}
field_layout!(SurfacePoint { pixel, u, flags });

/// Flag: the item names a patch outside the table.
pub const SURFACE_BAD_PATCH: u32 = 1;
/// Flag: the item's frame gives no time parameter (NaN).
pub const SURFACE_BAD_FRAME: u32 = 2;

/// Push constants of the surface kernel. Mirrors
/// `shaders/common/surface.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// Patches in the table (bounds check on the GPU).
    pub patch_count: u32,
    /// Samples along each line of action (output rows per item); at least 2.
    pub u_samples: u32,
    /// `1 / (u_samples − 1)`, from the host; sample `k < u_samples − 1` has
    /// `u = k · u_step`, the last has `u = 1` exactly.
    pub u_step: f32,
    /// Padding to 16 bytes.
    pub pad: u32,
}
field_layout!(SurfaceParams {
    patch_count,
    u_samples,
    u_step,
    pad
});

impl SurfaceParams {
    /// Parameters for `patch_count` patches and `u_samples` samples per
    /// line (`u_step` derived; fewer than 2 samples gives step 0).
    pub fn new(patch_count: u32, u_samples: u32) -> Self {
        let u_step = if u_samples >= 2 {
            (1.0 / f64::from(u_samples - 1)) as f32
        } else {
            0.0
        };
        Self {
            patch_count,
            u_samples,
            u_step,
            pad: 0,
        }
    }
}
