//! Posing a ghost (§6): the character at another keyframe, drawn beside
//! the current frame with its screen-space offset, posed by drawing on it.
//!
//! The stroke picks among the instances (the current frame and every
//! ghost, each with its offset: the score kernel through the runner), or
//! `ghost` names one. The stroke, moved back by that ghost's offset, poses
//! the bodyline at the ghost's frame, and the pose is keyed there only.
//! With `propagate`, the posed bodyline's local transforms are keyed at
//! every later ghost frame too (§6: "propager la pose aux fantômes
//! suivants").

use crate::model::camera::Camera;
use crate::model::clip::Clip;
use crate::model::error::ModelError;
use crate::model::rig::Rig;
use crate::model::stroke::Stroke;
use crate::tools::bodyline::Bodyline;
use crate::tools::ghost::{instances_in, keyframes, GhostMode, ScreenSpaceOffset};
use crate::tools::posing::LoaPose;
use crate::tools::select::{pick, Scene, SceneCharacter};
use crate::tools::sketch_pose::{pose_bodyline, SketchOptions, SketchPoseError};
use croquis_reference::kernel::Runner;
use glam::Vec2;

/// Why a ghost could not be posed.
#[derive(Debug, thiserror::Error)]
pub enum GhostPoseError {
    /// The ghost index is past the last ghost.
    #[error("ghost {index}: there are {count} ghost(s), 1 to {count}")]
    NoSuchGhost {
        /// The index asked for (1 = the first ghost).
        index: usize,
        /// Ghosts shown.
        count: usize,
    },
    /// Selecting or posing failed.
    #[error(transparent)]
    Pose(#[from] SketchPoseError),
    /// The pose could not be keyed.
    #[error("keying: {0}")]
    Key(#[from] ModelError),
}

/// What posing a ghost did.
#[derive(Clone, Debug)]
pub struct GhostPose {
    /// The instance posed: 0 the current frame, k the k-th ghost.
    pub ghost: usize,
    /// Its frame.
    pub frame: f32,
    /// The bodyline posed.
    pub bodyline: Bodyline,
    /// The line of action it was posed with, as drawn (with the offset).
    pub loa: Vec<Vec2>,
    /// The posed character at `frame`.
    pub posed: LoaPose,
    /// The clip keyed at `frame` (and, propagated, at the later ghosts).
    pub clip: Clip,
    /// Frames keyed.
    pub keyed_frames: Vec<f32>,
}

/// What a ghost pose starts from: the character, its clip, the view.
#[derive(Clone, Copy, Debug)]
pub struct GhostView<'a> {
    /// The rig.
    pub rig: &'a Rig,
    /// The clip.
    pub clip: &'a Clip,
    /// The camera the stroke is drawn in.
    pub camera: &'a Camera,
    /// The current frame.
    pub current: f32,
    /// The ghosts' frames, in the order they are numbered (1, 2, …).
    pub ghost_frames: &'a [f32],
    /// Their screen-space offset.
    pub offset: ScreenSpaceOffset,
    /// How they are laid out (in loop mode `current` is the display time).
    pub mode: GhostMode,
}

/// Poses ghost `ghost` (1-based; `None`: the instance the stroke picks)
/// of `view` with the line of action `points`, as drawn on it.
pub fn pose_ghost<R: Runner>(
    runner: &mut R,
    view: &GhostView<'_>,
    ghost: Option<usize>,
    points: &[Vec2],
    options: &SketchOptions,
    propagate: bool,
) -> Result<GhostPose, GhostPoseError> {
    let all = instances_in(
        view.mode,
        view.rig,
        view.clip,
        view.current,
        view.ghost_frames,
        view.offset,
    );
    let count = all.len() - 1;
    let shown = match ghost {
        Some(index) if index == 0 || index > count => {
            return Err(GhostPoseError::NoSuchGhost { index, count })
        }
        Some(index) => vec![all[index].clone()],
        None => all.clone(),
    };
    let scene = Scene {
        camera: *view.camera,
        characters: vec![SceneCharacter {
            name: String::new(),
            rig: view.rig.clone(),
            instances: shown,
        }],
    };
    let stroke = Stroke::from_points(points).map_err(SketchPoseError::from)?;
    let picked = pick(runner, &scene, &stroke, options.ends).map_err(SketchPoseError::from)?;
    let index = ghost.unwrap_or(picked.ghost);
    let instance = &all[index];
    let moved_back: Vec<Vec2> = points.iter().map(|p| *p - instance.offset).collect();
    let pose = view.clip.sample(view.rig, instance.frame);
    let (_, posed) = pose_bodyline(
        view.rig,
        &pose,
        view.camera,
        &picked.selection.bodyline,
        &moved_back,
        options,
    )?;
    // A channel the clip never animated is held at the neighbouring
    // keyframes, so the other keyframes keep their poses.
    let keys = keyframes(view.clip);
    let hold: Vec<f32> = [
        keys.iter().rev().find(|&&f| f < instance.frame),
        keys.iter().find(|&&f| f > instance.frame),
    ]
    .into_iter()
    .flatten()
    .copied()
    .collect();
    let mut clip = view.clip.clone();
    clip.key_pose_held(view.rig, instance.frame, &posed.pose, &hold)?;
    let mut keyed_frames = vec![instance.frame];
    if propagate {
        let later = all[index + 1..].iter().filter(|g| g.frame > instance.frame);
        for g in later {
            let mut there = clip.sample(view.rig, g.frame);
            for &c in picked.selection.bodyline.controllers() {
                there.local[c] = posed.pose.local[c];
            }
            clip.key_pose_held(view.rig, g.frame, &there, &keyframes(&clip))?;
            keyed_frames.push(g.frame);
        }
    }
    Ok(GhostPose {
        ghost: index,
        frame: instance.frame,
        bodyline: picked.selection.bodyline,
        loa: points.to_vec(),
        posed,
        clip,
        keyed_frames,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;
    use croquis_reference::kernel::CpuRunner;

    /// A line drawn on the third ghost (frame 24, drawn 96 px right of
    /// where the camera sees it) keys that frame: the pose there changes,
    /// every other keyframe keeps its pose (within 1e-6); propagated, the
    /// bodyline's pose reaches the later ghosts too.
    #[test]
    fn a_line_on_the_third_ghost_keys_its_keyframe_only() {
        let (rig, clip) = demo::character();
        let camera = demo::camera();
        let ghosts = [8.0, 16.0, 24.0, 32.0];
        let view = GhostView {
            rig: &rig,
            clip: &clip,
            camera: &camera,
            current: 0.0,
            ghost_frames: &ghosts,
            offset: ScreenSpaceOffset::default(),
            mode: GhostMode::Scroll,
        };
        let third = &crate::tools::ghost::instances(&rig, &clip, 0.0, &ghosts, view.offset)[3];
        let drawn = third.screen(&camera);
        let (a, b) = (
            drawn[rig.require("FootL").unwrap()].unwrap(),
            drawn[rig.require("Head").unwrap()].unwrap(),
        );
        let bow = (b - a).perp() * 0.15;
        let line: Vec<Vec2> = (0..=16)
            .map(|k| {
                let t = k as f32 / 16.0;
                a.lerp(b, t) + bow * 4.0 * t * (1.0 - t)
            })
            .collect();
        let options = SketchOptions::default();
        let done = pose_ghost(&mut CpuRunner::Seq, &view, None, &line, &options, false).unwrap();
        assert_eq!(
            (done.ghost, done.frame),
            (3, 24.0),
            "the stroke picks the third ghost"
        );
        // Bit for bit: a track samples its own keys exactly.
        let same = |f: f32| clip.sample(&rig, f) == done.clip.sample(&rig, f);
        assert!(!same(24.0), "posed at its keyframe");
        for f in keyframes(&clip).into_iter().filter(|&f| f != 24.0) {
            assert!(same(f), "keyframe {f} unchanged");
        }
        let spread =
            pose_ghost(&mut CpuRunner::Seq, &view, Some(3), &line, &options, true).unwrap();
        assert_eq!(
            spread.keyed_frames,
            [24.0, 32.0],
            "propagated to the later ghost"
        );
        let chain = spread.bodyline.controllers();
        let at = |f: f32| spread.clip.sample(&rig, f);
        for &c in chain {
            assert!(at(32.0).local[c]
                .rotation
                .abs_diff_eq(at(24.0).local[c].rotation, 1e-6));
        }
        assert!(matches!(
            pose_ghost(&mut CpuRunner::Seq, &view, Some(5), &line, &options, false),
            Err(GhostPoseError::NoSuchGhost { index: 5, count: 4 })
        ));

        // Loop mode: the same ghost is drawn at its offset from the first
        // ghost; the line drawn there picks and poses it.
        let looping = GhostView {
            mode: GhostMode::Loop,
            current: 13.0,
            ..view
        };
        let all = instances_in(GhostMode::Loop, &rig, &clip, 13.0, &ghosts, view.offset);
        let shift = all[3].offset - third.offset;
        let moved: Vec<Vec2> = line.iter().map(|p| *p + shift).collect();
        let done =
            pose_ghost(&mut CpuRunner::Seq, &looping, None, &moved, &options, false).unwrap();
        assert_eq!(
            (done.ghost, done.frame),
            (3, 24.0),
            "loop mode picks the third ghost"
        );
    }
}
