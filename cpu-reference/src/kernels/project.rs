//! Batched projection of world points to screen pixels: the twin of
//! `shaders/project.comp`. Scoring and trails project frames × controllers.

use crate::kernel::{table_count, BatchError, Kernel};
use crate::layout::{
    CameraGpu, ProjectItem, ProjectParams, ScreenPoint, MIN_CLIP_W, SCREEN_BAD_CAMERA,
    SCREEN_BEHIND,
};
use glam::{Vec3, Vec4};

/// World → clip with the same operation order as the shader (no fused
/// multiply-add), so both backends round identically.
pub fn to_clip(cam: &CameraGpu, p: Vec3) -> Vec4 {
    let m = &cam.view_proj;
    let mut c = m.x_axis * p.x;
    c += m.y_axis * p.y;
    c += m.z_axis * p.z;
    c + m.w_axis
}

/// Projects one world point to pixels (origin top-left, y down).
pub fn project_point(cam: &CameraGpu, p: Vec3) -> ScreenPoint {
    let clip = to_clip(cam, p);
    if clip.w.is_nan() || clip.w <= MIN_CLIP_W {
        return ScreenPoint {
            flags: SCREEN_BEHIND,
            ..ScreenPoint::default()
        };
    }
    let ndc = clip / clip.w;
    let half_w = 0.5 * cam.viewport.x;
    let half_h = 0.5 * cam.viewport.y;
    ScreenPoint {
        pixel: [(ndc.x + 1.0) * half_w, (1.0 - ndc.y) * half_h],
        depth: ndc.z,
        flags: 0,
    }
}

/// The projection kernel: one item = one point seen by one table camera.
pub struct Project;

impl Kernel for Project {
    const NAME: &'static str = "project";
    type Params = ProjectParams;
    type Table = CameraGpu;
    type Item = ProjectItem;
    type Out = ScreenPoint;

    fn check_table(params: &ProjectParams, table: &[CameraGpu]) -> Result<(), BatchError> {
        table_count::<Self>("camera_count", params.camera_count, table.len())
    }

    fn tolerance() -> f32 {
        1e-4
    }

    fn difference(a: &ScreenPoint, b: &ScreenPoint) -> f32 {
        if a.flags != b.flags {
            return f32::INFINITY;
        }
        let d = [
            a.pixel[0] - b.pixel[0],
            a.pixel[1] - b.pixel[1],
            a.depth - b.depth,
        ];
        d.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    fn eval(
        _: &ProjectParams,
        cameras: &[CameraGpu],
        input: &[ProjectItem],
        out: &mut [ScreenPoint],
    ) {
        let item = &input[0];
        out[0] = match cameras.get(item.camera as usize) {
            Some(cam) => project_point(cam, Vec3::from(item.position)),
            None => ScreenPoint {
                flags: SCREEN_BAD_CAMERA,
                ..ScreenPoint::default()
            },
        };
    }
}
