//! Clips: per-controller animation curves, sampled into poses; additive
//! layers on top.
//!
//! Rotation is stored as a quaternion key track (keys `(frame, Quat)`,
//! spherical linear interpolation, shortest path) rather than three Euler
//! curves: glTF and BVH give rotations that Euler curves would only
//! approximate (gimbal flips, order conventions), and the FABRIK and
//! trajectory tools write whole rotations per frame. Translation and scale
//! are one Hermite [`Curve`] per axis, each optional: an axis without a
//! curve keeps the rest value.
//!
//! Tracks are indexed by controller index of the rig the clip was made
//! for; controllers beyond the clip's tracks keep their rest transform.

use crate::model::curve::{Curve, Key};
use crate::model::error::ModelError;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::transform::Transform;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// One rotation key.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationKey {
    /// Frame of the key.
    pub frame: f32,
    /// Rotation relative to the parent (unit quaternion).
    pub value: Quat,
}

/// Rotation keys with strictly increasing frames, slerped between keys and
/// constant outside them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<RotationKey>", into = "Vec<RotationKey>")]
pub struct RotationTrack {
    keys: Vec<RotationKey>,
}

impl TryFrom<Vec<RotationKey>> for RotationTrack {
    type Error = ModelError;
    fn try_from(keys: Vec<RotationKey>) -> Result<Self, ModelError> {
        Self::new(keys)
    }
}

impl From<RotationTrack> for Vec<RotationKey> {
    fn from(t: RotationTrack) -> Self {
        t.keys
    }
}

fn checked_rotation(key: RotationKey) -> Result<RotationKey, ModelError> {
    // Scaled by the largest component first, so that huge (but finite)
    // values normalise instead of overflowing the length.
    let largest = glam::Vec4::from(key.value).abs().max_element();
    let scaled = key.value / largest;
    let len = scaled.length();
    if !key.frame.is_finite()
        || !key.value.is_finite()
        || largest < 1e-30
        || len.is_nan()
        || len < 1e-6
    {
        return Err(ModelError::NonFinite {
            what: format!("rotation key at frame {}", key.frame),
        });
    }
    Ok(RotationKey {
        frame: key.frame,
        value: scaled / len,
    })
}

impl RotationTrack {
    /// A track from keys: non-empty, finite, non-zero quaternions
    /// (normalised here), strictly increasing frames.
    pub fn new(keys: Vec<RotationKey>) -> Result<Self, ModelError> {
        if keys.is_empty() {
            return Err(ModelError::InvalidKeys {
                reason: "a rotation track needs a key".into(),
            });
        }
        let keys = keys
            .into_iter()
            .map(checked_rotation)
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(i) = keys.windows(2).position(|w| w[1].frame <= w[0].frame) {
            return Err(ModelError::InvalidKeys {
                reason: format!(
                    "rotation key {} at frame {} does not follow frame {}",
                    i + 1,
                    keys[i + 1].frame,
                    keys[i].frame
                ),
            });
        }
        Ok(Self { keys })
    }

    /// The keys, in frame order.
    pub fn keys(&self) -> &[RotationKey] {
        &self.keys
    }

    /// First and last key frames.
    pub fn frame_range(&self) -> (f32, f32) {
        let first = self.keys.first().map_or(0.0, |k| k.frame);
        let last = self.keys.last().map_or(0.0, |k| k.frame);
        (first, last)
    }

    /// Inserts a key, replacing any key at the same frame.
    pub fn set_key(&mut self, key: RotationKey) -> Result<(), ModelError> {
        let key = checked_rotation(key)?;
        match self
            .keys
            .binary_search_by(|k| k.frame.total_cmp(&key.frame))
        {
            Ok(i) => self.keys[i] = key,
            Err(i) => self.keys.insert(i, key),
        }
        Ok(())
    }

    /// The rotation at `frame`.
    pub fn eval(&self, frame: f32) -> Quat {
        let (Some(first), Some(last)) = (self.keys.first(), self.keys.last()) else {
            return Quat::IDENTITY;
        };
        if frame.is_nan() || frame <= first.frame {
            return first.value;
        }
        if frame >= last.frame {
            return last.value;
        }
        let hi = self.keys.partition_point(|k| k.frame <= frame);
        let (k0, k1) = (&self.keys[hi - 1], &self.keys[hi]);
        // At a key, the key itself (normalised, as between keys): the
        // slerp's rounding would move it by an ulp whenever the next key
        // changes, so posing a neighbouring keyframe would touch this one.
        if frame == k0.frame {
            return k0.value.normalize();
        }
        let s = (frame - k0.frame) / (k1.frame - k0.frame);
        k0.value.slerp(k1.value, s).normalize()
    }
}

/// The curves of one controller; absent curves keep the base value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerTrack {
    /// Translation x, y, z curves (metres, parent space).
    pub translation: [Option<Curve>; 3],
    /// Rotation relative to the parent.
    pub rotation: Option<RotationTrack>,
    /// Scale x, y, z curves.
    pub scale: [Option<Curve>; 3],
}

impl ControllerTrack {
    /// Whether the track animates nothing.
    pub fn is_empty(&self) -> bool {
        self.translation.iter().all(Option::is_none)
            && self.rotation.is_none()
            && self.scale.iter().all(Option::is_none)
    }

    /// First and last key frames over all curves.
    pub fn frame_range(&self) -> Option<(f32, f32)> {
        let curves = self
            .translation
            .iter()
            .chain(&self.scale)
            .flatten()
            .map(Curve::frame_range);
        let rot = self.rotation.iter().map(RotationTrack::frame_range);
        curves
            .chain(rot)
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
    }

    /// `base` with the animated channels replaced by their values at `frame`.
    pub fn apply(&self, base: Transform, frame: f32) -> Transform {
        let mut t = base;
        for axis in 0..3 {
            if let Some(c) = &self.translation[axis] {
                t.translation[axis] = c.eval(frame);
            }
            if let Some(c) = &self.scale[axis] {
                t.scale[axis] = c.eval(frame);
            }
        }
        if let Some(r) = &self.rotation {
            t.rotation = r.eval(frame);
        }
        t
    }

    /// `base` with this track read as offsets: translation deltas added,
    /// rotation delta multiplied after the base (`base * delta`, i.e. in the
    /// controller's own frame, so a twist about local +Y is a delta about
    /// +Y), scale factors multiplied.
    pub fn apply_offset(&self, base: Transform, frame: f32) -> Transform {
        let mut t = base;
        for axis in 0..3 {
            if let Some(c) = &self.translation[axis] {
                t.translation[axis] += c.eval(frame);
            }
            if let Some(c) = &self.scale[axis] {
                t.scale[axis] *= c.eval(frame);
            }
        }
        if let Some(r) = &self.rotation {
            t.rotation = (t.rotation * r.eval(frame)).normalize();
        }
        t
    }
}

fn check_frame_rate(frame_rate: f32) -> Result<(), ModelError> {
    if frame_rate.is_finite() && frame_rate > 0.0 {
        Ok(())
    } else {
        Err(ModelError::InvalidKeys {
            reason: format!("frame rate {frame_rate} is not positive"),
        })
    }
}

fn track_slot(tracks: &mut Vec<ControllerTrack>, i: usize) -> &mut ControllerTrack {
    if tracks.len() <= i {
        tracks.resize_with(i + 1, ControllerTrack::default);
    }
    &mut tracks[i]
}

/// An animation of one rig: one track per controller index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clip {
    /// Name (from the file, or given by the tool that made it).
    pub name: String,
    frame_rate: f32,
    /// Tracks by controller index.
    pub tracks: Vec<ControllerTrack>,
}

impl Clip {
    /// An empty clip for a rig of `controllers` controllers; `frame_rate`
    /// (frames per second) must be positive.
    pub fn new(
        name: impl Into<String>,
        frame_rate: f32,
        controllers: usize,
    ) -> Result<Self, ModelError> {
        check_frame_rate(frame_rate)?;
        Ok(Self {
            name: name.into(),
            frame_rate,
            tracks: vec![ControllerTrack::default(); controllers],
        })
    }

    /// Frames per second.
    pub fn frame_rate(&self) -> f32 {
        self.frame_rate
    }

    /// The track of controller `i`, if the clip covers it.
    pub fn track(&self, i: usize) -> Option<&ControllerTrack> {
        self.tracks.get(i)
    }

    /// The track of controller `i`, created empty if needed.
    pub fn track_mut(&mut self, i: usize) -> &mut ControllerTrack {
        track_slot(&mut self.tracks, i)
    }

    /// First and last key frames over all tracks (`None` for a clip
    /// without keys).
    pub fn frame_range(&self) -> Option<(f32, f32)> {
        self.tracks
            .iter()
            .filter_map(ControllerTrack::frame_range)
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
    }

    /// Length of the keyed range in seconds.
    pub fn duration(&self) -> f32 {
        self.frame_range()
            .map_or(0.0, |(a, b)| (b - a) / self.frame_rate)
    }

    /// The pose at `frame`: controllers without curves keep their rest
    /// transform.
    pub fn sample(&self, rig: &Rig, frame: f32) -> Pose {
        self.sample_layered(rig, &[], frame)
    }

    /// The pose at `frame` with `layers` applied in order on top; the clip
    /// itself is never changed (edits go to layers).
    pub fn sample_layered(&self, rig: &Rig, layers: &[Layer], frame: f32) -> Pose {
        let mut pose = Pose {
            local: Vec::with_capacity(rig.len()),
        };
        self.sample_layered_into(rig, layers, frame, &mut pose);
        pose
    }

    /// [`Clip::sample_layered`] into `pose`, reusing its storage (what a
    /// host scrubbing every frame calls).
    pub fn sample_layered_into(&self, rig: &Rig, layers: &[Layer], frame: f32, pose: &mut Pose) {
        pose.local.clear();
        pose.local
            .extend((0..rig.len()).map(|i| match self.tracks.get(i) {
                Some(t) => t.apply(*rig.rest(i), frame),
                None => *rig.rest(i),
            }));
        for layer in layers {
            layer.apply(pose, frame);
        }
    }
}

impl Clip {
    /// Keys `pose` at `frame`, as a DCC keys a posed character: every
    /// channel whose value differs from the clip's at that frame gets a key
    /// (flat tangents; replacing a key already there), so the clip passes
    /// through the pose. A channel without curve gets its first key, which
    /// holds everywhere. Returns how many channels were keyed.
    pub fn key_pose(&mut self, rig: &Rig, frame: f32, pose: &Pose) -> Result<usize, ModelError> {
        self.key_pose_held(rig, frame, pose, &[])
    }

    /// [`Clip::key_pose`], except that a channel without curve also gets
    /// keys at `hold` (other frames than `frame`) keeping its old value,
    /// so it changes only between them: how a ghost's keyframe is posed
    /// without moving the clip's other keyframes.
    pub fn key_pose_held(
        &mut self,
        rig: &Rig,
        frame: f32,
        pose: &Pose,
        hold: &[f32],
    ) -> Result<usize, ModelError> {
        const EPS: f32 = 1e-6;
        let mut hold: Vec<f32> = hold.iter().copied().filter(|&f| f != frame).collect();
        hold.sort_by(f32::total_cmp);
        hold.dedup();
        let first_keys = |was: f32, now: f32| {
            let mut keys: Vec<Key> = hold.iter().map(|&f| Key::flat(f, was)).collect();
            keys.push(Key::flat(frame, now));
            keys.sort_by(|a, b| a.frame.total_cmp(&b.frame));
            keys
        };
        let before = self.sample(rig, frame);
        let mut keyed = 0;
        for (c, (old, new)) in before.local.iter().zip(&pose.local).enumerate() {
            let track = self.track_mut(c);
            for a in 0..3 {
                for (curve, was, now) in [
                    (
                        &mut track.translation[a],
                        old.translation[a],
                        new.translation[a],
                    ),
                    (&mut track.scale[a], old.scale[a], new.scale[a]),
                ] {
                    if (was - now).abs() <= EPS * now.abs().max(1.0) {
                        continue;
                    }
                    match curve {
                        Some(c) => c.set_key(Key::flat(frame, now))?,
                        None => *curve = Some(Curve::new(first_keys(was, now))?),
                    }
                    keyed += 1;
                }
            }
            if !old.rotation.abs_diff_eq(new.rotation, EPS)
                && !old.rotation.abs_diff_eq(-new.rotation, EPS)
            {
                let key = RotationKey {
                    frame,
                    value: new.rotation,
                };
                match &mut track.rotation {
                    Some(r) => r.set_key(key)?,
                    None => {
                        let mut keys: Vec<RotationKey> = hold
                            .iter()
                            .map(|&f| RotationKey {
                                frame: f,
                                value: old.rotation,
                            })
                            .collect();
                        keys.push(key);
                        keys.sort_by(|a, b| a.frame.total_cmp(&b.frame));
                        track.rotation = Some(RotationTrack::new(keys)?);
                    }
                }
                keyed += 1;
            }
        }
        Ok(keyed)
    }
}

/// Most frames [`Clip::baked`] samples (over 11 hours at 24 fps): past
/// it, a stray key time is far likelier than a real range.
pub const MAX_BAKED_FRAMES: f32 = 1_000_000.0;

impl Clip {
    /// This clip with `layers` baked in, for formats without layers: the
    /// controllers a layer animates get one key per whole frame of the
    /// clip's and the layers' range (translation and scale linear,
    /// rotation slerped: what sampling gives between frames); the others
    /// keep their own curves.
    pub fn baked(&self, rig: &Rig, layers: &[Layer]) -> Result<Clip, ModelError> {
        let ranges = layers
            .iter()
            .flat_map(|l| &l.tracks)
            .filter_map(ControllerTrack::frame_range)
            .chain(self.frame_range());
        let (first, last) = ranges
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
            .unwrap_or((0.0, 0.0));
        if last - first > MAX_BAKED_FRAMES {
            return Err(ModelError::InvalidKeys {
                reason: format!(
                    "baking frames {first}..{last} would write more than {MAX_BAKED_FRAMES} keys per channel"
                ),
            });
        }
        let frames: Vec<f32> = (first.floor() as i64..=last.ceil() as i64)
            .map(|f| f as f32)
            .collect();
        let poses: Vec<Pose> = frames
            .iter()
            .map(|&f| self.sample_layered(rig, layers, f))
            .collect();
        let mut out = self.clone();
        for c in 0..rig.len() {
            let layered = layers
                .iter()
                .any(|l| l.tracks.get(c).is_some_and(|t| !t.is_empty()));
            if !layered {
                continue;
            }
            let local: Vec<Transform> = poses.iter().map(|p| p.local[c]).collect();
            let axis = |a: usize, scale: bool| -> Result<Option<Curve>, ModelError> {
                let pts: Vec<(f32, f32)> = frames
                    .iter()
                    .zip(&local)
                    .map(|(&f, t)| (f, if scale { t.scale[a] } else { t.translation[a] }))
                    .collect();
                Curve::linear(&pts).map(Some)
            };
            let track = out.track_mut(c);
            track.translation = [axis(0, false)?, axis(1, false)?, axis(2, false)?];
            track.scale = [axis(0, true)?, axis(1, true)?, axis(2, true)?];
            let keys = frames
                .iter()
                .zip(&local)
                .map(|(&frame, t)| RotationKey {
                    frame,
                    value: t.rotation,
                })
                .collect();
            track.rotation = Some(RotationTrack::new(keys)?);
        }
        Ok(out)
    }
}

/// An additive animation layer: offset curves per controller (see
/// [`ControllerTrack::apply_offset`] for how each channel combines).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Name of the layer.
    pub name: String,
    /// Offset tracks by controller index.
    pub tracks: Vec<ControllerTrack>,
}

impl Layer {
    /// An empty layer.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            tracks: Vec::new(),
        }
    }

    /// The offset track of controller `i`, created empty if needed.
    pub fn track_mut(&mut self, i: usize) -> &mut ControllerTrack {
        track_slot(&mut self.tracks, i)
    }

    /// Adds this layer's offsets at `frame` to `pose`.
    pub fn apply(&self, pose: &mut Pose, frame: f32) {
        for (local, track) in pose.local.iter_mut().zip(&self.tracks) {
            *local = track.apply_offset(*local, frame);
        }
    }
}

/// Three smooth translation curves through sampled `(frame, position)`
/// points, for clips generated in code (e.g. the demo walk).
pub fn translation_curves(points: &[(f32, Vec3)]) -> Result<[Option<Curve>; 3], ModelError> {
    let axis = |a: usize| -> Result<Option<Curve>, ModelError> {
        let pts: Vec<(f32, f32)> = points.iter().map(|(f, v)| (*f, v[a])).collect();
        Curve::from_samples(&pts).map(Some)
    };
    Ok([axis(0)?, axis(1)?, axis(2)?])
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::model::rig::ControllerSpec;
    use std::collections::BTreeMap;
    use std::f32::consts::FRAC_PI_2;

    fn two_bones() -> Rig {
        let specs = vec![
            ControllerSpec::bone("a", None, Transform::from_translation(Vec3::Y)),
            ControllerSpec::bone("b", Some(0), Transform::from_translation(Vec3::X)),
        ];
        Rig::from_controllers(specs, BTreeMap::new()).expect("valid")
    }

    #[test]
    fn sample_and_rest_fallback() {
        let rig = two_bones();
        let mut clip = Clip::new("c", 24.0, 1).expect("rate");
        clip.track_mut(0).translation[0] =
            Some(Curve::linear(&[(0.0, 0.0), (10.0, 1.0)]).expect("ok"));
        clip.track_mut(0).rotation = Some(
            RotationTrack::new(vec![
                RotationKey {
                    frame: 0.0,
                    value: Quat::IDENTITY,
                },
                RotationKey {
                    frame: 10.0,
                    value: Quat::from_rotation_z(FRAC_PI_2),
                },
            ])
            .expect("ok"),
        );
        let pose = clip.sample(&rig, 5.0);
        assert!(
            pose.local[0]
                .translation
                .abs_diff_eq(Vec3::new(0.5, 1.0, 0.0), 1e-6),
            "x animated, y rest"
        );
        let want = Quat::from_rotation_z(FRAC_PI_2 / 2.0);
        assert!(
            pose.local[0].rotation.abs_diff_eq(want, 1e-6),
            "slerp halfway"
        );
        assert_eq!(pose.local[1], *rig.rest(1), "uncovered controller at rest");
        assert_eq!(clip.frame_range(), Some((0.0, 10.0)), "range");
        assert!((clip.duration() - 10.0 / 24.0).abs() < 1e-6, "duration");
    }

    #[test]
    fn layers_add_without_touching_base() {
        let rig = two_bones();
        let clip = Clip::new("c", 24.0, 2).expect("rate");
        let before = clip.clone();
        let mut layer = Layer::new("edit");
        layer.track_mut(1).translation[1] = Some(Curve::constant(0.25));
        layer.track_mut(1).rotation = Some(
            RotationTrack::new(vec![RotationKey {
                frame: 0.0,
                value: Quat::from_rotation_y(0.3),
            }])
            .expect("ok"),
        );
        let pose = clip.sample_layered(&rig, &[layer], 3.0);
        assert!(
            pose.local[1]
                .translation
                .abs_diff_eq(Vec3::new(1.0, 0.25, 0.0), 1e-6),
            "delta added"
        );
        assert!(
            pose.local[1]
                .rotation
                .abs_diff_eq(Quat::from_rotation_y(0.3), 1e-6),
            "delta multiplied"
        );
        assert_eq!(clip, before, "base unchanged");
    }

    #[test]
    fn rotation_track_validation() {
        assert!(RotationTrack::new(vec![]).is_err(), "empty");
        let zero = RotationKey {
            frame: 0.0,
            value: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        };
        assert!(RotationTrack::new(vec![zero]).is_err(), "zero quaternion");
        assert!(Clip::new("c", 0.0, 1).is_err(), "zero frame rate");
    }
}
