//! Animating a clip's line of action (§4 applied to a character): key
//! lines of action are fitted to the clip's bodyline at key frames (§2.6),
//! interpolated over time (an action surface, §4.3, or angle–length,
//! §4.2), and at every frame the bodyline is posed with that frame's line
//! (§2.3) and keyed. What `croquis surface FILE --bodyline` runs.

use crate::model::camera::Camera;
use crate::model::clip::Clip;
use crate::model::error::ModelError;
use crate::model::rig::Rig;
use crate::tools::bodyline::Bodyline;
use crate::tools::loa::{FrameLoa, KeyCurve, KeyLoa, LoaError};
use crate::tools::posing::{loa_from_pose, pose_with_loa, LoaPoseOptions, PoseError};
use croquis_reference::kernels::project::project_point;
use glam::Vec2;

/// Why a clip's line of action cannot be animated.
#[derive(Debug, thiserror::Error)]
pub enum SurfacePoseError {
    /// A key line of action could not be fitted or interpolated.
    #[error("line of action: {0}")]
    Loa(#[from] LoaError),
    /// A frame could not be posed.
    #[error("frame {frame}: {source}")]
    Pose {
        /// The frame.
        frame: f32,
        /// Why.
        source: PoseError,
    },
    /// A pose could not be keyed.
    #[error("keying: {0}")]
    Key(#[from] ModelError),
}

/// The clip's bodyline at each of `key_frames`, projected by `camera` and
/// fitted by a cubic (§2.6): key lines of action that reproduce the clip.
pub fn key_loas_from_clip(
    rig: &Rig,
    clip: &Clip,
    camera: &Camera,
    bodyline: &Bodyline,
    key_frames: &[f32],
    alpha: f32,
) -> Result<Vec<KeyLoa>, LoaError> {
    key_frames
        .iter()
        .map(|&frame| {
            let pose = clip.sample(rig, frame);
            Ok(KeyLoa {
                frame,
                curve: KeyCurve::Bezier(loa_from_pose(rig, &pose, camera, bodyline, alpha)?),
                intermediate: None,
            })
        })
        .collect()
}

/// What [`pose_frames`] did.
#[derive(Clone, Debug)]
pub struct PosedFrames {
    /// The clip with the bodyline keyed at every line's frame.
    pub clip: Clip,
    /// Channel keys written, over all frames.
    pub keyed_channels: usize,
    /// The largest distance (pixels) from a posed bodyline controller to
    /// its frame's line of action.
    pub max_deviation_px: f32,
    /// The same for the clip before posing: how far its bodyline was from
    /// the lines (with lines fitted to the clip, what a cubic misses).
    pub clip_deviation_px: f32,
}

/// Poses `bodyline` at every line's frame with that line of action
/// (drawn from the bodyline's start to its end) and keys the pose.
pub fn pose_frames(
    rig: &Rig,
    clip: &Clip,
    camera: &Camera,
    bodyline: &Bodyline,
    lines: &[FrameLoa],
    options: &LoaPoseOptions,
) -> Result<PosedFrames, SurfacePoseError> {
    let cam = camera.to_gpu();
    let mut out = clip.clone();
    let (mut keyed_channels, mut max_deviation_px, mut clip_deviation_px) = (0, 0.0f32, 0.0f32);
    let deviation = |world: &[glam::Vec3], line: &FrameLoa| {
        bodyline
            .controllers()
            .iter()
            .map(|&c| {
                let px = Vec2::from(project_point(&cam, world[c]).pixel);
                polyline_distance(&line.points, px)
            })
            .fold(0.0f32, f32::max)
    };
    for line in lines {
        let frame = line.frame;
        let pose = clip.sample(rig, frame);
        let posed = pose_with_loa(rig, &pose, camera, bodyline, &line.points, options)
            .map_err(|source| SurfacePoseError::Pose { frame, source })?;
        max_deviation_px = max_deviation_px.max(deviation(&posed.pose.world_positions(rig), line));
        clip_deviation_px = clip_deviation_px.max(deviation(&pose.world_positions(rig), line));
        keyed_channels += out.key_pose(rig, frame, &posed.pose)?;
    }
    Ok(PosedFrames {
        clip: out,
        keyed_channels,
        max_deviation_px,
        clip_deviation_px,
    })
}

/// Distance from `p` to the nearest point of the polyline `line`.
fn polyline_distance(line: &[Vec2], p: Vec2) -> f32 {
    let segment = |a: Vec2, b: Vec2| {
        let ab = b - a;
        let t = if ab.length_squared() > 0.0 {
            ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p.distance(a + ab * t)
    };
    match line {
        [] => f32::INFINITY,
        [a] => p.distance(*a),
        _ => line
            .windows(2)
            .map(|w| segment(w[0], w[1]))
            .fold(f32::INFINITY, f32::min),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;
    use crate::tools::loa::DEFAULT_ALPHA;
    use crate::tools::surface::ActionSurface;
    use croquis_reference::kernel::CpuRunner;

    #[test]
    fn polyline_distance_is_to_the_nearest_segment() {
        let line = [Vec2::ZERO, Vec2::new(10.0, 0.0), Vec2::new(10.0, 10.0)];
        assert_eq!(polyline_distance(&line, Vec2::new(5.0, 3.0)), 3.0);
        assert_eq!(polyline_distance(&line, Vec2::new(12.0, 5.0)), 2.0);
        assert_eq!(polyline_distance(&line, Vec2::new(-4.0, 3.0)), 5.0);
    }

    /// The walk's own foot-to-head lines of action at keys 0, 12, 24,
    /// interpolated and posed: every frame's bodyline follows its line
    /// (within 10 px at 1280×720: a cubic cannot pass through every joint
    /// of a bent leg and bone lengths are kept; the clip itself is 8–11 px
    /// off its fitted lines), and controllers off the bodyline keep their
    /// local transforms.
    #[test]
    fn the_walks_surface_poses_every_frame_onto_its_line() {
        let (rig, clip) = demo::character();
        let camera = demo::camera();
        let bodyline = Bodyline::between(
            &rig,
            rig.require("FootL").expect("foot"),
            rig.require("Head").expect("head"),
        )
        .expect("bodyline");
        let keys = key_loas_from_clip(
            &rig,
            &clip,
            &camera,
            &bodyline,
            &[0.0, 12.0, 24.0],
            DEFAULT_ALPHA,
        )
        .expect("keys");
        let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).expect("surface");
        let frames: Vec<f32> = (0..=24).map(|f| f as f32).collect();
        let lines = surface
            .evaluate(&mut CpuRunner::Seq, &frames, 32)
            .expect("lines");
        let done = pose_frames(
            &rig,
            &clip,
            &camera,
            &bodyline,
            &lines,
            &LoaPoseOptions::default(),
        )
        .expect("posed");
        assert!(done.keyed_channels > 0, "keys written");
        assert!(
            done.max_deviation_px <= done.clip_deviation_px,
            "posing brings the bodyline closer to its lines: {} px, the clip {} px",
            done.max_deviation_px,
            done.clip_deviation_px
        );
        assert!(
            done.max_deviation_px < 10.0,
            "bodyline on its line: {} px",
            done.max_deviation_px
        );
        let hand = rig.require("HandR").expect("hand");
        assert!(!bodyline.controllers().contains(&hand));
        for f in [3.0, 17.0] {
            let (a, b) = (clip.sample(&rig, f), done.clip.sample(&rig, f));
            assert!(
                a.local[hand]
                    .rotation
                    .abs_diff_eq(b.local[hand].rotation, 1e-5),
                "the hand is off the bodyline: its local rotation is kept"
            );
        }
    }
}
