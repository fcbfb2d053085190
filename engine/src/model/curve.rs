//! Animation curves: keys `(frame, value, in/out tangent)` with cubic
//! Hermite interpolation.
//!
//! Tangents are slopes in value per frame. On a span `[k0, k1]` of length
//! `h` frames the curve is the cubic Bézier with control points
//! `v0, v0 + h·out0/3, v1 − h·in1/3, v1`, i.e. the Hermite cubic with end
//! slopes `out0` and `in1`. Outside the keys the curve is constant (the
//! first or last value), so a clip holds its pose before and after.

use crate::model::error::ModelError;
use serde::{Deserialize, Serialize};

/// One key of a curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    /// Frame of the key (may be fractional, e.g. imported seconds × fps).
    pub frame: f32,
    /// Value at the key.
    pub value: f32,
    /// Slope (value per frame) arriving at the key.
    pub in_tangent: f32,
    /// Slope (value per frame) leaving the key.
    pub out_tangent: f32,
}

impl Key {
    /// A key with zero (flat) tangents.
    pub fn flat(frame: f32, value: f32) -> Self {
        Self {
            frame,
            value,
            in_tangent: 0.0,
            out_tangent: 0.0,
        }
    }
}

/// A curve: keys with strictly increasing, finite frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Key>", into = "Vec<Key>")]
pub struct Curve {
    keys: Vec<Key>,
}

impl TryFrom<Vec<Key>> for Curve {
    type Error = ModelError;
    fn try_from(keys: Vec<Key>) -> Result<Self, ModelError> {
        Self::new(keys)
    }
}

impl From<Curve> for Vec<Key> {
    fn from(c: Curve) -> Self {
        c.keys
    }
}

impl Curve {
    /// A curve from keys; they must be finite, non-empty, and strictly
    /// increasing in frame.
    pub fn new(keys: Vec<Key>) -> Result<Self, ModelError> {
        if keys.is_empty() {
            return Err(ModelError::InvalidKeys {
                reason: "a curve needs at least one key".into(),
            });
        }
        for (i, k) in keys.iter().enumerate() {
            let finite = k.frame.is_finite()
                && k.value.is_finite()
                && k.in_tangent.is_finite()
                && k.out_tangent.is_finite();
            if !finite {
                return Err(ModelError::NonFinite {
                    what: format!("curve key {i}"),
                });
            }
        }
        if let Some(i) = keys.windows(2).position(|w| w[1].frame <= w[0].frame) {
            return Err(ModelError::InvalidKeys {
                reason: format!(
                    "key {} at frame {} does not follow frame {}",
                    i + 1,
                    keys[i + 1].frame,
                    keys[i].frame
                ),
            });
        }
        Ok(Self { keys })
    }

    /// A curve holding one value everywhere.
    pub fn constant(value: f32) -> Self {
        Self {
            keys: vec![Key::flat(0.0, value)],
        }
    }

    /// Keys whose tangents make the curve piecewise linear through the
    /// points `(frame, value)` (glTF LINEAR, BVH frames).
    pub fn linear(points: &[(f32, f32)]) -> Result<Self, ModelError> {
        let slope = |i: usize| {
            let ((f0, v0), (f1, v1)) = (points[i], points[i + 1]);
            (v1 - v0) / (f1 - f0)
        };
        let n = points.len();
        let keys = (0..n)
            .map(|i| {
                let out = if i + 1 < n { slope(i) } else { 0.0 };
                let inn = if i > 0 { slope(i - 1) } else { out };
                let out = if i + 1 < n { out } else { inn };
                Key {
                    frame: points[i].0,
                    value: points[i].1,
                    in_tangent: inn,
                    out_tangent: out,
                }
            })
            .collect::<Vec<_>>();
        Self::new_sanitised(keys)
    }

    /// A smooth (C¹) curve through sampled points: tangents are the
    /// finite-difference slopes of the neighbours (one-sided at the ends).
    pub fn from_samples(points: &[(f32, f32)]) -> Result<Self, ModelError> {
        let n = points.len();
        let keys = (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                let slope = if a == b {
                    0.0
                } else {
                    (points[b].1 - points[a].1) / (points[b].0 - points[a].0)
                };
                Key {
                    frame: points[i].0,
                    value: points[i].1,
                    in_tangent: slope,
                    out_tangent: slope,
                }
            })
            .collect::<Vec<_>>();
        Self::new_sanitised(keys)
    }

    /// `new`, but first reports unsorted frames as such rather than as the
    /// non-finite slopes they produce.
    fn new_sanitised(keys: Vec<Key>) -> Result<Self, ModelError> {
        if keys
            .iter()
            .any(|k| !k.frame.is_finite() || !k.value.is_finite())
        {
            return Err(ModelError::NonFinite {
                what: "curve points".into(),
            });
        }
        if let Some(i) = keys.windows(2).position(|w| w[1].frame <= w[0].frame) {
            return Err(ModelError::InvalidKeys {
                reason: format!(
                    "point {} at frame {} does not follow frame {}",
                    i + 1,
                    keys[i + 1].frame,
                    keys[i].frame
                ),
            });
        }
        Self::new(keys)
    }

    /// The keys, in frame order.
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// First and last key frames.
    pub fn frame_range(&self) -> (f32, f32) {
        let first = self.keys.first().map_or(0.0, |k| k.frame);
        let last = self.keys.last().map_or(0.0, |k| k.frame);
        (first, last)
    }

    /// Inserts a key, replacing any key at the same frame; non-finite keys
    /// are refused.
    pub fn set_key(&mut self, key: Key) -> Result<(), ModelError> {
        let finite = key.frame.is_finite()
            && key.value.is_finite()
            && key.in_tangent.is_finite()
            && key.out_tangent.is_finite();
        if !finite {
            return Err(ModelError::NonFinite {
                what: "curve key".into(),
            });
        }
        match self
            .keys
            .binary_search_by(|k| k.frame.total_cmp(&key.frame))
        {
            Ok(i) => self.keys[i] = key,
            Err(i) => self.keys.insert(i, key),
        }
        Ok(())
    }

    /// The value at `frame` (constant outside the keys).
    pub fn eval(&self, frame: f32) -> f32 {
        let (Some(first), Some(last)) = (self.keys.first(), self.keys.last()) else {
            return 0.0;
        };
        if frame.is_nan() || frame <= first.frame {
            return first.value;
        }
        if frame >= last.frame {
            return last.value;
        }
        // First key strictly after `frame`; 1 ≤ hi < len here.
        let hi = self.keys.partition_point(|k| k.frame <= frame);
        let (k0, k1) = (&self.keys[hi - 1], &self.keys[hi]);
        hermite(k0, k1, frame)
    }

    /// The slope (value per frame) at `frame`: the key's out-tangent at a
    /// key, the cubic's derivative between keys, 0 outside the keys (where
    /// the curve is constant). Exporters use it to split a span exactly.
    pub fn slope(&self, frame: f32) -> f32 {
        let (Some(first), Some(last)) = (self.keys.first(), self.keys.last()) else {
            return 0.0;
        };
        if frame.is_nan() || frame < first.frame || frame > last.frame {
            return 0.0;
        }
        let hi = self.keys.partition_point(|k| k.frame <= frame);
        let k0 = &self.keys[hi - 1];
        match self.keys.get(hi) {
            _ if k0.frame == frame => k0.out_tangent,
            Some(k1) => hermite_slope(k0, k1, frame),
            None => k0.out_tangent,
        }
    }
}

/// The derivative (value per frame) of one span's Hermite cubic at `frame`.
fn hermite_slope(k0: &Key, k1: &Key, frame: f32) -> f32 {
    let h = k1.frame - k0.frame;
    let s = (frame - k0.frame) / h;
    let s2 = s * s;
    let d00 = 6.0 * s2 - 6.0 * s;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = -6.0 * s2 + 6.0 * s;
    let d11 = 3.0 * s2 - 2.0 * s;
    (d00 * k0.value + d01 * k1.value) / h + d10 * k0.out_tangent + d11 * k1.in_tangent
}

/// The Hermite cubic of one span at `frame` (`k0.frame ≤ frame ≤ k1.frame`).
pub fn hermite(k0: &Key, k1: &Key, frame: f32) -> f32 {
    let h = k1.frame - k0.frame;
    let s = (frame - k0.frame) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    h00 * k0.value + h10 * h * k0.out_tangent + h01 * k1.value + h11 * h * k1.in_tangent
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn linear_is_exact_and_clamped() {
        let c = Curve::linear(&[(0.0, 1.0), (10.0, 3.0), (20.0, -1.0)]).expect("valid");
        for (f, v) in [
            (-5.0, 1.0),
            (0.0, 1.0),
            (5.0, 2.0),
            (10.0, 3.0),
            (15.0, 1.0),
            (25.0, -1.0),
        ] {
            assert!((c.eval(f) - v).abs() < 1e-6, "at {f}: {} != {v}", c.eval(f));
        }
    }

    /// One span, frames 2..8, values 1..4, slopes 0.5 out and −1 in.
    fn span() -> [Key; 2] {
        let key = |frame, value, in_tangent, out_tangent| Key {
            frame,
            value,
            in_tangent,
            out_tangent,
        };
        [key(2.0, 1.0, 0.0, 0.5), key(8.0, 4.0, -1.0, 0.0)]
    }

    #[test]
    fn bezier_form_matches_hermite() {
        let [k0, k1] = span();
        let c = Curve::new(vec![k0, k1]).expect("valid");
        let (p0, p1, p2, p3) = (1.0, 1.0 + 6.0 * 0.5 / 3.0, 4.0 + 6.0 / 3.0, 4.0);
        for i in 0..=10 {
            let s = i as f32 / 10.0;
            let u = 1.0 - s;
            let bez = u * u * u * p0 + 3.0 * u * u * s * p1 + 3.0 * u * s * s * p2 + s * s * s * p3;
            let f = 2.0 + 6.0 * s;
            assert!((c.eval(f) - bez).abs() < 1e-5, "at {f}");
        }
    }

    #[test]
    fn slope_splits_a_span_exactly() {
        let [k0, k1] = span();
        let c = Curve::new(vec![k0, k1]).expect("valid");
        let d = 1e-2;
        let numeric = (c.eval(5.0 + d) - c.eval(5.0 - d)) / (2.0 * d);
        assert!((c.slope(5.0) - numeric).abs() < 1e-3, "derivative");
        assert_eq!(c.slope(2.0), 0.5, "out-tangent at a key");
        assert_eq!(c.slope(9.0), 0.0, "flat past the keys");
        // A key inserted with the curve's value and slope changes nothing.
        let mid = Key {
            frame: 5.0,
            value: c.eval(5.0),
            in_tangent: c.slope(5.0),
            out_tangent: c.slope(5.0),
        };
        let split = Curve::new(vec![k0, mid, k1]).expect("valid");
        for i in 0..=60 {
            let f = 2.0 + i as f32 / 10.0;
            assert!((split.eval(f) - c.eval(f)).abs() < 1e-5, "at {f}");
        }
    }

    #[test]
    fn samples_and_validation() {
        let pts: Vec<(f32, f32)> = (0..20)
            .map(|i| (i as f32, (i as f32 * 0.3).sin()))
            .collect();
        let c = Curve::from_samples(&pts).expect("valid");
        for &(f, v) in &pts {
            assert!((c.eval(f) - v).abs() < 1e-6, "interpolates samples");
        }
        assert!(Curve::new(vec![]).is_err(), "empty");
        assert!(
            Curve::linear(&[(1.0, 0.0), (1.0, 2.0)]).is_err(),
            "repeated frame"
        );
        assert!(Curve::new(vec![Key::flat(f32::NAN, 0.0)]).is_err(), "nan");
        let mut c = Curve::constant(1.0);
        c.set_key(Key::flat(5.0, 2.0)).expect("finite");
        c.set_key(Key::flat(5.0, 3.0)).expect("finite");
        assert_eq!(c.keys().len(), 2, "replaced, not added");
        assert_eq!(c.eval(10.0), 3.0, "last value held");
    }
}
