//! Action surfaces (§4.3): key lines of action interpolated by a piecewise
//! bicubic Bézier surface `S(u, t) = Σⱼ (Σᵢ Bᵢ(u) Pᵢⱼ) Bⱼ(t)`, one patch per
//! pair of consecutive keys, evaluated by kernel 4
//! ([`croquis_reference::kernels::surface::Surface`]).
//!
//! Patch `k` has the key curves `k` and `k + 1` as its columns `j = 0` and
//! `j = 3`. Its two intermediate curves (`j = 1, 2`) are drawn
//! ([`KeyLoa::intermediate`]) or derived automatically by this rule: each
//! control point `Pᵢ` of the key curves follows, over frames, the C¹ cubic
//! Hermite curve of [`crate::model::curve::Curve::from_samples`] through its key
//! positions — non-uniform Catmull-Rom slopes `mₖ = (Pₖ₊₁ − Pₖ₋₁) / (fₖ₊₁ −
//! fₖ₋₁)` at interior keys, the one-sided secant at the first and last keys
//! — and the intermediate points are that Hermite span's Bézier inner
//! points, `Pᵢ₁ = Pᵢ(fₖ) + hₖ mₖ / 3` and `Pᵢ₂ = Pᵢ(fₖ₊₁) − hₖ mₖ₊₁ / 3`
//! (`hₖ = fₖ₊₁ − fₖ`). Both patches meeting at a key use the same slope, so
//! `∂S/∂frame` is continuous there: the piecewise surface is C¹ in time.
//! With only two keys the slopes are the secant and the surface blends the
//! keys linearly; drawn intermediate curves give it an S (figure 16) but
//! keep C¹ only where the user draws them so.
//!
//! `u` is each curve's Bézier parameter (sampled uniformly by the kernel);
//! posing (§2) re-parameterises by arc length.

use crate::model::curve::Curve;
use crate::tools::loa::{sorted_keys, CubicBez2, FrameLoa, KeyLoa, LoaError};
use croquis_reference::kernel::Runner;
use croquis_reference::kernels::surface::{bernstein3, eval_patch, patch_time, Surface};
use croquis_reference::layout::{SurfaceItem, SurfaceParams, SurfacePatch, SurfacePoint};
use glam::Vec2;

/// A piecewise bicubic action surface over a set of key lines of action.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionSurface {
    patches: Vec<SurfacePatch>,
    key_frames: Vec<f32>,
}

/// One patch's control net from its four column curves and its frames.
pub fn patch_from_curves(curves: [CubicBez2; 4], frame0: f32, frame1: f32) -> SurfacePatch {
    let mut points = [[0.0f32; 2]; 16];
    for (j, c) in curves.iter().enumerate() {
        for (i, p) in c.points().iter().enumerate() {
            points[4 * j + i] = p.to_array();
        }
    }
    SurfacePatch {
        points,
        frame0,
        frame1,
        inv_span: (1.0 / (f64::from(frame1) - f64::from(frame0))) as f32,
        pad: 0.0,
    }
}

/// Column `j` of a patch (0, 3: key curves; 1, 2: intermediate curves).
pub fn patch_curve(patch: &SurfacePatch, j: usize) -> CubicBez2 {
    let p = |i: usize| Vec2::from(patch.points[(4 * j + i) % 16]);
    CubicBez2::new(p(0), p(1), p(2), p(3))
}

impl ActionSurface {
    /// Builds the surface from key lines of action in any order (at least
    /// two, at distinct frames). Polyline keys are first replaced by their
    /// §2.3.1 fit with tangent weight `alpha`.
    pub fn new(keys: &[KeyLoa], alpha: f32) -> Result<Self, LoaError> {
        let keys = sorted_keys(keys)?;
        let curves = keys
            .iter()
            .map(|k| k.curve.to_bezier(alpha))
            .collect::<Result<Vec<_>, _>>()?;
        let frames: Vec<f32> = keys.iter().map(|k| k.frame).collect();
        // tracks[i][axis]: control point i's coordinate over frames.
        let mut tracks: Vec<[Curve; 2]> = Vec::with_capacity(4);
        for i in 0..4 {
            let track = |axis: usize| {
                let pts: Vec<(f32, f32)> = frames
                    .iter()
                    .zip(&curves)
                    .map(|(&f, c)| (f, c.points()[i][axis]))
                    .collect();
                Curve::from_samples(&pts)
            };
            tracks.push([track(0)?, track(1)?]);
        }
        let patches = (0..keys.len() - 1)
            .map(|k| {
                let (f0, f1) = (frames[k], frames[k + 1]);
                let mids = keys[k].intermediate.unwrap_or_else(|| {
                    let h = f1 - f0;
                    let inner = |i: usize, end: bool| {
                        let slope = |axis: usize| {
                            let keys = tracks[i][axis].keys();
                            if end {
                                -keys[k + 1].in_tangent
                            } else {
                                keys[k].out_tangent
                            }
                        };
                        let base = curves[if end { k + 1 } else { k }].points()[i];
                        base + Vec2::new(slope(0), slope(1)) * (h / 3.0)
                    };
                    [
                        CubicBez2::from_points([0, 1, 2, 3].map(|i| inner(i, false))),
                        CubicBez2::from_points([0, 1, 2, 3].map(|i| inner(i, true))),
                    ]
                });
                patch_from_curves([curves[k], mids[0], mids[1], curves[k + 1]], f0, f1)
            })
            .collect();
        Ok(Self {
            patches,
            key_frames: frames,
        })
    }

    /// The patches (the kernel's table rows), in frame order.
    pub fn patches(&self) -> &[SurfacePatch] {
        &self.patches
    }

    /// The key frames, in order.
    pub fn key_frames(&self) -> &[f32] {
        &self.key_frames
    }

    /// The patch covering `frame`: patch `k` spans `[fₖ, fₖ₊₁)`; frames
    /// before the first or after the last key use the end patches (which
    /// hold the end key curves).
    pub fn patch_index(&self, frame: f32) -> usize {
        let interior = &self.key_frames[1..self.key_frames.len().saturating_sub(1).max(1)];
        interior.partition_point(|&f| f <= frame)
    }

    /// The work item that evaluates `frame`, for a table where this
    /// surface's patches start at row `base` (several characters share one
    /// table).
    pub fn item(&self, frame: f32, base: u32) -> SurfaceItem {
        SurfaceItem {
            patch_index: base + self.patch_index(frame) as u32,
            frame,
        }
    }

    /// The lines of action at `frames`, `u_samples` (≥ 2) points each,
    /// evaluated by kernel 4 through `runner` (flagged samples dropped).
    pub fn evaluate<R: Runner>(
        &self,
        runner: &mut R,
        frames: &[f32],
        u_samples: u32,
    ) -> Result<Vec<FrameLoa>, LoaError> {
        let (params, items) = self.batch(frames, u_samples)?;
        let mut out = vec![SurfacePoint::default(); items.len() * u_samples as usize];
        runner.run::<Surface>(&params, &self.patches, &items, &mut out)?;
        Ok(self.frames_from_outputs(frames, &out, u_samples))
    }

    /// Kernel parameters and items that evaluate this surface alone at
    /// `frames`, `u_samples` (≥ 2) points per line.
    fn batch(
        &self,
        frames: &[f32],
        u_samples: u32,
    ) -> Result<(SurfaceParams, Vec<SurfaceItem>), LoaError> {
        if u_samples < 2 {
            return Err(LoaError::TooFewSamples {
                what: "u samples",
                min: 2,
                found: u_samples as usize,
            });
        }
        let params = SurfaceParams::new(self.patches.len() as u32, u_samples);
        Ok((params, frames.iter().map(|&f| self.item(f, 0)).collect()))
    }

    /// `S(u, t(frame))` with the kernel's per-sample function (one point,
    /// for tools that need a single value; batches go through the kernel).
    pub fn eval(&self, u: f32, frame: f32) -> Option<Vec2> {
        let patch = self.patches.get(self.patch_index(frame))?;
        let t = patch_time(patch, frame)?;
        Some(eval_patch(patch, &bernstein3(u), &bernstein3(t)))
    }

    /// Groups kernel outputs (`u_samples` rows per item, items in the order
    /// of `frames`) into lines of action; flagged samples are dropped.
    fn frames_from_outputs(
        &self,
        frames: &[f32],
        outputs: &[SurfacePoint],
        u_samples: u32,
    ) -> Vec<FrameLoa> {
        frames
            .iter()
            .zip(outputs.chunks(u_samples.max(1) as usize))
            .map(|(&frame, rows)| FrameLoa {
                frame,
                key: self.key_frames.contains(&frame),
                points: rows
                    .iter()
                    .filter(|r| r.flags == 0)
                    .map(|r| Vec2::from(r.pixel))
                    .collect(),
            })
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::tools::angle_length::{AngleLength, AngleLengthOptions};
    use crate::tools::loa::{KeyLoaFile, DEFAULT_ALPHA};
    use croquis_reference::kernel::CpuRunner;

    #[test]
    fn key_file_to_frames_json() {
        // The library path `croquis surface` takes (docs/surface.md format).
        let json = r#"{"keys": [
            {"frame": 0, "curve": {"bezier": {"p0": [100, 400], "p1": [250, 150], "p2": [450, 150], "p3": [600, 400]}}},
            {"frame": 24, "curve": {"polyline": [[100, 300], [250, 380], [400, 300], [500, 220], [600, 300]]}},
            {"frame": 12, "curve": {"bezier": {"p0": [120, 380], "p1": [260, 300], "p2": [420, 500], "p3": [610, 350]}},
             "intermediate": [{"p0": [120, 370], "p1": [260, 320], "p2": [420, 450], "p3": [610, 340]},
                              {"p0": [110, 330], "p1": [260, 350], "p2": [420, 380], "p3": [600, 320]}]}
        ]}"#;
        let file: KeyLoaFile = serde_json::from_str(json).unwrap();
        let frames: Vec<f32> = (0..=24).map(|f| f as f32).collect();
        let surface = ActionSurface::new(&file.keys, DEFAULT_ALPHA).unwrap();
        assert_eq!(surface.patches().len(), 2, "two patches");
        assert_eq!(
            patch_curve(&surface.patches()[1], 1),
            file.keys[2].intermediate.unwrap()[0],
            "a drawn intermediate curve is used as given"
        );
        let lines = surface
            .evaluate(&mut CpuRunner::Rayon, &frames, 16)
            .unwrap();
        assert_eq!(lines.len(), 25, "one line per frame");
        assert_eq!(
            lines.iter().filter(|l| l.key).count(),
            3,
            "three key frames"
        );
        let angle = AngleLength::new(&file.keys, &AngleLengthOptions::default()).unwrap();
        let al_lines = angle.frames(&frames);
        assert!(
            al_lines.iter().all(|l| l.points.len() == 5),
            "bezier keys resampled to the polyline's 5 points"
        );
        let text = serde_json::to_string(&lines).unwrap();
        let back: Vec<FrameLoa> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, lines, "frames JSON round-trips");
    }
}
