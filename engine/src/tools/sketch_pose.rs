//! Posing by drawing (§2, end to end): the stroke's ends choose the
//! bodyline (§2.2, the score kernel through the runner), the stroke is
//! optionally replaced by its cubic fit (§2.3.1) and poses that bodyline
//! in the plane of action (§2.3). What `croquis pose` and batch pose jobs
//! run.

use crate::model::camera::Camera;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::stroke::{Stroke, StrokeError};
use crate::tools::bodyline::{select, Bodyline, EndSet, SelectError, Selection};
use crate::tools::loa::{CubicBez2, LoaError, DEFAULT_ALPHA};
use crate::tools::posing::{pose_with_loa, LoaPose, LoaPoseOptions, PoseError};
use croquis_reference::kernel::Runner;
use glam::Vec2;

/// What a drawn pose did.
#[derive(Clone, Debug)]
pub struct SketchPose {
    /// The bodyline the stroke's ends chose.
    pub selection: Selection,
    /// The line of action used (the stroke, or its fit).
    pub loa: Vec<Vec2>,
    /// The posed character.
    pub posed: LoaPose,
}

/// Why a drawn pose failed.
#[derive(Debug, thiserror::Error)]
pub enum SketchPoseError {
    /// The stroke is not usable.
    #[error("stroke: {0}")]
    Stroke(#[from] StrokeError),
    /// No bodyline could be chosen.
    #[error("bodyline: {0}")]
    Select(#[from] SelectError),
    /// The cubic fit failed.
    #[error("fit: {0}")]
    Fit(#[from] LoaError),
    /// The bodyline could not be posed.
    #[error("pose: {0}")]
    Pose(#[from] PoseError),
}

/// How a drawn stroke poses.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SketchOptions {
    /// Replace the stroke by its cubic Bézier fit (§2.3.1).
    pub fit: bool,
    /// Which controllers may end the bodyline.
    pub ends: EndSet,
    /// How the bodyline is posed.
    pub pose: LoaPoseOptions,
}

/// Poses `pose` of `rig` seen by `camera` with the line of action `points`
/// (pixels).
pub fn pose_by_stroke<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    pose: &Pose,
    camera: &Camera,
    points: &[Vec2],
    options: &SketchOptions,
) -> Result<SketchPose, SketchPoseError> {
    let stroke = Stroke::from_points(points)?;
    let loa = line_of_action(&stroke, points, options.fit)?;
    let world = pose.world_positions(rig);
    let selection = select(
        runner,
        rig,
        &world,
        camera,
        Vec2::ZERO,
        &stroke,
        options.ends,
    )?;
    let posed = pose_with_loa(rig, pose, camera, &selection.bodyline, &loa, &options.pose)?;
    Ok(SketchPose {
        selection,
        loa,
        posed,
    })
}

/// Poses a bodyline chosen beforehand (by `select`, or by name) with the
/// line of action `points` (pixels, drawn from its start to its end);
/// returns the line used and the pose.
pub fn pose_bodyline(
    rig: &Rig,
    pose: &Pose,
    camera: &Camera,
    bodyline: &Bodyline,
    points: &[Vec2],
    options: &SketchOptions,
) -> Result<(Vec<Vec2>, LoaPose), SketchPoseError> {
    let stroke = Stroke::from_points(points)?;
    let loa = line_of_action(&stroke, points, options.fit)?;
    let posed = pose_with_loa(rig, pose, camera, bodyline, &loa, &options.pose)?;
    Ok((loa, posed))
}

/// The stroke as drawn, or its cubic fit (§2.3.1).
pub(crate) fn line_of_action(
    stroke: &Stroke,
    points: &[Vec2],
    fit: bool,
) -> Result<Vec<Vec2>, LoaError> {
    Ok(if fit {
        CubicBez2::fit_stroke(stroke, DEFAULT_ALPHA)?.flatten(64)
    } else {
        points.to_vec()
    })
}
