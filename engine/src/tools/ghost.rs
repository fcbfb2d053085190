//! Ghosts (report §6): the character at other keyframes, drawn
//! in the same viewport with a *screen-space offset*.
//!
//! The offset is how a host spreads ghosts so in-place motion can be read
//! (Rumba's "screen space offset" slider, §5.1.3 and §6): a ghost at frame
//! `f`, seen while the current frame is `c`, is drawn `(f − c) ×
//! per_frame` pixels away from where the camera projects it — later frames
//! one way along a screen direction, earlier frames the other, the current
//! frame in place. The same offset must be applied in every process that
//! looks at ghosts (§6: "il ne faut donc pas oublier d'appliquer cet offset
//! dans tous les processus"), so it is a field of each scoring candidate.
//!
//! Two ways to lay them out ([`GhostMode`]): Rumba's, where offsets count
//! from the current frame, so the keyframes scroll past the character as
//! it plays; and the one the report's conclusion asks for (§8), where the
//! keyframes stay put (offsets count from the first ghost) and the
//! character loops between the first and the last ghost, walking across
//! them.

use crate::model::camera::Camera;
use crate::model::clip::Clip;
use crate::model::rig::Rig;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Pixels of screen offset per frame of distance from the current frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScreenSpaceOffset {
    /// Offset per frame (pixels, y down); zero draws ghosts in place.
    pub per_frame: Vec2,
}

impl Default for ScreenSpaceOffset {
    /// 4 px per frame to the right: keys 4 frames apart sit 16 px apart.
    fn default() -> Self {
        Self {
            per_frame: Vec2::new(4.0, 0.0),
        }
    }
}

impl ScreenSpaceOffset {
    /// The offset of a ghost at `frame` while `current` is shown.
    pub fn at(&self, current: f32, frame: f32) -> Vec2 {
        self.per_frame * (frame - current)
    }
}

/// How ghosts are laid out on screen (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GhostMode {
    /// Offsets from the current frame: the keyframes scroll (Rumba's).
    #[default]
    Scroll,
    /// Keyframes held still, the character looping between the first and
    /// the last ghost (§8).
    Loop,
}

/// The frame a looping character shows at display time `t`: `t` wrapped
/// into `[first, last)` of `frames`; the first frame when they span
/// nothing (or `t` is not finite).
pub fn loop_frame(frames: &[f32], t: f32) -> f32 {
    let first = frames.iter().copied().fold(f32::INFINITY, f32::min);
    let last = frames.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let span = last - first;
    if !(first.is_finite() && span.is_finite() && span > 0.0 && t.is_finite()) {
        return if first.is_finite() { first } else { t };
    }
    first + (t - first).rem_euclid(span)
}

/// [`instances`] laid out by `mode`: in [`GhostMode::Loop`], `current` is
/// the display time, the character shows [`loop_frame`] and every offset
/// counts from the first ghost, so the ghosts do not move as it plays.
pub fn instances_in(
    mode: GhostMode,
    rig: &Rig,
    clip: &Clip,
    current: f32,
    frames: &[f32],
    offset: ScreenSpaceOffset,
) -> Vec<Ghost> {
    match mode {
        GhostMode::Scroll => instances(rig, clip, current, frames, offset),
        GhostMode::Loop => {
            let shown = loop_frame(frames, current);
            let anchor = frames.iter().copied().fold(shown, f32::min);
            let mut all = instances(rig, clip, shown, frames, offset);
            for g in &mut all {
                g.offset = offset.at(anchor, g.frame);
            }
            all
        }
    }
}

/// One drawn instance of a character: the current frame or a ghost.
#[derive(Clone, Debug, PartialEq)]
pub struct Ghost {
    /// The frame this instance shows.
    pub frame: f32,
    /// Screen-space offset it is drawn with (pixels).
    pub offset: Vec2,
    /// World position of every controller at `frame`.
    pub world: Vec<Vec3>,
}

impl Ghost {
    /// Screen positions of its controllers as drawn (projection + offset);
    /// `None` for controllers behind the camera.
    pub fn screen(&self, camera: &Camera) -> Vec<Option<Vec2>> {
        let cam = camera.to_gpu();
        self.world
            .iter()
            .map(|&p| {
                let s = croquis_reference::kernels::project::project_point(&cam, p);
                (s.flags == 0).then(|| Vec2::from(s.pixel) + self.offset)
            })
            .collect()
    }
}

/// Every frame at which some curve of the clip has a key, ascending,
/// without repeats.
pub fn keyframes(clip: &Clip) -> Vec<f32> {
    let mut frames: Vec<f32> = Vec::new();
    for t in &clip.tracks {
        for c in t.translation.iter().chain(&t.scale).flatten() {
            frames.extend(c.keys().iter().map(|k| k.frame));
        }
        if let Some(r) = &t.rotation {
            frames.extend(r.keys().iter().map(|k| k.frame));
        }
    }
    frames.retain(|f| f.is_finite());
    frames.sort_by(f32::total_cmp);
    frames.dedup();
    frames
}

/// The instances a host draws: first the character at `current` (offset
/// zero), then one ghost per entry of `frames` other than `current`, in
/// the given order.
pub fn instances(
    rig: &Rig,
    clip: &Clip,
    current: f32,
    frames: &[f32],
    offset: ScreenSpaceOffset,
) -> Vec<Ghost> {
    std::iter::once(current)
        .chain(frames.iter().copied().filter(|&f| f != current))
        .map(|frame| Ghost {
            frame,
            offset: offset.at(current, frame),
            world: clip.sample(rig, frame).world_positions(rig),
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;

    #[test]
    fn offsets_grow_with_frame_distance() {
        let o = ScreenSpaceOffset {
            per_frame: Vec2::new(5.0, -1.0),
        };
        assert_eq!(o.at(10.0, 10.0), Vec2::ZERO, "current in place");
        assert_eq!(o.at(10.0, 14.0), Vec2::new(20.0, -4.0), "later");
        assert_eq!(o.at(10.0, 8.0), Vec2::new(-10.0, 2.0), "earlier");
        let (rig, clip) = demo::character();
        let keys = keyframes(&clip);
        assert_eq!(keys.len(), 13, "a key every 4 frames over 48: {keys:?}");
        let g = instances(&rig, &clip, 8.0, &keys[..4], o);
        assert_eq!(g.len(), 4, "current + 3 ghosts (8 is current)");
        assert_eq!(g[0].frame, 8.0, "current first");
        assert_eq!(g[1].offset, o.at(8.0, 0.0), "ghost offset");
        let cam = demo::camera();
        let a = g[0].screen(&cam)[0].unwrap();
        let moved = Ghost {
            offset: Vec2::new(7.0, 0.0),
            ..g[0].clone()
        };
        let b = moved.screen(&cam)[0].unwrap();
        assert!(
            (b - a - Vec2::new(7.0, 0.0)).length() < 1e-4,
            "offset applied"
        );
    }

    #[test]
    fn looping_holds_the_keyframes_and_walks_the_character_across_them() {
        let (rig, clip) = demo::character();
        let o = ScreenSpaceOffset::default();
        let keys = [12.0, 24.0, 36.0];
        assert_eq!(loop_frame(&keys, 12.0), 12.0);
        assert_eq!(loop_frame(&keys, 30.0), 30.0);
        assert_eq!(loop_frame(&keys, 37.0), 13.0, "wraps after the last key");
        assert_eq!(loop_frame(&keys, 5.0), 29.0, "and before the first");
        assert_eq!(loop_frame(&[7.0], 40.0), 7.0, "one key: held");
        assert_eq!(loop_frame(&keys, f32::NAN), 12.0);
        let at = |t: f32| instances_in(GhostMode::Loop, &rig, &clip, t, &keys, o);
        let (a, b) = (at(14.0), at(30.0));
        let ghost_offsets = |g: &[Ghost]| -> Vec<(f32, Vec2)> {
            g[1..].iter().map(|x| (x.frame, x.offset)).collect()
        };
        assert_eq!(
            ghost_offsets(&a),
            ghost_offsets(&b),
            "the keyframes hold still"
        );
        assert_eq!(a[0].offset, o.at(12.0, 14.0), "the character walks across");
        assert_eq!(b[0].offset, o.at(12.0, 30.0));
        let scroll = instances_in(GhostMode::Scroll, &rig, &clip, 14.0, &keys, o);
        assert_eq!(scroll, instances(&rig, &clip, 14.0, &keys, o));
        assert_ne!(
            ghost_offsets(&scroll),
            ghost_offsets(&a),
            "scroll mode moves them"
        );
    }
}
