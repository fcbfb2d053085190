//! What an edit changed, in the form a host writes back into its own
//! animation: which controllers' tracks differ from the clip before the
//! last edit, and their keys over a frame range as local transforms with
//! the slopes on either side of each key, so that a host's Bézier curves
//! (handles at a third of each span) reproduce Croquis's cubic exactly.

use super::{Session, SessionError};
use crate::model::clip::ControllerTrack;
use crate::model::curve::Curve;
use crate::model::transform::Transform;
use croquis_reference::kernel::Runner;
use glam::Vec3;

/// Which channels of a controller's track an edit changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EditedChannels {
    /// The controller.
    pub controller: usize,
    /// Its translation curves changed.
    pub translation: bool,
    /// Its rotation track changed.
    pub rotation: bool,
    /// Its scale curves changed.
    pub scale: bool,
}

/// A channel group of a track, to ask for its keys alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The three translation curves.
    Translation,
    /// The rotation track.
    Rotation,
    /// The three scale curves.
    Scale,
}

/// A controller's keys over a frame range, one entry per key frame (the
/// union of its channels' keys).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LocalKeys {
    /// Key frames, increasing.
    pub frames: Vec<f32>,
    /// The local transform at each key frame.
    pub locals: Vec<Transform>,
    /// Translation slope (per frame) arriving at and leaving each key.
    pub translation_slopes: Vec<[Vec3; 2]>,
    /// Scale slope arriving at and leaving each key.
    pub scale_slopes: Vec<[Vec3; 2]>,
}

impl<R: Runner> Session<R> {
    /// The controllers (and their channels) whose track the last edit on
    /// a character's stack changed, in controller order (empty when
    /// nothing was edited): what a host writes back.
    pub fn edited(&self, character: usize) -> Result<Vec<EditedChannels>, SessionError> {
        let c = self.character(character)?;
        let Some(before) = c.undo.last() else {
            return Ok(Vec::new());
        };
        let none = ControllerTrack::default();
        Ok((0..c.rig.len())
            .map(|i| {
                let (now, was) = (
                    c.clip.track(i).unwrap_or(&none),
                    before.track(i).unwrap_or(&none),
                );
                EditedChannels {
                    controller: i,
                    translation: now.translation != was.translation,
                    rotation: now.rotation != was.rotation,
                    scale: now.scale != was.scale,
                }
            })
            .filter(|e| e.translation || e.rotation || e.scale)
            .collect())
    }

    /// The committed keys of one controller with frames in `[first,
    /// last]`: the keys of `channels` (all when empty).
    pub fn keys_between(
        &self,
        character: usize,
        controller: usize,
        (first, last): (f32, f32),
        channels: &[Channel],
    ) -> Result<LocalKeys, SessionError> {
        super::check_frame(first)?;
        super::check_frame(last)?;
        let c = self.character(character)?;
        if controller >= c.rig.len() {
            return Err(SessionError::UnknownController {
                index: controller,
                count: c.rig.len(),
            });
        }
        let mut keys = LocalKeys::default();
        let Some(track) = c.clip.track(controller) else {
            return Ok(keys);
        };
        let wants = |ch: Channel| channels.is_empty() || channels.contains(&ch);
        let curve_frames = |ch: Channel, curves: &[Option<Curve>; 3]| -> Vec<f32> {
            if !wants(ch) {
                return Vec::new();
            }
            let keys = curves.iter().flatten().flat_map(|c| c.keys());
            keys.map(|k| k.frame).collect()
        };
        let mut frames: Vec<f32> = curve_frames(Channel::Translation, &track.translation)
            .into_iter()
            .chain(curve_frames(Channel::Scale, &track.scale))
            .chain(
                track
                    .rotation
                    .iter()
                    .filter(|_| wants(Channel::Rotation))
                    .flat_map(|r| r.keys().iter().map(|k| k.frame)),
            )
            .filter(|f| (first..=last).contains(f))
            .collect();
        frames.sort_by(f32::total_cmp);
        frames.dedup();
        let rest = *c.rig.rest(controller);
        for &f in &frames {
            keys.locals.push(track.apply(rest, f));
            keys.translation_slopes.push(slopes(&track.translation, f));
            keys.scale_slopes.push(slopes(&track.scale, f));
        }
        keys.frames = frames;
        Ok(keys)
    }
}

/// Per axis, the slope arriving at and leaving `frame` (0 for an axis
/// without a curve: it holds its rest value).
fn slopes(curves: &[Option<Curve>; 3], frame: f32) -> [Vec3; 2] {
    let mut out = [Vec3::ZERO; 2];
    for (axis, curve) in curves.iter().enumerate() {
        if let Some(curve) = curve {
            let at_key = curve.keys().iter().find(|k| k.frame == frame);
            out[0][axis] = at_key.map_or_else(|| curve.slope(frame), |k| k.in_tangent);
            out[1][axis] = curve.slope(frame);
        }
    }
    out
}
