//! Ghosts (report §6, DESIGN §8): the character at other keyframes, drawn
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
}
