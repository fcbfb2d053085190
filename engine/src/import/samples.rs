//! A skeleton and its animation handed over by a host application (a DCC's
//! armature), sampled once per whole frame: the host evaluates its own
//! curves, so Croquis sees exactly the poses the host shows at those
//! frames, whatever interpolation or constraints produced them.

use super::ImportedScene;
use crate::model::clip::{Clip, ControllerTrack, RotationKey, RotationTrack};
use crate::model::curve::Curve;
use crate::model::error::ModelError;
use crate::model::rig::Rig;
use crate::model::transform::Transform;
use glam::{Mat4, Vec3};

/// The most samples (frames × controllers) a host may hand over at once:
/// 10⁸ transforms are 4 GB, far past any clip a host scrubs.
pub const MAX_SAMPLES: usize = 100_000_000;

/// A host's skeleton and its sampled animation.
#[derive(Clone, Copy, Debug)]
pub struct SampledSkeleton<'a> {
    /// Name of the animation (the host's action).
    pub name: &'a str,
    /// One name per controller, unique.
    pub names: &'a [String],
    /// Parent of each controller, by index into `names` (any order).
    pub parents: &'a [Option<usize>],
    /// Rest transform of each controller relative to its parent.
    pub rest: &'a [Transform],
    /// Frame of the first sample; the others follow one frame apart.
    pub first_frame: f32,
    /// Frames per second.
    pub frame_rate: f32,
    /// Local transforms, frame-major: `locals[f * names.len() + c]` is
    /// controller `c` at frame `first_frame + f`.
    pub locals: &'a [Transform],
    /// World transform above the roots (the host's object matrix).
    pub root_parent: Mat4,
}

impl ImportedScene {
    /// The rig and one clip of a host's sampled skeleton. A channel that
    /// never leaves its rest value gets no curve; the others get a key per
    /// frame (linear translation and scale, slerped rotation), so the clip
    /// passes through every sample.
    pub fn from_samples(s: &SampledSkeleton) -> Result<Self, ModelError> {
        let n = s.names.len();
        if n == 0 {
            return Err(ModelError::EmptyRig);
        }
        if s.locals.len() > MAX_SAMPLES || s.locals.is_empty() || !s.locals.len().is_multiple_of(n)
        {
            return Err(ModelError::LengthMismatch {
                what: "sampled locals (frames × controllers)",
                // A whole number of frames, at least one (never overflows:
                // n × (len / n) ≤ len, and n × 1 = n).
                expected: n * (s.locals.len() / n).max(1),
                found: s.locals.len(),
            });
        }
        if !s.first_frame.is_finite() || !s.root_parent.is_finite() {
            return Err(ModelError::NonFinite {
                what: "first frame or root matrix".into(),
            });
        }
        if let Some(i) = s.locals.iter().position(|t| !t.is_finite()) {
            return Err(ModelError::NonFinite {
                what: format!("sample {} of `{}`", i / n, s.names[i % n]),
            });
        }
        let mut rig = Rig::from_skeleton(s.names, s.parents, s.rest)?;
        rig.set_root_parent(s.root_parent);
        let mut clip = Clip::new(s.name, s.frame_rate, n)?;
        let frames = s.locals.len() / n;
        for (host, name) in s.names.iter().enumerate() {
            let c = rig.require(name)?;
            let samples: Vec<(f32, Transform)> = (0..frames)
                .map(|f| (s.first_frame + f as f32, s.locals[f * n + host]))
                .collect();
            *clip.track_mut(c) = sampled_track(rig.rest(c), &samples)?;
        }
        Ok(Self::generated(rig, vec![clip]))
    }
}

/// One controller's track through its samples.
fn sampled_track(
    rest: &Transform,
    samples: &[(f32, Transform)],
) -> Result<ControllerTrack, ModelError> {
    let mut track = ControllerTrack::default();
    let vec_curves = |value: fn(&Transform) -> Vec3| -> Result<[Option<Curve>; 3], ModelError> {
        let mut curves: [Option<Curve>; 3] = [None, None, None];
        for (axis, curve) in curves.iter_mut().enumerate() {
            let still = samples
                .iter()
                .all(|(_, t)| value(t)[axis] == value(rest)[axis]);
            if !still {
                let points: Vec<(f32, f32)> =
                    samples.iter().map(|(f, t)| (*f, value(t)[axis])).collect();
                *curve = Some(Curve::linear(&points)?);
            }
        }
        Ok(curves)
    };
    track.translation = vec_curves(|t| t.translation)?;
    track.scale = vec_curves(|t| t.scale)?;
    if samples.iter().any(|(_, t)| t.rotation != rest.rotation) {
        let keys = samples
            .iter()
            .map(|&(frame, t)| RotationKey {
                frame,
                value: t.rotation,
            })
            .collect();
        track.rotation = Some(RotationTrack::new(keys)?);
    }
    Ok(track)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use glam::Quat;

    fn names() -> Vec<String> {
        vec!["hand".into(), "arm".into()]
    }

    #[test]
    fn the_clip_passes_through_every_sample_and_keeps_still_channels_unkeyed() {
        let names = names();
        // Host order puts the child first; the rig reorders parents first.
        let parents = [Some(1), None];
        let rest = [
            Transform::from_translation(Vec3::X),
            Transform::from_translation(Vec3::Y),
        ];
        let locals: Vec<Transform> = (0..5)
            .flat_map(|f| {
                let mut hand = rest[0];
                hand.rotation = Quat::from_rotation_z(0.1 * f as f32);
                [hand, rest[1]]
            })
            .collect();
        let scene = ImportedScene::from_samples(&SampledSkeleton {
            name: "act",
            names: &names,
            parents: &parents,
            rest: &rest,
            first_frame: 10.0,
            frame_rate: 24.0,
            locals: &locals,
            root_parent: Mat4::IDENTITY,
        })
        .expect("valid samples");
        let (rig, clip) = (&scene.rig, &scene.clips[0]);
        assert_eq!(rig.names(), ["arm", "hand"], "parents first");
        let arm = clip.track(0).expect("arm track");
        assert!(arm.is_empty(), "the arm never moves: no curves");
        for f in 0..5 {
            let pose = clip.sample(rig, 10.0 + f as f32);
            let want = Quat::from_rotation_z(0.1 * f as f32);
            assert!(
                pose.local[1].rotation.angle_between(want) < 1e-5,
                "frame {f}"
            );
        }
    }

    #[test]
    fn inconsistent_or_non_finite_samples_are_refused() {
        let names = names();
        let parents = [Some(1), None];
        let rest = [Transform::IDENTITY; 2];
        let mut locals = vec![Transform::IDENTITY; 3];
        let make = |locals: &[Transform]| {
            ImportedScene::from_samples(&SampledSkeleton {
                name: "act",
                names: &names,
                parents: &parents,
                rest: &rest,
                first_frame: 0.0,
                frame_rate: 24.0,
                locals,
                root_parent: Mat4::IDENTITY,
            })
        };
        assert!(
            matches!(make(&locals), Err(ModelError::LengthMismatch { .. })),
            "3 samples for 2 controllers"
        );
        locals.push(Transform::IDENTITY);
        assert!(make(&locals).is_ok(), "2 frames × 2 controllers");
        locals[3].translation.x = f32::NAN;
        assert!(
            matches!(make(&locals), Err(ModelError::NonFinite { .. })),
            "NaN sample"
        );
    }
}
