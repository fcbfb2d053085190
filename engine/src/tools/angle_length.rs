//! Angle–length interpolation of key lines of action (§4.2, after Guay et
//! al.).
//!
//! Each key polyline `q₀ … qₙ` becomes a root `x₀ = q₀` and `n` segments
//! `(θₖ, Lₖ)`, `θₖ` measured from the screen +X axis towards +Y (screen y is
//! down). Every key must have the same `n`. Root, angles and lengths are
//! interpolated over time, one scalar channel each, and the curve is
//! rebuilt as `q_{j+1} = x₀ + Σ_{k ≤ j} Lₖ R(θₖ) X` (the report's formula,
//! with the root counted as point 0).
//!
//! **Tangent rule.** Each channel is a C¹ cubic Hermite curve through its
//! key values ([`crate::model::curve::Curve`]) whose slopes follow Fritsch–Butland
//! (the monotone "PCHIP" rule): at an interior key, the weighted harmonic
//! mean of the two neighbouring secant slopes, or 0 where the data turn
//! (a local extremum); at the first and last keys, the one-sided secant.
//! Such slopes are at most three times either secant, so every span is
//! monotone: an interpolated length always lies between its two keys'
//! lengths and angles never overshoot.
//!
//! **Angles.** [`AngleMode::Shortest`] is the report's method: each
//! segment's absolute angle is unwrapped across keys so that it turns the
//! shortest way, which is what twists a wrist the wrong way (figure 15)
//! when the arm turns one way and the hand, absolutely, the other.
//! [`AngleMode::Relative`] avoids it the way a rig's local transforms do:
//! only the first segment's absolute angle is unwrapped; every other
//! segment interpolates its bend relative to the previous segment, in
//! (−π, π] at each key, so a joint bent one way at both keys stays bent that
//! way in between.

use crate::model::curve::{Curve, Key};
use crate::tools::loa::{
    sorted_keys, FrameLoa, KeyCurve, KeyLoa, LoaError, DEFAULT_ARC_SUBDIVISIONS,
};
use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::f32::consts::{PI, TAU};

/// How segment angles are interpolated between keys.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum AngleMode {
    /// Absolute angles, each the shortest way (§4.2 as the report did it).
    #[default]
    Shortest,
    /// Root angle the shortest way, then each segment's bend relative to
    /// the previous one (avoids the figure-15 wrist flip).
    Relative,
}

/// Options of [`AngleLength::new`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AngleLengthOptions {
    /// Segments per key when every key is a Bézier (each is resampled at
    /// equal arc length); polyline keys use their own count.
    pub segments: usize,
    /// How angles are interpolated.
    pub angles: AngleMode,
}

impl Default for AngleLengthOptions {
    /// 16 segments, shortest-way angles (the report's method).
    fn default() -> Self {
        Self {
            segments: 16,
            angles: AngleMode::Shortest,
        }
    }
}

/// A polyline as a root and segments `(θ, L)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposition {
    /// The first point.
    pub root: Vec2,
    /// Absolute angle of each segment (radians, from +X towards +Y).
    pub angles: Vec<f32>,
    /// Length of each segment (pixels).
    pub lengths: Vec<f32>,
}

impl Decomposition {
    /// Splits a polyline (at least two points, no zero-length segment);
    /// a zero-length segment is reported with `key` as its key index.
    pub fn of(points: &[Vec2], key: usize) -> Result<Self, LoaError> {
        let Some(&root) = points.first() else {
            return Err(LoaError::TooFewSamples {
                what: "polyline points",
                min: 2,
                found: 0,
            });
        };
        if points.len() < 2 {
            return Err(LoaError::TooFewSamples {
                what: "polyline points",
                min: 2,
                found: points.len(),
            });
        }
        let mut angles = Vec::with_capacity(points.len() - 1);
        let mut lengths = Vec::with_capacity(points.len() - 1);
        for (segment, w) in points.windows(2).enumerate() {
            let d = w[1] - w[0];
            let l = d.length();
            if l <= 0.0 || !l.is_finite() {
                return Err(LoaError::DegenerateSegment { key, segment });
            }
            angles.push(d.y.atan2(d.x));
            lengths.push(l);
        }
        Ok(Self {
            root,
            angles,
            lengths,
        })
    }

    /// Rebuilds the polyline: the root, then the end of each segment.
    pub fn points(&self) -> Vec<Vec2> {
        let mut p = self.root;
        let mut out = Vec::with_capacity(self.angles.len() + 1);
        out.push(p);
        for (&a, &l) in self.angles.iter().zip(&self.lengths) {
            p += Vec2::new(a.cos(), a.sin()) * l;
            out.push(p);
        }
        out
    }
}

/// `a` wrapped to [−π, π] (the representative nearest 0).
pub fn wrap_angle(a: f32) -> f32 {
    let w = a - TAU * (a / TAU).round();
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// The monotone C¹ Hermite curve through `(frame, value)` points with
/// strictly increasing frames (Fritsch–Butland slopes, see the module doc).
pub fn monotone_curve(points: &[(f32, f32)]) -> Result<Curve, LoaError> {
    let n = points.len();
    let secant = |k: usize| {
        let ((f0, v0), (f1, v1)) = (points[k], points[k + 1]);
        (f64::from(v1) - f64::from(v0)) / (f64::from(f1) - f64::from(f0))
    };
    let span = |k: usize| f64::from(points[k + 1].0) - f64::from(points[k].0);
    let keys = (0..n)
        .map(|k| {
            let slope = if n < 2 {
                0.0
            } else if k == 0 {
                secant(0)
            } else if k == n - 1 {
                secant(n - 2)
            } else {
                let (d0, d1) = (secant(k - 1), secant(k));
                if d0 * d1 <= 0.0 {
                    0.0
                } else {
                    let (h0, h1) = (span(k - 1), span(k));
                    let (w0, w1) = (2.0 * h1 + h0, h1 + 2.0 * h0);
                    (w0 + w1) / (w0 / d0 + w1 / d1)
                }
            };
            Key {
                frame: points[k].0,
                value: points[k].1,
                in_tangent: slope as f32,
                out_tangent: slope as f32,
            }
        })
        .collect();
    Ok(Curve::new(keys)?)
}

/// Angle–length interpolation of a set of key lines of action.
#[derive(Clone, Debug, PartialEq)]
pub struct AngleLength {
    root: [Curve; 2],
    /// Shortest: absolute angle per segment. Relative: absolute angle of
    /// segment 0, then bends.
    angles: Vec<Curve>,
    lengths: Vec<Curve>,
    mode: AngleMode,
    key_frames: Vec<f32>,
}

impl AngleLength {
    /// Builds the interpolation. Keys may come in any order; at least two,
    /// at distinct frames. Polyline keys are used as drawn and must all have
    /// the same sample count; Bézier keys are resampled at equal arc length
    /// to that count (or to `options.segments + 1` when no key is a polyline).
    pub fn new(keys: &[KeyLoa], options: &AngleLengthOptions) -> Result<Self, LoaError> {
        let keys = sorted_keys(keys)?;
        let mut count = None;
        for (k, key) in keys.iter().enumerate() {
            if let KeyCurve::Polyline(p) = &key.curve {
                match count {
                    None => count = Some((k, p.len())),
                    Some((_, c)) if c != p.len() => {
                        return Err(LoaError::SampleCountMismatch {
                            key: k,
                            expected: c,
                            found: p.len(),
                        })
                    }
                    Some(_) => {}
                }
            }
        }
        let count = match count {
            Some((_, c)) => c,
            None => options.segments.saturating_add(1),
        };
        if count < 2 {
            return Err(LoaError::TooFewSamples {
                what: "angle-length segments",
                min: 1,
                found: count.saturating_sub(1),
            });
        }
        let decs = keys
            .iter()
            .enumerate()
            .map(|(k, key)| match &key.curve {
                KeyCurve::Polyline(p) => Decomposition::of(p, k),
                KeyCurve::Bezier(b) => {
                    Decomposition::of(&b.arc_length_points(count, DEFAULT_ARC_SUBDIVISIONS)?, k)
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let frames: Vec<f32> = keys.iter().map(|k| k.frame).collect();
        let channel = |value: &dyn Fn(&Decomposition) -> f32| {
            let pts: Vec<(f32, f32)> = frames
                .iter()
                .zip(&decs)
                .map(|(&f, d)| (f, value(d)))
                .collect();
            monotone_curve(&pts)
        };
        let unwrapped = |seg: usize| {
            let mut prev: Option<f32> = None;
            let pts: Vec<(f32, f32)> = frames
                .iter()
                .zip(&decs)
                .map(|(&f, d)| {
                    let a = match prev {
                        None => d.angles[seg],
                        Some(p) => p + wrap_angle(d.angles[seg] - p),
                    };
                    prev = Some(a);
                    (f, a)
                })
                .collect();
            monotone_curve(&pts)
        };
        let segments = count - 1;
        let angles = (0..segments)
            .map(|seg| match (options.angles, seg) {
                (AngleMode::Shortest, _) | (AngleMode::Relative, 0) => unwrapped(seg),
                (AngleMode::Relative, _) => {
                    channel(&|d: &Decomposition| wrap_angle(d.angles[seg] - d.angles[seg - 1]))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let lengths = (0..segments)
            .map(|seg| channel(&|d: &Decomposition| d.lengths[seg]))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            root: [channel(&|d| d.root.x)?, channel(&|d| d.root.y)?],
            angles,
            lengths,
            mode: options.angles,
            key_frames: frames,
        })
    }

    /// The key frames, in order.
    pub fn key_frames(&self) -> &[f32] {
        &self.key_frames
    }

    /// Segments per curve.
    pub fn segments(&self) -> usize {
        self.lengths.len()
    }

    /// The interpolated root and segments at `frame` (held before the first
    /// and after the last key); angles are absolute.
    pub fn decomposition(&self, frame: f32) -> Decomposition {
        let mut angles = Vec::with_capacity(self.angles.len());
        for (k, c) in self.angles.iter().enumerate() {
            let v = c.eval(frame);
            let a = match (self.mode, angles.last()) {
                (AngleMode::Relative, Some(&prev)) if k > 0 => prev + v,
                _ => v,
            };
            angles.push(a);
        }
        Decomposition {
            root: Vec2::new(self.root[0].eval(frame), self.root[1].eval(frame)),
            angles,
            lengths: self.lengths.iter().map(|c| c.eval(frame)).collect(),
        }
    }

    /// The interpolated line of action at `frame`.
    pub fn eval(&self, frame: f32) -> Vec<Vec2> {
        self.decomposition(frame).points()
    }

    /// The lines of action at each of `frames`, key frames marked.
    pub fn frames(&self, frames: &[f32]) -> Vec<FrameLoa> {
        frames
            .iter()
            .map(|&f| FrameLoa {
                frame: f,
                key: self.key_frames.contains(&f),
                points: self.eval(f),
            })
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_nearest_representative() {
        for (a, w) in [
            (0.0, 0.0),
            (3.5 * PI, -0.5 * PI),
            (-1.5 * PI, 0.5 * PI),
            (PI, PI),
        ] {
            assert!((wrap_angle(a) - w).abs() < 1e-5, "{a} -> {}", wrap_angle(a));
        }
    }

    #[test]
    fn monotone_curve_never_overshoots() {
        let pts = [(0.0, 1.0), (4.0, 2.0), (5.0, 2.1), (12.0, 0.5), (13.0, 0.6)];
        let c = monotone_curve(&pts).expect("valid");
        for w in pts.windows(2) {
            let (lo, hi) = (w[0].1.min(w[1].1), w[0].1.max(w[1].1));
            for i in 0..=50 {
                let f = w[0].0 + (w[1].0 - w[0].0) * i as f32 / 50.0;
                let v = c.eval(f);
                assert!(
                    v >= lo - 1e-6 && v <= hi + 1e-6,
                    "{v} outside [{lo}, {hi}] at {f}"
                );
            }
        }
        // A Catmull-Rom slope at frame 4 would be (2.1 - 1) / 5 = 0.22 and
        // overshoot 2.1 in the span [4, 5]; the monotone one is smaller.
        assert!(c.keys()[1].out_tangent < 0.2, "{}", c.keys()[1].out_tangent);
    }

    #[test]
    fn decomposition_round_trips() {
        let pts = [
            Vec2::new(1.0, 2.0),
            Vec2::new(4.0, 6.0),
            Vec2::new(4.0, 1.0),
        ];
        let d = Decomposition::of(&pts, 0).expect("valid");
        assert_eq!(d.lengths, [5.0, 5.0], "lengths");
        for (a, b) in d.points().iter().zip(&pts) {
            assert!(a.distance(*b) < 1e-5, "{a} vs {b}");
        }
        assert!(
            matches!(
                Decomposition::of(&[Vec2::ZERO, Vec2::ONE, Vec2::ONE], 3),
                Err(LoaError::DegenerateSegment { key: 3, segment: 1 })
            ),
            "zero segment"
        );
    }
}
