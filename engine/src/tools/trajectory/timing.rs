//! Which stroke point each frame of the edit interval gets (report §5.2).
//!
//! - **Uniform**: frame `k` of `n` gets the point at normalised arc length
//!   `k / (n − 1)`: constant speed along the stroke.
//! - **Drawing rhythm**: frame `k` gets the point the pen had reached at the
//!   time fraction `k / (n − 1)` of the drawing. The mapping from uniform
//!   to rhythmic arc length is [`RhythmMap`] (the report's figure 20): it
//!   rises fast where the stroke was drawn fast and slowly where it was
//!   drawn slowly, so a fast-drawn stretch becomes a fast motion.
//! - **Record mode**: every sample carries the frame that was playing while
//!   it was captured; each frame takes its first sample, and frames with no
//!   sample (capture latency) are filled by linear interpolation between
//!   the nearest recorded frames. The edit interval is the recorded frames.

use super::error::TrajectoryError;
use crate::model::stroke::Stroke;
use glam::Vec2;

/// How stroke points are spread over the frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Timing {
    /// Equal arc length per frame.
    Uniform,
    /// Arc length follows the stroke's timestamps.
    Rhythm,
    /// Samples carry their frames.
    Record,
}

/// Normalised arc-length parameter of frame `k` of `n` at equal spacing,
/// both ends included (`n = 1` gives the start).
fn uniform_parameter(k: usize, n: usize) -> f32 {
    if n > 1 {
        k as f32 / (n - 1) as f32
    } else {
        0.0
    }
}

/// The rhythm function of a stroke: normalised time → normalised arc
/// length, piecewise linear through the samples (monotone, 0 → 0, 1 → 1).
/// Read from the stroke itself, so building one allocates nothing.
#[derive(Clone, Copy, Debug)]
pub struct RhythmMap<'s> {
    stroke: &'s Stroke,
    t0: f32,
    span: f32,
}

impl<'s> RhythmMap<'s> {
    /// The map of a stroke; fails when no time passes during the stroke.
    pub fn new(stroke: &'s Stroke) -> Result<Self, TrajectoryError> {
        let s = stroke.samples();
        let (t0, t1) = (s[0].t, s[s.len() - 1].t);
        let span = t1 - t0;
        if span <= 0.0 || span.is_nan() {
            return Err(TrajectoryError::StrokeWithoutDuration);
        }
        Ok(Self { stroke, t0, span })
    }

    fn time(&self, i: usize) -> f32 {
        (self.stroke.samples()[i].t - self.t0) / self.span
    }

    fn length(&self, i: usize) -> f32 {
        self.stroke.cumulative_lengths()[i] / self.stroke.length()
    }

    /// Normalised arc length reached at normalised time `u` (clamped).
    /// Where several samples share a time, the last one is used.
    pub fn eval(&self, u: f32) -> f32 {
        let u = u.clamp(0.0, 1.0);
        let samples = self.stroke.samples();
        let n = samples.len();
        let hi = samples
            .partition_point(|s| (s.t - self.t0) / self.span <= u)
            .clamp(1, n - 1);
        let (t0, t1) = (self.time(hi - 1), self.time(hi));
        let (l0, l1) = (self.length(hi - 1), self.length(hi));
        if t1 > t0 {
            l0 + (l1 - l0) * ((u - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            l1
        }
    }

    /// `(time, arc length)` at each sample, for plotting (figure 20).
    pub fn points(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        (0..self.stroke.len()).map(|i| (self.time(i), self.length(i)))
    }
}

/// The stroke point of each of `n` frames for uniform or rhythm timing.
pub fn frame_points(
    stroke: &Stroke,
    timing: Timing,
    n: usize,
) -> Result<Vec<Vec2>, TrajectoryError> {
    let mut out = Vec::with_capacity(n);
    frame_points_into(stroke, timing, n, &mut out)?;
    Ok(out)
}

/// [`frame_points`] into `out` (cleared first), reusing its storage; in
/// record mode `n` is ignored and the recorded frames' points are written.
pub fn frame_points_into(
    stroke: &Stroke,
    timing: Timing,
    n: usize,
    out: &mut Vec<Vec2>,
) -> Result<(), TrajectoryError> {
    out.clear();
    match timing {
        Timing::Uniform => {
            out.extend((0..n).map(|k| stroke.point_at(uniform_parameter(k, n))));
        }
        Timing::Rhythm => {
            let map = RhythmMap::new(stroke)?;
            out.extend((0..n).map(|k| stroke.point_at(map.eval(uniform_parameter(k, n)))));
        }
        Timing::Record => {
            record_points_into(stroke, out)?;
        }
    }
    Ok(())
}

/// Record mode: the first recorded frame and one point per frame from it
/// to the last recorded frame (gaps interpolated).
pub fn record_points(stroke: &Stroke) -> Result<(i32, Vec<Vec2>), TrajectoryError> {
    let mut points = Vec::new();
    let first = record_points_into(stroke, &mut points)?;
    Ok((first, points))
}

/// [`record_points`] into `points` (cleared first); returns the first
/// recorded frame. Each frame takes its first sample; one pass, no
/// storage of its own.
pub fn record_points_into(stroke: &Stroke, points: &mut Vec<Vec2>) -> Result<i32, TrajectoryError> {
    points.clear();
    let mut first = None;
    let mut last: Option<(i32, Vec2)> = None;
    for (index, s) in stroke.samples().iter().enumerate() {
        let f = s
            .frame
            .ok_or(TrajectoryError::RecordFrameMissing { index })?;
        match last {
            Some((lf, _)) if f < lf => {
                return Err(TrajectoryError::RecordFramesDecreasing { index })
            }
            Some((lf, _)) if f == lf => continue,
            Some((lf, lp)) => {
                for g in lf..f {
                    points.push(lp.lerp(s.pos(), (g - lf) as f32 / (f - lf) as f32));
                }
            }
            None => first = Some(f),
        }
        last = Some((f, s.pos()));
    }
    if let Some((_, p)) = last {
        points.push(p);
    }
    first.ok_or(TrajectoryError::RecordFrameMissing { index: 0 })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::model::stroke::StrokeSample;

    fn sample(x: f32, t: f32, frame: Option<i32>) -> StrokeSample {
        StrokeSample {
            x,
            y: 0.0,
            t,
            frame,
        }
    }

    #[test]
    fn rhythm_follows_the_timestamps() {
        // 10 px in the first second, 90 px in the next: fast second half.
        let st = Stroke::new(vec![
            sample(0.0, 0.0, None),
            sample(10.0, 1.0, None),
            sample(100.0, 2.0, None),
        ])
        .expect("valid");
        let map = RhythmMap::new(&st).expect("has duration");
        assert!((map.eval(0.5) - 0.1).abs() < 1e-6, "{}", map.eval(0.5));
        assert!((map.eval(0.75) - 0.55).abs() < 1e-6, "{}", map.eval(0.75));
        let pts = frame_points(&st, Timing::Rhythm, 5).expect("ok");
        for (p, want) in pts.iter().zip([0.0, 5.0, 10.0, 55.0, 100.0]) {
            assert!(
                (p.x - want).abs() < 1e-4,
                "rhythmic spacing: {} vs {want}",
                p.x
            );
        }
        let uni = frame_points(&st, Timing::Uniform, 5).expect("ok");
        assert!((uni[1].x - 25.0).abs() < 1e-5, "uniform spacing");
        let still = Stroke::new(vec![sample(0.0, 1.0, None), sample(5.0, 1.0, None)]).expect("ok");
        assert!(
            matches!(
                RhythmMap::new(&still),
                Err(TrajectoryError::StrokeWithoutDuration)
            ),
            "no duration"
        );
    }

    #[test]
    fn record_mode_fills_gaps() {
        let st = Stroke::new(vec![
            sample(0.0, 0.0, Some(10)),
            sample(1.0, 0.01, Some(10)),
            sample(4.0, 0.1, Some(11)),
            sample(16.0, 0.3, Some(14)),
        ])
        .expect("valid");
        let (first, pts) = record_points(&st).expect("ok");
        assert_eq!(first, 10, "first recorded frame");
        assert_eq!(pts.len(), 5, "frames 10..=14");
        for (p, want) in pts.iter().zip([0.0, 4.0, 8.0, 12.0, 16.0]) {
            assert!(
                (p.x - want).abs() < 1e-5,
                "first sample per frame, gaps lerped: {} vs {want}",
                p.x
            );
        }
        let no_frame =
            Stroke::new(vec![sample(0.0, 0.0, Some(1)), sample(1.0, 1.0, None)]).expect("ok");
        assert!(
            matches!(
                record_points(&no_frame),
                Err(TrajectoryError::RecordFrameMissing { index: 1 })
            ),
            "missing frame"
        );
        let back =
            Stroke::new(vec![sample(0.0, 0.0, Some(3)), sample(1.0, 1.0, Some(2))]).expect("ok");
        assert!(
            matches!(
                record_points(&back),
                Err(TrajectoryError::RecordFramesDecreasing { index: 1 })
            ),
            "decreasing"
        );
    }
}
