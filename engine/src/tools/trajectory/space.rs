//! The spaces a trajectory is shown and drawn in (report §5.1, §5.3).
//!
//! Each space is, at every frame `f` of the edit interval, a camera and an
//! affine map `M_f` from world to a *drawing space*; the trail a host shows
//! is `project(camera_f, M_f · P_f)` and a stroke drawn over it is read in
//! the same space by kernel 1 (`kernels::unproject`), which maps its hits
//! back with `M_f⁻¹`. `r` is the reference frame (the current frame).
//!
//! - **Global**: `M_f = I`, camera = the camera at `r` for every frame (the
//!   viewport's view of the motion trail).
//! - **Local** to a controller `R` held fixed: `M_f = W_R(r) · W_R(f)⁻¹`,
//!   which undoes `R`'s motion, so a hand's trail is seen relative to its
//!   shoulder; camera at `r`.
//! - **Dynamic**: `M_f = I`, camera = the camera at `r` with its image
//!   shifted by `(f − r) · δ` pixels (a clip-space translation folded into
//!   its matrices): the trail is spread across the screen by exactly `δ`
//!   per frame, so on-the-spot motions become readable, and frame `f`'s
//!   point lies exactly where a ghost at `f` drawn with the screen-space
//!   offset `δ` has it (§6): a trajectory drawn through the ghosts is
//!   read in the space they are drawn in.
//! - **Root-stretched dynamic** (SketchiMo's, which the report tried
//!   first, §5.1.3): `M_f = translate((f − r) · s · h)`, where `h` is the
//!   character's heading (the root's local +Z laid flat on the ground,
//!   world +Y up, averaged over the interval) and `s` world units per
//!   frame: time unrolls along the way the character faces, so a walk in
//!   place spreads out as if it travelled, whatever the camera. It needs
//!   the model's root (the report's reason for the screen variant above);
//!   a root facing straight up or down spreads along the camera's right.
//! - **Camera**: `M_f = I`, camera = the animated camera at `f`: the trail as
//!   the render camera sees it frame by frame, so it stays fixed on screen
//!   while the camera moves.

use super::error::TrajectoryError;
use crate::model::camera::CameraTrack;
use crate::model::clip::{Clip, Layer};
use crate::model::rig::Rig;
use crate::model::stroke::StrokeSample;
use croquis_reference::kernels::project::project_point;
use croquis_reference::kernels::unproject::mul_point;
use croquis_reference::layout::{CameraGpu, ScreenPoint, UnprojectFrame};
use glam::{Mat4, Vec2, Vec3, Vec4Swizzles};
use serde::{Deserialize, Serialize};

/// Where a trajectory is drawn (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum Space {
    /// World space, seen by the camera at the reference frame.
    Global,
    /// Relative to another controller, held at its pose of the reference
    /// frame.
    Local {
        /// The controller held fixed.
        relative_to: String,
    },
    /// World space with a screen offset of `offset_px` per frame.
    Dynamic {
        /// Screen offset per frame in pixels (x right, y down).
        offset_px: [f32; 2],
    },
    /// World space unrolled along the character's heading by `per_frame`
    /// world units per frame (SketchiMo's dynamic space).
    DynamicRoot {
        /// World units per frame along the heading.
        per_frame: f32,
    },
    /// World space, each frame seen by the animated camera at that frame.
    Camera,
}

/// A controller's trail over frames, as screen points.
#[derive(Clone, Debug, PartialEq)]
pub struct Trail {
    /// Frame of the first point.
    pub first_frame: i32,
    /// One projected point per frame (flagged when behind the camera).
    pub points: Vec<ScreenPoint>,
}

impl Trail {
    /// The pixels, in frame order (behind-camera points are (0, 0)).
    pub fn pixels(&self) -> Vec<Vec2> {
        self.points.iter().map(|p| Vec2::from(p.pixel)).collect()
    }

    /// Whether every point is in front of the camera.
    pub fn visible(&self) -> bool {
        self.points.iter().all(|p| p.flags == 0)
    }
}

/// The frame rows of `space` for the frames `first..=last`: the camera and
/// drawing-space map of each frame (the unprojection kernel's table).
///
/// `world` holds every controller's world matrix at each frame of the
/// interval, `world_ref` at the reference frame `reference`.
pub fn space_frames(
    rig: &Rig,
    space: &Space,
    camera: &CameraTrack,
    first: i32,
    reference: i32,
    world: &[Vec<Mat4>],
    world_ref: &[Mat4],
) -> Result<Vec<UnprojectFrame>, TrajectoryError> {
    let view = camera.at(reference).to_gpu();
    let fixed = |cam| UnprojectFrame {
        camera: cam,
        to_space: Mat4::IDENTITY,
        from_space: Mat4::IDENTITY,
    };
    let frames = (first..).zip(world);
    match space {
        Space::Global => Ok(world.iter().map(|_| fixed(view)).collect()),
        Space::Camera => Ok(frames.map(|(f, _)| fixed(camera.at(f).to_gpu())).collect()),
        Space::Local { relative_to } => {
            let r =
                rig.index_of(relative_to)
                    .ok_or_else(|| TrajectoryError::UnknownController {
                        name: relative_to.clone(),
                        hint: rig.hint_for(relative_to),
                    })?;
            let held = world_ref[r];
            Ok(world
                .iter()
                .map(|w| UnprojectFrame {
                    camera: view,
                    to_space: held * w[r].inverse(),
                    from_space: w[r] * held.inverse(),
                })
                .collect())
        }
        Space::Dynamic { offset_px } => {
            let delta = Vec2::from(*offset_px);
            if !delta.is_finite() {
                return Err(TrajectoryError::InvalidOffset {
                    x: delta.x,
                    y: delta.y,
                });
            }
            Ok(frames
                .map(|(f, _)| fixed(shifted_image(&view, delta * (f - reference) as f32)))
                .collect())
        }
        Space::DynamicRoot { per_frame } => {
            if !per_frame.is_finite() {
                return Err(TrajectoryError::InvalidOffset {
                    x: *per_frame,
                    y: 0.0,
                });
            }
            let w = heading(rig, world, &view) * *per_frame;
            Ok(shifted(view, first, reference, world.len(), w))
        }
    }
}

/// The translation rows of a space that shifts frame `f` by `(f − r) · w`.
fn shifted(
    view: CameraGpu,
    first: i32,
    reference: i32,
    frames: usize,
    w: Vec3,
) -> Vec<UnprojectFrame> {
    (first..)
        .take(frames)
        .map(|f| {
            let shift = w * (f - reference) as f32;
            UnprojectFrame {
                camera: view,
                to_space: Mat4::from_translation(shift),
                from_space: Mat4::from_translation(-shift),
            }
        })
        .collect()
}

/// The character's mean heading over the frames: its root's local +Z laid
/// on the ground (world +Y up), or the camera's right where that vanishes.
fn heading(rig: &Rig, world: &[Vec<Mat4>], view: &CameraGpu) -> Vec3 {
    let root = rig.roots().first().copied().unwrap_or(0);
    let sum: Vec3 = world
        .iter()
        .filter_map(|w| w.get(root))
        .filter_map(|m| (m.z_axis.xyz() * Vec3::new(1.0, 0.0, 1.0)).try_normalize())
        .sum();
    sum.try_normalize()
        .unwrap_or_else(|| view.forward.xyz().cross(Vec3::Y).normalize_or(Vec3::X))
}

/// `cam` with its image moved by `delta` pixels: `T · view_proj`, where
/// `T` adds the NDC shift times `w` to clip x and y, so every projected
/// point moves by exactly `delta` and every pixel's ray is the unmoved
/// camera's ray at `pixel − delta`.
fn shifted_image(cam: &CameraGpu, delta: Vec2) -> CameraGpu {
    let shift = Vec2::new(
        2.0 * delta.x / cam.viewport.x,
        -2.0 * delta.y / cam.viewport.y,
    );
    let t = Mat4::from_cols(
        glam::Vec4::X,
        glam::Vec4::Y,
        glam::Vec4::Z,
        glam::Vec4::new(shift.x, shift.y, 0.0, 1.0),
    );
    let back = Mat4::from_cols(
        glam::Vec4::X,
        glam::Vec4::Y,
        glam::Vec4::Z,
        glam::Vec4::new(-shift.x, -shift.y, 0.0, 1.0),
    );
    CameraGpu {
        view_proj: t * cam.view_proj,
        inv_view_proj: cam.inv_view_proj * back,
        ..*cam
    }
}

/// Projects world positions (one per row, in frame order) through their
/// rows' drawing spaces: the trail a host draws.
pub fn trail(rows: &[UnprojectFrame], first_frame: i32, positions: &[Vec3]) -> Trail {
    Trail {
        first_frame,
        points: rows
            .iter()
            .zip(positions)
            .map(|(row, &p)| project_point(&row.camera, mul_point(&row.to_space, p)))
            .collect(),
    }
}

/// A stroke that redraws `controller`'s own trail over `first..=last`
/// shifted by `offset_px` pixels, with timestamps at the frame times (and
/// frames, for record mode): what an animator draws to move a path aside,
/// and what batch jobs and the CLI's `--offset` use.
#[allow(clippy::too_many_arguments)]
pub fn offset_stroke(
    rig: &Rig,
    clip: &Clip,
    layers: &[Layer],
    controller: &str,
    (first, last, reference): (i32, i32, i32),
    camera: &CameraTrack,
    space: &Space,
    offset_px: [f32; 2],
    record: bool,
) -> Result<Vec<StrokeSample>, TrajectoryError> {
    let trail = controller_trail(
        rig, clip, layers, controller, first, last, reference, camera, space,
    )?;
    Ok(trail
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| StrokeSample {
            x: p.x + offset_px[0],
            y: p.y + offset_px[1],
            t: k as f32 / clip.frame_rate(),
            frame: record.then_some(first + k as i32),
        })
        .collect())
}

/// The trail of `controller` over `first..=last` in `space`, with the
/// clip (and `layers`) as it is: what a host shows before the animator
/// draws. `reference` is the current frame.
#[allow(clippy::too_many_arguments)]
pub fn controller_trail(
    rig: &Rig,
    clip: &Clip,
    layers: &[Layer],
    controller: &str,
    first: i32,
    last: i32,
    reference: i32,
    camera: &CameraTrack,
    space: &Space,
) -> Result<Trail, TrajectoryError> {
    let clip_range = clip.frame_range().ok_or(TrajectoryError::EmptyClip)?;
    super::check_interval(clip_range, first, last)?;
    super::check_cameras(camera)?;
    let c = rig
        .index_of(controller)
        .ok_or_else(|| TrajectoryError::UnknownController {
            name: controller.into(),
            hint: rig.hint_for(controller),
        })?;
    let world_at = |f: i32| {
        clip.sample_layered(rig, layers, f as f32)
            .world_matrices(rig)
    };
    let world: Vec<Vec<Mat4>> = (first..=last).map(world_at).collect();
    let world_ref = world_at(reference);
    let rows = space_frames(rig, space, camera, first, reference, &world, &world_ref)?;
    let positions: Vec<Vec3> = world.iter().map(|w| w[c].w_axis.xyz()).collect();
    Ok(trail(&rows, first, &positions))
}
