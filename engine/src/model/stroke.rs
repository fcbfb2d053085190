//! Strokes: screen-space polylines drawn by the user.
//!
//! Every tool parameterises strokes by normalised arc length, so a stroke
//! is validated once (finite samples, non-zero length) and keeps its
//! cumulative lengths.

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// One captured sample of a stroke.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrokeSample {
    /// Screen x in pixels (origin top-left).
    pub x: f32,
    /// Screen y in pixels (y down).
    pub y: f32,
    /// Capture time in seconds.
    pub t: f32,
    /// The frame that was playing, for record-mode strokes (§5.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<i32>,
}

impl StrokeSample {
    /// The sample's screen position.
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
}

/// Why samples do not make a usable stroke.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StrokeError {
    /// No samples at all.
    #[error("the stroke has no samples")]
    Empty,
    /// A single sample has no direction or length.
    #[error("the stroke has a single sample")]
    OneSample,
    /// A sample has a NaN or infinite coordinate or time.
    #[error("stroke sample {index} is not finite")]
    NonFinite {
        /// Index of the bad sample.
        index: usize,
    },
    /// Time goes backwards, which breaks drawing-rhythm timing (§5.2).
    #[error("stroke sample {index} is earlier than the one before")]
    TimeDecreasing {
        /// Index of the sample whose time decreases.
        index: usize,
    },
    /// All samples are at the same point.
    #[error("the stroke has zero length")]
    ZeroLength,
}

/// A validated stroke with its cumulative arc length.
#[derive(Clone, Debug, PartialEq)]
pub struct Stroke {
    samples: Vec<StrokeSample>,
    cumulative: Vec<f32>,
}

impl Stroke {
    /// Validates samples: at least two, all finite, time non-decreasing,
    /// non-zero total length.
    pub fn new(samples: Vec<StrokeSample>) -> Result<Self, StrokeError> {
        let mut stroke = Self {
            samples,
            cumulative: Vec::new(),
        };
        stroke.measure()?;
        Ok(stroke)
    }

    /// Replaces the samples with `samples`, validated as by [`Stroke::new`],
    /// reusing this stroke's storage: a host redrawing a stroke on every
    /// pen move allocates nothing once the storage is large enough. On an
    /// error the stroke is left empty and must be refilled before use.
    pub fn refill(&mut self, samples: &[StrokeSample]) -> Result<(), StrokeError> {
        self.samples.clear();
        self.samples.extend_from_slice(samples);
        let checked = self.measure();
        if checked.is_err() {
            self.samples.clear();
            self.cumulative.clear();
        }
        checked
    }

    /// Checks the samples and fills the cumulative lengths.
    fn measure(&mut self) -> Result<(), StrokeError> {
        let samples = &self.samples;
        match samples.len() {
            0 => return Err(StrokeError::Empty),
            1 => return Err(StrokeError::OneSample),
            _ => {}
        }
        if let Some(index) = samples
            .iter()
            .position(|s| !(s.x.is_finite() && s.y.is_finite() && s.t.is_finite()))
        {
            return Err(StrokeError::NonFinite { index });
        }
        if let Some(i) = samples.windows(2).position(|w| w[1].t < w[0].t) {
            return Err(StrokeError::TimeDecreasing { index: i + 1 });
        }
        self.cumulative.clear();
        let mut total = 0.0f32;
        self.cumulative.push(0.0);
        for w in samples.windows(2) {
            total += w[0].pos().distance(w[1].pos());
            self.cumulative.push(total);
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(StrokeError::ZeroLength);
        }
        Ok(())
    }

    /// A stroke from screen points, with times 0, 1, 2… seconds (for tests
    /// and generated strokes).
    pub fn from_points(points: &[Vec2]) -> Result<Self, StrokeError> {
        Self::new(
            points
                .iter()
                .enumerate()
                .map(|(i, p)| StrokeSample {
                    x: p.x,
                    y: p.y,
                    t: i as f32,
                    frame: None,
                })
                .collect(),
        )
    }

    /// The samples.
    pub fn samples(&self) -> &[StrokeSample] {
        &self.samples
    }

    /// Number of samples (at least 2).
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Always false: a stroke has at least two samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Screen positions of the samples.
    pub fn points(&self) -> Vec<Vec2> {
        self.samples.iter().map(StrokeSample::pos).collect()
    }

    /// Total length in pixels (> 0).
    pub fn length(&self) -> f32 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// Arc length from the start to each sample.
    pub fn cumulative_lengths(&self) -> &[f32] {
        &self.cumulative
    }

    /// Normalised arc length (0 at the start, 1 at the end) of each sample.
    pub fn parameters(&self) -> Vec<f32> {
        let total = self.length();
        self.cumulative.iter().map(|&c| c / total).collect()
    }

    /// The point at normalised arc length `u` (clamped to [0, 1]), linear
    /// between samples.
    pub fn point_at(&self, u: f32) -> Vec2 {
        let target = u.clamp(0.0, 1.0) * self.length();
        let n = self.samples.len();
        // First sample whose cumulative length reaches the target.
        let hi = self
            .cumulative
            .partition_point(|&c| c < target)
            .clamp(1, n - 1);
        let (c0, c1) = (self.cumulative[hi - 1], self.cumulative[hi]);
        let (p0, p1) = (self.samples[hi - 1].pos(), self.samples[hi].pos());
        if c1 > c0 {
            p0.lerp(p1, ((target - c0) / (c1 - c0)).clamp(0.0, 1.0))
        } else {
            p1
        }
    }

    /// `n` points at equal arc-length spacing, both ends included (`n = 1`
    /// gives the start).
    pub fn resample(&self, n: usize) -> Vec<Vec2> {
        match n {
            0 => Vec::new(),
            1 => vec![self.samples[0].pos()],
            _ => (0..n)
                .map(|i| self.point_at(i as f32 / (n - 1) as f32))
                .collect(),
        }
    }

    /// Unit tangent at each sample: the direction between its nearest
    /// distinct neighbours (one-sided at the ends), so repeated samples do
    /// not give zero tangents.
    pub fn tangents(&self) -> Vec<Vec2> {
        let pts = self.points();
        let n = pts.len();
        (0..n)
            .map(|i| {
                let before = pts[..i].iter().rev().find(|p| **p != pts[i]).copied();
                let after = pts[i + 1..].iter().find(|p| **p != pts[i]).copied();
                let d = match (before, after) {
                    (Some(b), Some(a)) => a - b,
                    (None, Some(a)) => a - pts[i],
                    (Some(b), None) => pts[i] - b,
                    (None, None) => Vec2::ZERO,
                };
                d.normalize_or_zero()
            })
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn s(x: f32, y: f32, t: f32) -> StrokeSample {
        StrokeSample {
            x,
            y,
            t,
            frame: None,
        }
    }

    #[test]
    fn errors() {
        assert_eq!(Stroke::new(vec![]), Err(StrokeError::Empty), "empty");
        assert_eq!(
            Stroke::new(vec![s(0.0, 0.0, 0.0)]),
            Err(StrokeError::OneSample),
            "one"
        );
        assert_eq!(
            Stroke::new(vec![s(0.0, 0.0, 0.0), s(f32::NAN, 0.0, 1.0)]),
            Err(StrokeError::NonFinite { index: 1 }),
            "nan"
        );
        assert_eq!(
            Stroke::new(vec![s(0.0, 0.0, 0.0), s(0.0, f32::INFINITY, 1.0)]),
            Err(StrokeError::NonFinite { index: 1 }),
            "inf"
        );
        assert_eq!(
            Stroke::new(vec![s(1.0, 1.0, 0.0), s(1.0, 1.0, 1.0)]),
            Err(StrokeError::ZeroLength),
            "zero length"
        );
        assert_eq!(
            Stroke::new(vec![s(0.0, 0.0, 1.0), s(1.0, 1.0, 0.5)]),
            Err(StrokeError::TimeDecreasing { index: 1 }),
            "time"
        );
    }

    #[test]
    fn arc_length_and_resampling() {
        // An L: 3 px right then 1 px down, with a repeated sample.
        let pts = [
            Vec2::ZERO,
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 1.0),
        ];
        let st = Stroke::from_points(&pts).expect("valid");
        assert_eq!(st.length(), 4.0, "length");
        assert_eq!(st.parameters(), vec![0.0, 0.75, 0.75, 1.0], "parameters");
        assert!(
            st.point_at(0.5).abs_diff_eq(Vec2::new(2.0, 0.0), 1e-6),
            "midpoint"
        );
        assert!(
            st.point_at(0.875).abs_diff_eq(Vec2::new(3.0, 0.5), 1e-6),
            "second leg"
        );
        let r = st.resample(5);
        let want = [
            Vec2::ZERO,
            Vec2::X,
            Vec2::new(2.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 1.0),
        ];
        for (a, b) in r.iter().zip(want) {
            assert!(a.abs_diff_eq(b, 1e-6), "{a} != {b}");
        }
        let t = st.tangents();
        assert!(
            t.iter().all(|v| (v.length() - 1.0).abs() < 1e-6),
            "unit tangents"
        );
        assert!(t[0].abs_diff_eq(Vec2::X, 1e-6), "start tangent");
        assert!(t[3].abs_diff_eq(Vec2::Y, 1e-6), "end tangent");
    }
}
