//! Kernel 4, bicubic Bézier action-surface evaluation (§4.3): the twin of
//! `shaders/surface.comp`.
//!
//! One work item = one patch at one frame; it writes the whole line of
//! action at that frame, `u_samples` rows. Choosing (patch, frame) rather
//! than (patch, u, frame) items keeps a scrub request small (one row per
//! character) and computes the time basis once per line. Each sample is
//! `S(u, t) = Σⱼ (Σᵢ Bᵢ(u) Pᵢⱼ) Bⱼ(t)`: the four curves are evaluated in u
//! first (they are the surface's state at fixed times), then the four
//! points are blended in t, in the same operation order as the shader.

use crate::kernel::{table_count, BatchError, Kernel};
use crate::layout::{
    SurfaceItem, SurfaceParams, SurfacePatch, SurfacePoint, SURFACE_BAD_FRAME, SURFACE_BAD_PATCH,
};
use glam::Vec2;

/// The cubic Bernstein basis at `t`, `[(1−t)³, 3t(1−t)², 3t²(1−t), t³]`, in
/// the operation order `shaders/common/surface.glsl` uses (so CPU and GPU
/// round alike).
#[inline]
pub fn bernstein3(t: f32) -> [f32; 4] {
    let s = 1.0 - t;
    [s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t]
}

/// The time parameter of `frame` in `patch`: 0 at or before `frame0`, 1 at
/// or after `frame1` (so key times give the key curves exactly), else
/// `(frame − frame0) · inv_span`; `None` for NaN.
pub fn patch_time(patch: &SurfacePatch, frame: f32) -> Option<f32> {
    if frame.is_nan() {
        return None;
    }
    if frame <= patch.frame0 {
        return Some(0.0);
    }
    if frame >= patch.frame1 {
        return Some(1.0);
    }
    let t = (frame - patch.frame0) * patch.inv_span;
    if t.is_nan() {
        None
    } else {
        Some(t.clamp(0.0, 1.0))
    }
}

/// The curve parameter of sample `k`: `k · u_step`, and exactly 1 for the
/// last sample.
pub fn u_at(params: &SurfaceParams, k: u32) -> f32 {
    if k + 1 >= params.u_samples {
        1.0
    } else {
        k as f32 * params.u_step
    }
}

/// `S(u, t)` given the Bernstein weights `bu = B(u)` and `bt = B(t)`: u
/// first (the four column curves), then t.
pub fn eval_patch(patch: &SurfacePatch, bu: &[f32; 4], bt: &[f32; 4]) -> Vec2 {
    let p = |i: usize, j: usize| Vec2::from(patch.points[4 * j + i]);
    let mut s = Vec2::ZERO;
    for (j, btj) in bt.iter().enumerate() {
        let mut c = p(0, j) * bu[0];
        c += p(1, j) * bu[1];
        c += p(2, j) * bu[2];
        c += p(3, j) * bu[3];
        s += c * *btj;
    }
    s
}

/// The action-surface kernel.
pub struct Surface;

impl Kernel for Surface {
    const NAME: &'static str = "surface";
    type Params = SurfaceParams;
    type Table = SurfacePatch;
    type Item = SurfaceItem;
    type Out = SurfacePoint;

    fn check_table(params: &SurfaceParams, table: &[SurfacePatch]) -> Result<(), BatchError> {
        table_count::<Self>("patch_count", params.patch_count, table.len())
    }

    fn outputs_per_work(params: &SurfaceParams) -> usize {
        params.u_samples as usize
    }

    /// Pixels: both sides compute the same correctly rounded operations in
    /// the same order, so the bound is a few ulps of on-screen coordinates.
    fn tolerance() -> f32 {
        1e-3
    }

    fn difference(a: &SurfacePoint, b: &SurfacePoint) -> f32 {
        if a.flags != b.flags {
            return f32::INFINITY;
        }
        let d = [a.pixel[0] - b.pixel[0], a.pixel[1] - b.pixel[1], a.u - b.u];
        d.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    fn eval(
        params: &SurfaceParams,
        patches: &[SurfacePatch],
        input: &[SurfaceItem],
        out: &mut [SurfacePoint],
    ) {
        let item = &input[0];
        let patch = if item.patch_index < params.patch_count {
            patches.get(item.patch_index as usize)
        } else {
            None
        };
        let (patch, t, flags) = match patch {
            None => (None, 0.0, SURFACE_BAD_PATCH),
            Some(p) => match patch_time(p, item.frame) {
                Some(t) => (Some(p), t, 0),
                None => (None, 0.0, SURFACE_BAD_FRAME),
            },
        };
        let bt = bernstein3(t);
        for (k, o) in out.iter_mut().enumerate() {
            let u = u_at(params, k as u32);
            let pixel = match patch {
                Some(p) => eval_patch(p, &bernstein3(u), &bt).to_array(),
                None => [0.0; 2],
            };
            *o = SurfacePoint { pixel, u, flags };
        }
    }
}
