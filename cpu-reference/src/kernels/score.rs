//! Kernel 3, multi-character / ghost bodyline scoring: the twin of
//! `shaders/score.comp`.
//!
//! A *candidate* is one character, at one ghost (its pose at a keyframe,
//! drawn with a screen-space offset), for one stroke piece. Its controllers
//! are projected through the batch camera, shifted by the ghost's offset,
//! and the controllers nearest the piece's two ends become the bodyline's
//! ends; the candidate's score is the sum of the two end distances (§3.1:
//! lower is better).
//!
//! **Reduction and tie rule.** A work item is a *tile* of `params.tile`
//! candidates; the per-item function reduces its tile to the best one, and
//! the host reduces the tiles' winners with the same rule ([`better`]):
//! lower score wins; equal scores go to the lower candidate (table) index.
//! Inside a candidate, the nearest controller to each end is the lowest
//! row among those at the smallest squared distance. Both rules are total
//! orders on exact values, so every backend and every tiling pick the same
//! candidate when the backends' scores agree bit for bit, and the same
//! candidate or an equally good one within the kernel's tolerance
//! otherwise.
//!
//! The device-side reduction is therefore *inside each invocation* (over
//! its tile's candidates and their controllers), not across invocations:
//! the engine's kernel contract gives each work item its own output rows
//! and the CPU twin sees one work item at a time, so a workgroup-shared or
//! atomic reduction would produce rows the reference cannot reproduce.
//! The host finishes over `candidates / tile` rows, which is at most a few
//! hundred for the scenes of §3 and §6 (16 characters × 13 ghosts).

use crate::kernel::{table_count, BatchError, Kernel};
use crate::kernels::project::project_point;
use crate::layout::{
    CameraGpu, ScoreCandidate, ScoreItem, ScoreOut, ScoreParams, SCORE_BAD_CANDIDATE, SCORE_EMPTY,
    SCORE_NONE, SCORE_SKIP,
};
use glam::{Vec3, Vec4};

/// The kernel camera described by the batch parameters (only `view_proj`
/// and `viewport` are read by [`project_point`]).
pub fn camera_of(params: &ScoreParams) -> CameraGpu {
    CameraGpu {
        view_proj: params.view_proj,
        inv_view_proj: params.view_proj,
        eye: Vec4::ZERO,
        forward: Vec4::ZERO,
        viewport: Vec4::new(params.viewport[0], params.viewport[1], 0.0, 0.0),
    }
}

/// Squared pixel distance, in the shader's operation order (no fused
/// multiply-add: Rust never contracts, the shader marks it `precise`).
fn distance2(a: [f32; 2], b: [f32; 2]) -> f32 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

/// Scores one candidate: its nearest controller rows to the piece's ends
/// and the §3.1 score. `None` when no row is in front of the camera.
pub fn score_candidate(
    cam: &CameraGpu,
    candidate: &ScoreCandidate,
    index: u32,
    rows: &[ScoreItem],
) -> Option<ScoreOut> {
    let (mut best_s, mut best_e) = (0.0f32, 0.0f32);
    let (mut row_s, mut row_e) = (SCORE_SKIP, SCORE_SKIP);
    for (r, item) in rows.iter().enumerate() {
        if item.candidate == SCORE_SKIP {
            continue;
        }
        let p = project_point(cam, Vec3::from(item.position));
        if p.flags != 0 {
            continue;
        }
        let px = [
            p.pixel[0] + candidate.offset[0],
            p.pixel[1] + candidate.offset[1],
        ];
        let ds = distance2(px, candidate.start);
        let de = distance2(px, candidate.end);
        if row_s == SCORE_SKIP || ds < best_s {
            best_s = ds;
            row_s = r as u32;
        }
        if row_e == SCORE_SKIP || de < best_e {
            best_e = de;
            row_e = r as u32;
        }
    }
    if row_s == SCORE_SKIP || row_e == SCORE_SKIP {
        return None;
    }
    let start_distance = best_s.sqrt();
    let end_distance = best_e.sqrt();
    Some(ScoreOut {
        score: start_distance + end_distance,
        start_distance,
        end_distance,
        candidate: index,
        start: row_s,
        end: row_e,
        flags: 0,
        scored: 1,
    })
}

/// The tie rule: whether `a` beats `b` (lower score, then lower candidate
/// index). Used inside tiles and by the host over tiles.
pub fn better(a: &ScoreOut, b: &ScoreOut) -> bool {
    a.score < b.score || (a.score == b.score && a.candidate < b.candidate)
}

/// The output of a tile with nothing scorable.
pub const EMPTY_OUT: ScoreOut = ScoreOut {
    score: SCORE_NONE,
    start_distance: SCORE_NONE,
    end_distance: SCORE_NONE,
    candidate: SCORE_SKIP,
    start: SCORE_SKIP,
    end: SCORE_SKIP,
    flags: SCORE_EMPTY,
    scored: 0,
};

/// Reduces tile outputs (any backend) to the best scored candidate with
/// [`better`]; `None` when no tile scored anything.
pub fn best_of(outs: &[ScoreOut]) -> Option<ScoreOut> {
    outs.iter()
        .filter(|o| o.scored > 0)
        .fold(None, |best: Option<ScoreOut>, o| match best {
            Some(b) if !better(o, &b) => Some(b),
            _ => Some(*o),
        })
}

/// The scoring kernel: one work item = one tile of candidates.
pub struct Score;

impl Kernel for Score {
    const NAME: &'static str = "score";
    type Params = ScoreParams;
    type Table = ScoreCandidate;
    type Item = ScoreItem;
    type Out = ScoreOut;

    fn check_table(params: &ScoreParams, table: &[ScoreCandidate]) -> Result<(), BatchError> {
        table_count::<Self>("candidate_count", params.candidate_count, table.len())
    }

    fn inputs_per_work(params: &ScoreParams) -> usize {
        params.controllers as usize * params.tile as usize
    }

    fn tolerance() -> f32 {
        1e-3
    }

    fn difference(a: &ScoreOut, b: &ScoreOut) -> f32 {
        if (a.candidate, a.start, a.end, a.flags, a.scored)
            != (b.candidate, b.start, b.end, b.flags, b.scored)
        {
            return f32::INFINITY;
        }
        [
            a.score - b.score,
            a.start_distance - b.start_distance,
            a.end_distance - b.end_distance,
        ]
        .iter()
        .fold(0.0, |m: f32, d| m.max(d.abs()))
    }

    fn eval(
        params: &ScoreParams,
        table: &[ScoreCandidate],
        input: &[ScoreItem],
        out: &mut [ScoreOut],
    ) {
        let cam = camera_of(params);
        let n = params.controllers as usize;
        let mut best = EMPTY_OUT;
        let mut flags = 0;
        let mut scored = 0;
        for rows in input.chunks_exact(n.max(1)) {
            let index = rows[0].candidate;
            if index == SCORE_SKIP {
                continue;
            }
            let Some(candidate) = table
                .get(index as usize)
                .filter(|_| index < params.candidate_count)
            else {
                flags |= SCORE_BAD_CANDIDATE;
                continue;
            };
            if let Some(s) = score_candidate(&cam, candidate, index, rows) {
                scored += 1;
                if scored == 1 || better(&s, &best) {
                    best = s;
                }
            }
        }
        if scored == 0 {
            flags |= SCORE_EMPTY;
        }
        best.flags = flags;
        best.scored = scored;
        out[0] = best;
    }
}
