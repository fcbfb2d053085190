//! Mirrors `shaders/common/score.glsl` (kernel 3: bodyline scoring).

use bytemuck::{Pod, Zeroable};
use glam::Mat4;
use serde::{Deserialize, Serialize};

/// Batch-wide parameters of the scoring kernel (push constants on the
/// GPU). One camera per batch: ghosts are the character at other
/// keyframes drawn *through the viewport's current camera*, shifted on
/// screen, so every candidate of a stroke is seen by the same camera.
/// Mirrors `shaders/common/score.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreParams {
    /// Projection × view of the viewport camera (as `CameraGpu::view_proj`).
    pub view_proj: Mat4,
    /// Viewport width and height in pixels.
    pub viewport: [f32; 2],
    /// Item rows per candidate (the longest candidate's controller count;
    /// shorter candidates pad with [`SCORE_SKIP`] rows).
    pub controllers: u32,
    /// Candidates per work item: the kernel reduces each tile to its best
    /// candidate, the host reduces the tiles' winners.
    pub tile: u32,
    /// Rows in the candidate table (bounds check on the GPU).
    pub candidate_count: u32,
    /// Padding to 96 bytes.
    pub pad: [u32; 3],
}
field_layout!(ScoreParams {
    view_proj,
    viewport,
    controllers,
    tile,
    candidate_count,
    pad
});

impl Default for ScoreParams {
    fn default() -> Self {
        Self {
            view_proj: Mat4::IDENTITY,
            viewport: [1.0, 1.0],
            controllers: 1,
            tile: 1,
            candidate_count: 0,
            pad: [0; 3],
        }
    }
}

/// One candidate = one character at one ghost for one stroke piece: the
/// piece's two ends and the ghost's screen-space offset. The table row
/// (binding 0). Mirrors `shaders/common/score.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreCandidate {
    /// First end of the stroke piece (pixels).
    pub start: [f32; 2],
    /// Last end of the stroke piece (pixels).
    pub end: [f32; 2],
    /// Screen-space offset added to every projected controller (pixels).
    pub offset: [f32; 2],
    /// Padding to 32 bytes.
    pub pad: [u32; 2],
}
field_layout!(ScoreCandidate {
    start,
    end,
    offset,
    pad
});

/// One controller of one candidate (binding 1): `controllers` consecutive
/// rows make a candidate, `tile` candidates a work item.
/// Mirrors `shaders/common/score.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreItem {
    /// World position of the controller (metres).
    pub position: [f32; 3],
    /// Table row of the candidate. The candidate's first row names it;
    /// [`SCORE_SKIP`] marks a padding row (skipped), and a first row of
    /// [`SCORE_SKIP`] a padding candidate.
    pub candidate: u32,
}
field_layout!(ScoreItem {
    position,
    candidate
});

/// The best candidate of one work item (binding 2).
/// Mirrors `shaders/common/score.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreOut {
    /// `start_distance + end_distance` (§3.1; lower is better), or
    /// [`SCORE_NONE`] when no candidate of the tile could be scored.
    pub score: f32,
    /// Pixels between the piece's start and its nearest controller.
    pub start_distance: f32,
    /// Pixels between the piece's end and its nearest controller.
    pub end_distance: f32,
    /// Table row of the best candidate, or [`SCORE_SKIP`].
    pub candidate: u32,
    /// Row (0..`controllers`) of the controller nearest the start.
    pub start: u32,
    /// Row (0..`controllers`) of the controller nearest the end.
    pub end: u32,
    /// [`SCORE_EMPTY`] and/or [`SCORE_BAD_CANDIDATE`], or 0.
    pub flags: u32,
    /// Candidates of the tile that had at least one visible controller.
    pub scored: u32,
}
field_layout!(ScoreOut {
    score,
    start_distance,
    end_distance,
    candidate,
    start,
    end,
    flags,
    scored
});

/// Candidate index of a padding row or candidate, and of "no candidate".
pub const SCORE_SKIP: u32 = u32::MAX;
/// Score of a tile without a scorable candidate: finite (JSON-safe) and
/// larger than any real score, so it always loses.
pub const SCORE_NONE: f32 = f32::MAX;
/// Flag: no candidate of the tile had a controller in front of the camera.
pub const SCORE_EMPTY: u32 = 1;
/// Flag: a row named a candidate outside the table (that candidate is skipped).
pub const SCORE_BAD_CANDIDATE: u32 = 2;
