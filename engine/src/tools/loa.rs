//! Lines of action (LOA): 2D cubic Béziers in screen space (§2.3.1, §2.6),
//! the key lines of action that animate them (§4), and the per-frame
//! result both interpolation methods (`angle_length`, `surface`) produce.
//!
//! A line of action is "in C or in S", i.e. a cubic Bézier. A drawn stroke
//! is replaced by the cubic minimising (§2.3.1)
//!
//! `E = ½ Σᵢ ‖B(tᵢ) − Qᵢ‖² + α ‖B′(tᵢ) − Vᵢ‖²`
//!
//! with `tᵢ` the normalised arc length of sample `Qᵢ` and `Vᵢ` the stroke's
//! tangent in the same parameter (unit direction × stroke length, so
//! `‖Vᵢ‖ ≈ ‖B′‖`). Setting the gradient to zero gives one 4×4 linear system
//! `M P = R` per axis, with the same matrix `M` for x and y. The inverse use
//! (§2.6, "LOA from a pose") fits the same cubic to projected controller
//! positions: [`CubicBez2::fit`].

use crate::model::error::ModelError;
use crate::model::stroke::{Stroke, StrokeError};
use croquis_reference::kernel::RunError;
use croquis_reference::kernels::surface::bernstein3;
use glam::{DVec2, Vec2};
use serde::{Deserialize, Serialize};

/// Default weight α of the tangent term. With `tᵢ` normalised, `‖B′‖` is
/// about the curve's length `ℓ`, so a tangent off by `δ` radians costs
/// `α ℓ² δ²`, the same as a position off by `√α ℓ δ`: with 0.01, a 0.1 rad
/// tangent error weighs like a 1 % of length position error. Enough to keep
/// the fit's ends heading the way the stroke does without letting
/// hand jitter (amplified by differencing) dominate. `0` is plain least
/// squares on positions.
pub const DEFAULT_ALPHA: f32 = 0.01;

/// Chords used to measure a Bézier's arc length; the chord error of a
/// cubic falls as `1/n²`, so 256 chords is far below a pixel for any
/// on-screen curve.
pub const DEFAULT_ARC_SUBDIVISIONS: usize = 256;

/// Why a line of action or a set of key lines of action is unusable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoaError {
    /// The points to fit do not form a stroke (empty, one point, non-finite,
    /// zero length).
    #[error("cannot fit a line of action: {0}")]
    Stroke(#[from] StrokeError),
    /// The action-surface kernel's run failed.
    #[error("action-surface kernel: {0}")]
    Run(#[from] RunError),
    /// The least-squares system has no unique solution (too few distinct
    /// parameters for α = 0, e.g. fewer than four points).
    #[error("the least-squares fit is singular: {points} points, alpha {alpha}")]
    Singular {
        /// Points given.
        points: usize,
        /// Tangent weight used.
        alpha: f32,
    },
    /// α must be finite and non-negative.
    #[error("the tangent weight alpha must be finite and >= 0, got {0}")]
    BadAlpha(f32),
    /// Interpolation needs at least two key lines of action.
    #[error("at least two key lines of action are needed, found {found}")]
    TooFewKeys {
        /// Keys given.
        found: usize,
    },
    /// Two keys share a frame: the interpolation in time would divide by a
    /// zero span.
    #[error("keys {first} and {second} are both at frame {frame}")]
    SameFrame {
        /// The shared frame.
        frame: f32,
        /// Index (as given) of the first key.
        first: usize,
        /// Index (as given) of the second key.
        second: usize,
    },
    /// A key's frame or a point is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where the value was found.
        what: String,
    },
    /// Polyline keys correspond point by point, so they must have the same
    /// number of samples.
    #[error("key {key} has {found} samples, key 0 has {expected}")]
    SampleCountMismatch {
        /// Index (in frame order) of the offending key.
        key: usize,
        /// Samples of the first polyline key.
        expected: usize,
        /// Samples of this key.
        found: usize,
    },
    /// A segment of a key polyline has zero length, so it has no angle.
    #[error("segment {segment} of key {key} has zero length")]
    DegenerateSegment {
        /// Index (in frame order) of the key.
        key: usize,
        /// Index of the segment.
        segment: usize,
    },
    /// A sample or segment count is too small to describe a curve.
    #[error("{what} must be at least {min}, got {found}")]
    TooFewSamples {
        /// Which count.
        what: &'static str,
        /// Smallest valid value.
        min: usize,
        /// Value given.
        found: usize,
    },
    /// Building an animation curve failed.
    #[error(transparent)]
    Curve(#[from] ModelError),
}

/// A 2D cubic Bézier: one line of action in screen pixels (y down).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubicBez2 {
    /// Start point.
    pub p0: Vec2,
    /// First inner control point.
    pub p1: Vec2,
    /// Second inner control point.
    pub p2: Vec2,
    /// End point.
    pub p3: Vec2,
}

impl CubicBez2 {
    /// A curve from its four control points.
    pub fn new(p0: Vec2, p1: Vec2, p2: Vec2, p3: Vec2) -> Self {
        Self { p0, p1, p2, p3 }
    }

    /// A curve from an array of control points.
    pub fn from_points(p: [Vec2; 4]) -> Self {
        Self::new(p[0], p[1], p[2], p[3])
    }

    /// The control points, start first.
    pub fn points(&self) -> [Vec2; 4] {
        [self.p0, self.p1, self.p2, self.p3]
    }

    /// Whether every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.points().iter().all(|p| p.is_finite())
    }

    /// The point at parameter `t` (Bernstein form, same order as the
    /// surface kernel, so a surface at a key time gives this bit for bit).
    pub fn eval(&self, t: f32) -> Vec2 {
        let b = bernstein3(t);
        let mut c = self.p0 * b[0];
        c += self.p1 * b[1];
        c += self.p2 * b[2];
        c += self.p3 * b[3];
        c
    }

    /// The derivative `B′(t)` (pixels per unit parameter).
    pub fn deriv(&self, t: f32) -> Vec2 {
        let s = 1.0 - t;
        ((self.p1 - self.p0) * (s * s)
            + (self.p2 - self.p1) * (2.0 * s * t)
            + (self.p3 - self.p2) * (t * t))
            * 3.0
    }

    /// The curve as a polyline of `subdivisions` chords at uniform `t`.
    pub fn flatten(&self, subdivisions: usize) -> Vec<Vec2> {
        let n = subdivisions.max(1);
        (0..=n).map(|i| self.eval(i as f32 / n as f32)).collect()
    }

    /// Approximate arc length over `subdivisions` chords.
    pub fn length(&self, subdivisions: usize) -> f32 {
        self.flatten(subdivisions)
            .windows(2)
            .map(|w| w[0].distance(w[1]))
            .sum()
    }

    /// `count` points at equal arc-length spacing, both ends included,
    /// measured on `subdivisions` chords. Needs `count ≥ 2` and a curve of
    /// non-zero length.
    pub fn arc_length_points(
        &self,
        count: usize,
        subdivisions: usize,
    ) -> Result<Vec<Vec2>, LoaError> {
        if count < 2 {
            return Err(LoaError::TooFewSamples {
                what: "arc-length samples",
                min: 2,
                found: count,
            });
        }
        Ok(Stroke::from_points(&self.flatten(subdivisions))?.resample(count))
    }

    /// Fits the §2.3.1 cubic to points (a stroke's samples, or a projected
    /// bodyline for §2.6), with tangent weight `alpha` (see
    /// [`DEFAULT_ALPHA`]). Times are not needed: points are taken in order.
    pub fn fit(points: &[Vec2], alpha: f32) -> Result<Self, LoaError> {
        Self::fit_stroke(&Stroke::from_points(points)?, alpha)
    }

    /// Fits the §2.3.1 cubic to a stroke: `tᵢ` = normalised arc length,
    /// `Vᵢ` = unit tangent × stroke length. Solved in f64.
    pub fn fit_stroke(stroke: &Stroke, alpha: f32) -> Result<Self, LoaError> {
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(LoaError::BadAlpha(alpha));
        }
        let a = f64::from(alpha);
        let length = f64::from(stroke.length());
        let points = stroke.points();
        let tangents = stroke.tangents();
        // Normal equations: Σ b bᵀ + α b′ b′ᵀ, right side Σ b Q + α b′ V.
        let mut m = [[0.0f64; 4]; 4];
        let mut r = [DVec2::ZERO; 4];
        for ((t, q), v) in stroke.parameters().iter().zip(&points).zip(&tangents) {
            let t = f64::from(*t);
            let s = 1.0 - t;
            let b = [s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t];
            let db = [
                -3.0 * s * s,
                3.0 * s * s - 6.0 * t * s,
                6.0 * t * s - 3.0 * t * t,
                3.0 * t * t,
            ];
            let q = q.as_dvec2();
            let v = v.as_dvec2() * length;
            for k in 0..4 {
                for l in 0..4 {
                    m[k][l] += b[k] * b[l] + a * db[k] * db[l];
                }
                r[k] += q * b[k] + v * (a * db[k]);
            }
        }
        let p = solve4(m, r).ok_or(LoaError::Singular {
            points: points.len(),
            alpha,
        })?;
        let bez = Self::from_points(p.map(|p| p.as_vec2()));
        if bez.is_finite() {
            Ok(bez)
        } else {
            Err(LoaError::Singular {
                points: points.len(),
                alpha,
            })
        }
    }

    /// Largest distance between the curve at each point's normalised arc
    /// length and the point: how nearly a fit (or a §2.6 round trip)
    /// reproduces its input.
    pub fn max_deviation(&self, stroke: &Stroke) -> f32 {
        stroke
            .parameters()
            .iter()
            .zip(stroke.points())
            .map(|(&t, q)| self.eval(t).distance(q))
            .fold(0.0, f32::max)
    }
}

/// Solves `M X = R` (4×4, two right-hand columns) by Gaussian elimination
/// with partial pivoting; `None` when a pivot is negligible.
fn solve4(mut m: [[f64; 4]; 4], mut r: [DVec2; 4]) -> Option<[DVec2; 4]> {
    let scale = m
        .iter()
        .flatten()
        .fold(0.0f64, |s, x| s.max(x.abs()))
        .max(f64::MIN_POSITIVE);
    for col in 0..4 {
        let pivot = (col..4).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        let size = m[pivot][col].abs();
        if size <= 1e-12 * scale || size.is_nan() {
            return None;
        }
        m.swap(col, pivot);
        r.swap(col, pivot);
        for row in col + 1..4 {
            let f = m[row][col] / m[col][col];
            let pivot_row = m[col];
            for (v, p) in m[row].iter_mut().zip(pivot_row).skip(col) {
                *v -= f * p;
            }
            let rc = r[col];
            r[row] -= rc * f;
        }
    }
    let mut x = [DVec2::ZERO; 4];
    for row in (0..4).rev() {
        let mut acc = r[row];
        for k in row + 1..4 {
            acc -= x[k] * m[row][k];
        }
        x[row] = acc / m[row][row];
    }
    Some(x)
}

/// The shape of one key line of action: a cubic, or a polyline (a stroke
/// kept as drawn, or already resampled).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum KeyCurve {
    /// A cubic Bézier line of action.
    Bezier(CubicBez2),
    /// Screen points in order; fitted (§2.3.1) where a cubic is needed.
    Polyline(Vec<Vec2>),
}

impl KeyCurve {
    /// The curve as a cubic: itself, or the §2.3.1 fit of the polyline.
    pub fn to_bezier(&self, alpha: f32) -> Result<CubicBez2, LoaError> {
        match self {
            Self::Bezier(b) => Ok(*b),
            Self::Polyline(p) => CubicBez2::fit(p, alpha),
        }
    }

    /// Whether every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Self::Bezier(b) => b.is_finite(),
            Self::Polyline(p) => p.iter().all(|q| q.is_finite()),
        }
    }
}

/// A key line of action at a key frame (§4.1). All keys of an animation
/// are drawn from the same viewpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyLoa {
    /// The key frame (fractional frames allowed).
    pub frame: f32,
    /// The line of action at that frame.
    pub curve: KeyCurve,
    /// Drawn intermediate curves of the action surface between this key
    /// and the next (§4.3); derived automatically when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intermediate: Option<[CubicBez2; 2]>,
}

/// The key-LOA file the CLI reads (`docs/surface.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyLoaFile {
    /// The key lines of action, in any order.
    pub keys: Vec<KeyLoa>,
}

/// Checks a key set (at least two keys, finite, distinct frames) and
/// returns the keys in frame order.
pub fn sorted_keys(keys: &[KeyLoa]) -> Result<Vec<&KeyLoa>, LoaError> {
    if keys.len() < 2 {
        return Err(LoaError::TooFewKeys { found: keys.len() });
    }
    for (i, k) in keys.iter().enumerate() {
        let mids_finite = k
            .intermediate
            .is_none_or(|m| m.iter().all(CubicBez2::is_finite));
        if !(k.frame.is_finite() && k.curve.is_finite() && mids_finite) {
            return Err(LoaError::NonFinite {
                what: format!("key {i}"),
            });
        }
    }
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| keys[a].frame.total_cmp(&keys[b].frame));
    if let Some(w) = order
        .windows(2)
        .find(|w| keys[w[0]].frame == keys[w[1]].frame)
    {
        return Err(LoaError::SameFrame {
            frame: keys[w[0]].frame,
            first: w[0].min(w[1]),
            second: w[0].max(w[1]),
        });
    }
    Ok(order.into_iter().map(|i| &keys[i]).collect())
}

/// The line of action at one frame, as sampled points: what both
/// interpolation methods hand to posing (§2) and to the CLI.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameLoa {
    /// The frame.
    pub frame: f32,
    /// Whether the frame is a key frame (the curve is a key curve).
    pub key: bool,
    /// Points along the line of action, start first.
    pub points: Vec<Vec2>,
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn s_curve() -> CubicBez2 {
        CubicBez2::new(
            Vec2::new(100.0, 400.0),
            Vec2::new(300.0, 100.0),
            Vec2::new(400.0, 600.0),
            Vec2::new(650.0, 250.0),
        )
    }

    /// The §2.3.1 energy of `b` on `stroke`, written out independently.
    fn energy(b: &CubicBez2, stroke: &Stroke, alpha: f32) -> f64 {
        let tangents = stroke.tangents();
        stroke
            .parameters()
            .iter()
            .zip(stroke.points())
            .zip(tangents)
            .map(|((&t, q), v)| {
                let dp = (b.eval(t) - q).as_dvec2().length_squared();
                let dv = (b.deriv(t) - v * stroke.length())
                    .as_dvec2()
                    .length_squared();
                0.5 * (dp + f64::from(alpha) * dv)
            })
            .sum()
    }

    #[test]
    fn fit_minimises_the_energy() {
        // A noisy S stroke (fixed pseudo-random jitter).
        let mut state = 12345u32;
        let mut jitter = || {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        let pts: Vec<Vec2> = s_curve()
            .flatten(80)
            .into_iter()
            .map(|p| p + Vec2::new(jitter(), jitter()) * 6.0)
            .collect();
        let stroke = Stroke::from_points(&pts).expect("stroke");
        for alpha in [0.0, DEFAULT_ALPHA, 0.5] {
            let fit = CubicBez2::fit_stroke(&stroke, alpha).expect("fit");
            let e = energy(&fit, &stroke, alpha);
            for k in 0..8 {
                for delta in [-0.25f32, 0.25] {
                    let mut p = fit.points();
                    p[k / 2][k % 2] += delta;
                    let e2 = energy(&CubicBez2::from_points(p), &stroke, alpha);
                    assert!(
                        e2 > e,
                        "alpha {alpha}: moving coordinate {k} by {delta} lowers E {e} -> {e2}"
                    );
                }
            }
        }
    }

    #[test]
    fn fit_recovers_a_nearly_uniform_cubic() {
        // Evenly spaced control points: speed nearly constant, so normalised
        // arc length is nearly the Bézier parameter and the fit is close.
        let c = CubicBez2::new(
            Vec2::new(100.0, 400.0),
            Vec2::new(200.0, 330.0),
            Vec2::new(300.0, 330.0),
            Vec2::new(400.0, 400.0),
        );
        let pts = c.arc_length_points(60, 1024).expect("samples");
        let stroke = Stroke::from_points(&pts).expect("stroke");
        for alpha in [0.0, DEFAULT_ALPHA] {
            let fit = CubicBez2::fit_stroke(&stroke, alpha).expect("fit");
            let dev = fit.max_deviation(&stroke);
            assert!(dev < 2.0, "alpha {alpha}: deviation {dev} px");
            // Inner points trade off against the parameterisation; ends do not.
            assert!(
                fit.p0.distance(c.p0) < 2.0,
                "alpha {alpha}: start {}",
                fit.p0
            );
            assert!(fit.p3.distance(c.p3) < 2.0, "alpha {alpha}: end {}", fit.p3);
        }
    }

    #[test]
    fn fit_of_a_straight_line_is_straight_and_exact() {
        let pts: Vec<Vec2> = (0..10)
            .map(|i| Vec2::new(10.0 + 5.0 * i as f32, 20.0 - 2.0 * i as f32))
            .collect();
        let fit = CubicBez2::fit(&pts, DEFAULT_ALPHA).expect("fit");
        let stroke = Stroke::from_points(&pts).expect("stroke");
        assert!(fit.max_deviation(&stroke) < 1e-3, "line reproduced");
        // Even two points fit with the tangent term (rank 4).
        let two = CubicBez2::fit(&pts[..2], DEFAULT_ALPHA).expect("two points");
        assert!(
            two.eval(0.5).distance((pts[0] + pts[1]) * 0.5) < 1e-3,
            "midpoint"
        );
    }

    #[test]
    fn fit_errors_are_typed() {
        let pts = [Vec2::ZERO, Vec2::X, Vec2::new(2.0, 1.0)];
        assert!(
            matches!(CubicBez2::fit(&pts, 0.0), Err(LoaError::Singular { .. })),
            "three points, no tangent term: singular"
        );
        assert!(
            matches!(CubicBez2::fit(&pts[..1], 0.1), Err(LoaError::Stroke(_))),
            "one point"
        );
        assert!(
            matches!(CubicBez2::fit(&pts, -1.0), Err(LoaError::BadAlpha(_))),
            "negative alpha"
        );
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let c = s_curve();
        for i in 1..10 {
            let t = i as f32 / 10.0;
            let h = 1e-3;
            let fd = (c.eval(t + h) - c.eval(t - h)) / (2.0 * h);
            assert!(
                fd.distance(c.deriv(t)) < 0.5,
                "t {t}: {fd} vs {}",
                c.deriv(t)
            );
        }
    }

    #[test]
    fn arc_length_points_are_evenly_spaced() {
        let pts = s_curve().arc_length_points(33, 2048).expect("samples");
        let d: Vec<f32> = pts.windows(2).map(|w| w[0].distance(w[1])).collect();
        let (lo, hi) = d
            .iter()
            .fold((f32::MAX, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(hi - lo < 0.05 * hi, "chords {lo}..{hi}");
    }

    #[test]
    fn key_sets_are_checked() {
        let k = |frame| KeyLoa {
            frame,
            curve: KeyCurve::Bezier(s_curve()),
            intermediate: None,
        };
        assert!(
            matches!(
                sorted_keys(&[k(0.0)]),
                Err(LoaError::TooFewKeys { found: 1 })
            ),
            "one key"
        );
        assert!(
            matches!(
                sorted_keys(&[k(5.0), k(0.0), k(5.0)]),
                Err(LoaError::SameFrame {
                    first: 0,
                    second: 2,
                    ..
                })
            ),
            "same frame"
        );
        let keys = [k(9.0), k(1.0), k(4.0)];
        let sorted = sorted_keys(&keys).expect("valid");
        let frames: Vec<f32> = sorted.iter().map(|k| k.frame).collect();
        assert_eq!(frames, [1.0, 4.0, 9.0], "frame order");
        assert!(
            matches!(
                sorted_keys(&[k(0.0), k(f32::NAN)]),
                Err(LoaError::NonFinite { .. })
            ),
            "nan frame"
        );
    }
}
