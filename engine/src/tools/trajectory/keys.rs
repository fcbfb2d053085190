//! From per-frame constraints to animation keys (report §5.4).
//!
//! Kernel 1 gives one new parent-local position per frame (the
//! *constraints*); one key per frame would make later editing impossible,
//! so the three translation curves of the controller are rebuilt with few
//! keys, all three sharing one key set:
//!
//! - **RDP** (Ramer–Douglas–Peucker over the three curves at once): the
//!   distance of frame `k` to a span `[a, b]` is `‖c_k − lerp(c_a, c_b)‖`,
//!   the 3-D distance at the same frame (a vertical distance: frames and
//!   metres do not mix). The tolerance is a percentage `p` of
//!   `D = max_k ‖c_k − lerp(c_first, c_last)‖`, the largest deviation of
//!   the ends-only approximation: a span is split at its farthest frame
//!   while that distance is **greater than** `ε = p/100 · D`. So `p = 100`
//!   keeps only the two ends, and `p = 0` keeps every frame (by
//!   definition, even frames lying exactly on a line). The key sets are
//!   nested as `p` grows (each split decision only depends on `ε`), so the
//!   key count never increases with `p`.
//! - **Keep existing keys**: the keys already set stay at their frames;
//!   those inside the interval take the constraint value; per span, the
//!   cubic Bézier with fixed ends `P0, P3` has its inner points `P1, P2`
//!   fitted by least squares to the constraints inside the span (and to
//!   the old curve at the span's frames outside the interval), and the
//!   tangents are `T0 = 3(P1 − P0)`, `T1 = 3(P3 − P2)` (divided by the span
//!   length for slopes per frame).
//! - **Key addition** (with keep-keys): while a span's largest error is
//!   above `ε`, a key is added at its worst frame and both halves refitted.
//!
//! RDP keys also get fitted tangents, so the curve passes near the
//! constraints between keys. Every fit is lightly regularised (`λ = 1e-3`)
//! towards default tangents (the constraints' finite differences, or the
//! old curve's slope), which decides spans with fewer than two inner frames.
//!
//! Outside the edit the animation is kept: in RDP mode, guard keys at
//! `f₀ − 1` and `f₁ + 1` (when inside the clip) hold the old value and
//! slope, so every span outside `[f₀ − 1, f₁ + 1]` is the old curve exactly;
//! in keep-keys mode the spans that do not reach the interval are
//! untouched.

use crate::model::curve::{Curve, Key};
use crate::model::error::ModelError;
use glam::Vec3;

/// Weight pulling fitted Bézier inner points towards the default tangents.
pub const FIT_REGULARISATION: f32 = 1e-3;

/// Frames closer than this are the same key frame.
const SAME_FRAME: f32 = 1e-4;

/// One translation channel before the edit.
#[derive(Clone, Copy, Debug)]
pub enum OldChannel<'a> {
    /// An animation curve.
    Curve(&'a Curve),
    /// A constant (the rest value, or 0 for a new layer's offsets).
    Constant(f32),
}

impl OldChannel<'_> {
    /// Value at `frame`.
    pub fn eval(&self, frame: f32) -> f32 {
        match self {
            Self::Curve(c) => c.eval(frame),
            Self::Constant(v) => *v,
        }
    }

    /// `(in, out)` slopes at `frame`: the key's own tangents when the curve
    /// has a key there, else the curve's derivative on both sides.
    pub fn tangents(&self, frame: f32) -> (f32, f32) {
        let Self::Curve(c) = self else {
            return (0.0, 0.0);
        };
        if let Some(k) = c
            .keys()
            .iter()
            .find(|k| (k.frame - frame).abs() < SAME_FRAME)
        {
            return (k.in_tangent, k.out_tangent);
        }
        let s = slope(c, frame);
        (s, s)
    }

    fn key_frames(&self) -> Vec<f32> {
        match self {
            Self::Curve(c) => c.keys().iter().map(|k| k.frame).collect(),
            Self::Constant(_) => Vec::new(),
        }
    }
}

/// Derivative (value per frame) of a curve at `frame`; 0 outside its keys.
pub fn slope(c: &Curve, frame: f32) -> f32 {
    let keys = c.keys();
    let (Some(first), Some(last)) = (keys.first(), keys.last()) else {
        return 0.0;
    };
    if !(frame > first.frame && frame < last.frame) {
        return 0.0;
    }
    let hi = keys.partition_point(|k| k.frame <= frame);
    let (k0, k1) = (&keys[hi - 1], &keys[hi]);
    let h = k1.frame - k0.frame;
    let s = (frame - k0.frame) / h;
    let d00 = 6.0 * s * s - 6.0 * s;
    let d10 = 3.0 * s * s - 4.0 * s + 1.0;
    let d11 = 3.0 * s * s - 2.0 * s;
    (d00 * (k0.value - k1.value)) / h + d10 * k0.out_tangent + d11 * k1.in_tangent
}

/// How keys are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyMode {
    /// Ramer–Douglas–Peucker over the constraints.
    Rdp,
    /// Keep the existing key frames; `add` allows key addition.
    KeepKeys {
        /// Add keys where a span's error stays above the tolerance.
        add: bool,
    },
}

/// `D`: the largest distance of the constraints to the straight line
/// between the first and the last (the ends-only approximation).
pub fn chord_deviation(values: &[Vec3]) -> f32 {
    match values {
        [] | [_] => 0.0,
        [a, .., b] => {
            let n = values.len() - 1;
            values
                .iter()
                .enumerate()
                .map(|(k, v)| v.distance(a.lerp(*b, k as f32 / n as f32)))
                .fold(0.0, f32::max)
        }
    }
}

/// `ε = percent/100 · D` (see the module docs).
pub fn tolerance_distance(values: &[Vec3], percent: f32) -> f32 {
    percent / 100.0 * chord_deviation(values)
}

/// Indices of the frames RDP keeps at `percent` tolerance, sorted; every
/// index at 0 %, the two ends at 100 %.
pub fn rdp_indices(values: &[Vec3], percent: f32) -> Vec<usize> {
    let n = values.len();
    if n <= 2 || percent <= 0.0 {
        return (0..n).collect();
    }
    let eps = tolerance_distance(values, percent);
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (va, vb) = (values[a], values[b]);
        let (far, dist) = (a + 1..b)
            .map(|k| {
                let s = (k - a) as f32 / (b - a) as f32;
                (k, values[k].distance(va.lerp(vb, s)))
            })
            .fold((a, -1.0f32), |m, x| if x.1 > m.1 { x } else { m });
        if dist > eps {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    (0..n).filter(|&k| keep[k]).collect()
}

/// The inner Bézier points of the span `[a, b]` (ends `va`, `vb`) fitted
/// by least squares to `samples` `(frame, value)`, regularised towards the
/// default slopes `ma` (leaving `a`) and `mb` (arriving at `b`). Returns the
/// slopes per frame `(out at a, in at b)` = `(3(P1 − P0)/h, 3(P3 − P2)/h)`.
pub fn fit_span(
    (a, va, ma): (f32, Vec3, Vec3),
    (b, vb, mb): (f32, Vec3, Vec3),
    samples: &[(f32, Vec3)],
) -> (Vec3, Vec3) {
    let h = b - a;
    let lambda = FIT_REGULARISATION;
    let d1 = va + ma * (h / 3.0);
    let d2 = vb - mb * (h / 3.0);
    let (mut a11, mut a12, mut a22) = (lambda, 0.0f32, lambda);
    let (mut r1, mut r2) = (d1 * lambda, d2 * lambda);
    for &(f, v) in samples {
        let u = (f - a) / h;
        let w = 1.0 - u;
        let (b0, b1, b2, b3) = (w * w * w, 3.0 * u * w * w, 3.0 * u * u * w, u * u * u);
        let r = v - va * b0 - vb * b3;
        a11 += b1 * b1;
        a12 += b1 * b2;
        a22 += b2 * b2;
        r1 += r * b1;
        r2 += r * b2;
    }
    let det = a11 * a22 - a12 * a12;
    let p1 = (r1 * a22 - r2 * a12) / det;
    let p2 = (r2 * a11 - r1 * a12) / det;
    ((p1 - va) * (3.0 / h), (vb - p2) * (3.0 / h))
}

/// A key of the rebuilt curves, all three channels at once.
#[derive(Clone, Copy, Debug)]
struct Key3 {
    frame: f32,
    value: Vec3,
    in_t: Vec3,
    out_t: Vec3,
    /// Set by the edit (value from the constraints), not kept from before.
    edited: bool,
}

/// The rebuilt translation curves of one controller.
#[derive(Clone, Debug, PartialEq)]
pub struct RebuiltCurves {
    /// x, y, z curves.
    pub curves: [Curve; 3],
    /// Key frames inside the edit interval, sorted.
    pub interval_keys: Vec<f32>,
    /// Largest distance between the curves and the constraints over the
    /// interval's frames.
    pub max_error: f32,
    /// `ε` of the tolerance, in the curves' units.
    pub tolerance: f32,
}

/// What the rebuilt curves must follow over `first..first + targets.len()`.
struct Signal<'a> {
    old: [OldChannel<'a>; 3],
    first: i32,
    /// Values the new curves should take at the interval's frames.
    targets: Vec<Vec3>,
}

impl Signal<'_> {
    fn last(&self) -> i32 {
        self.first + self.targets.len() as i32 - 1
    }

    fn old_at(&self, f: f32) -> Vec3 {
        Vec3::new(
            self.old[0].eval(f),
            self.old[1].eval(f),
            self.old[2].eval(f),
        )
    }

    fn old_tangents(&self, f: f32) -> (Vec3, Vec3) {
        let t = self.old.map(|c| c.tangents(f));
        (
            Vec3::new(t[0].0, t[1].0, t[2].0),
            Vec3::new(t[0].1, t[1].1, t[2].1),
        )
    }

    fn inside(&self, f: f32) -> bool {
        f >= self.first as f32 && f <= self.last() as f32
    }

    /// Target inside the interval (linear between frames), old outside.
    fn at(&self, f: f32) -> Vec3 {
        if !self.inside(f) {
            return self.old_at(f);
        }
        let x = f - self.first as f32;
        let k = (x.floor() as usize).min(self.targets.len() - 1);
        let next = (k + 1).min(self.targets.len() - 1);
        let delta_k = self.targets[k] - self.old_at(self.first as f32 + k as f32);
        let delta_n = self.targets[next] - self.old_at(self.first as f32 + next as f32);
        self.old_at(f) + delta_k.lerp(delta_n, x - k as f32)
    }

    /// Finite-difference slope of the targets at interval frame index `k`.
    fn target_slope(&self, k: usize) -> Vec3 {
        let n = self.targets.len();
        if n < 2 {
            return Vec3::ZERO;
        }
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (self.targets[b] - self.targets[a]) / (b - a) as f32
    }

    fn edited_key(&self, frame: f32) -> Key3 {
        let k = ((frame - self.first as f32).round().max(0.0) as usize).min(self.targets.len() - 1);
        let m = self.target_slope(k);
        Key3 {
            frame,
            value: self.at(frame),
            in_t: m,
            out_t: m,
            edited: true,
        }
    }

    fn old_key(&self, frame: f32) -> Key3 {
        let (in_t, out_t) = self.old_tangents(frame);
        Key3 {
            frame,
            value: self.old_at(frame),
            in_t,
            out_t,
            edited: false,
        }
    }
}

/// Refits the span between keys `i` and `i + 1` to the signal at the whole
/// frames strictly inside it.
fn refit(keys: &mut [Key3], i: usize, signal: &Signal<'_>) {
    let (ka, kb) = (keys[i], keys[i + 1]);
    let start = ka.frame.floor() as i32 + 1;
    let samples: Vec<(f32, Vec3)> = (start..)
        .map(|f| f as f32)
        .take_while(|&f| f < kb.frame)
        .filter(|&f| f > ka.frame + SAME_FRAME && f < kb.frame - SAME_FRAME)
        .map(|f| (f, signal.at(f)))
        .collect();
    let (out_a, in_b) = fit_span(
        (ka.frame, ka.value, ka.out_t),
        (kb.frame, kb.value, kb.in_t),
        &samples,
    );
    keys[i].out_t = out_a;
    keys[i + 1].in_t = in_b;
}

/// Whether the span `[a, b]` reaches the interval.
fn touches(signal: &Signal<'_>, a: f32, b: f32) -> bool {
    a <= signal.last() as f32 && b >= signal.first as f32
}

/// Rebuilds three translation curves so they follow `targets` over the
/// frames `first..first + targets.len()` and keep `old` elsewhere.
///
/// `existing` are the key frames keep-keys mode preserves (the union over
/// the channels of the curves being replaced, or of the base clip for a
/// layer); `clip_range` bounds the guard keys; `percent` is the RDP / key
/// addition tolerance.
pub fn rebuild(
    old: [OldChannel<'_>; 3],
    existing: &[f32],
    first: i32,
    targets: &[Vec3],
    clip_range: (f32, f32),
    mode: KeyMode,
    percent: f32,
) -> Result<RebuiltCurves, ModelError> {
    if targets.is_empty() {
        return Err(ModelError::InvalidKeys {
            reason: "no constraint to fit".into(),
        });
    }
    let signal = Signal {
        old,
        first,
        targets: targets.to_vec(),
    };
    let (f0, f1) = (first as f32, signal.last() as f32);
    let eps = tolerance_distance(targets, percent);
    let mut keys: Vec<Key3> = match mode {
        KeyMode::Rdp => {
            let g0 = (f0 - 1.0 >= clip_range.0).then_some(f0 - 1.0);
            let g1 = (f1 + 1.0 <= clip_range.1).then_some(f1 + 1.0);
            let (lo, hi) = (g0.unwrap_or(f0), g1.unwrap_or(f1));
            let mut keys: Vec<Key3> = existing
                .iter()
                .filter(|&&f| f < lo - SAME_FRAME || f > hi + SAME_FRAME)
                .map(|&f| signal.old_key(f))
                .collect();
            keys.extend(g0.into_iter().chain(g1).map(|g| signal.old_key(g)));
            keys.extend(
                rdp_indices(targets, percent)
                    .into_iter()
                    .map(|k| signal.edited_key(f0 + k as f32)),
            );
            keys
        }
        KeyMode::KeepKeys { add } => {
            let mut frames = existing.to_vec();
            if frames.is_empty() {
                frames = vec![clip_range.0, clip_range.1];
            }
            let lo = frames.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = frames.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            if add && f0 < lo - SAME_FRAME {
                frames.push(f0);
            }
            if add && f1 > hi + SAME_FRAME {
                frames.push(f1);
            }
            frames
                .into_iter()
                .map(|f| {
                    let mut k = signal.old_key(f);
                    if signal.inside(f) {
                        k.value = signal.at(f);
                        k.edited = true;
                    }
                    k
                })
                .collect()
        }
    };
    keys.sort_by(|a, b| a.frame.total_cmp(&b.frame));
    keys.dedup_by(|b, a| (b.frame - a.frame).abs() < SAME_FRAME);

    for i in 0..keys.len().saturating_sub(1) {
        let fit = match mode {
            KeyMode::Rdp => keys[i].edited || keys[i + 1].edited,
            KeyMode::KeepKeys { .. } => touches(&signal, keys[i].frame, keys[i + 1].frame),
        };
        if fit {
            refit(&mut keys, i, &signal);
        }
    }
    if let KeyMode::KeepKeys { add: true } = mode {
        add_keys(&mut keys, &signal, eps);
    }

    let curves = build_curves(&keys)?;
    let max_error = (0..targets.len())
        .map(|k| {
            let f = f0 + k as f32;
            let v = Vec3::new(curves[0].eval(f), curves[1].eval(f), curves[2].eval(f));
            v.distance(targets[k])
        })
        .fold(0.0, f32::max);
    let interval_keys = keys
        .iter()
        .map(|k| k.frame)
        .filter(|&f| f >= f0 - SAME_FRAME && f <= f1 + SAME_FRAME)
        .collect();
    Ok(RebuiltCurves {
        curves,
        interval_keys,
        max_error,
        tolerance: eps,
    })
}

/// Key addition: split the worst span at its worst interval frame while
/// its error exceeds `eps` and it still has an inner frame.
fn add_keys(keys: &mut Vec<Key3>, signal: &Signal<'_>, eps: f32) {
    loop {
        let Ok(curves) = build_curves(keys) else {
            return;
        };
        let mut worst: Option<(f32, f32)> = None;
        for w in keys.windows(2) {
            let (a, b) = (w[0].frame, w[1].frame);
            if !touches(signal, a, b) {
                continue;
            }
            let lo = (a.floor() as i32 + 1).max(signal.first);
            let hi = (b.ceil() as i32 - 1).min(signal.last());
            for f in lo..=hi {
                let f = f as f32;
                if f <= a + SAME_FRAME || f >= b - SAME_FRAME {
                    continue;
                }
                let v = Vec3::new(curves[0].eval(f), curves[1].eval(f), curves[2].eval(f));
                let e = v.distance(signal.at(f));
                if e > eps && worst.is_none_or(|(_, we)| e > we) {
                    worst = Some((f, e));
                }
            }
        }
        let Some((f, _)) = worst else { return };
        let at = keys.partition_point(|k| k.frame < f);
        keys.insert(at, signal.edited_key(f));
        refit(keys, at - 1, signal);
        refit(keys, at, signal);
    }
}

fn build_curves(keys: &[Key3]) -> Result<[Curve; 3], ModelError> {
    let channel = |a: usize| {
        Curve::new(
            keys.iter()
                .map(|k| Key {
                    frame: k.frame,
                    value: k.value[a],
                    in_tangent: k.in_t[a],
                    out_tangent: k.out_t[a],
                })
                .collect(),
        )
    };
    Ok([channel(0)?, channel(1)?, channel(2)?])
}

/// The union of the key frames of up to three channels, sorted.
pub fn union_key_frames(channels: &[OldChannel<'_>]) -> Vec<f32> {
    let mut frames: Vec<f32> = channels.iter().flat_map(OldChannel::key_frames).collect();
    frames.sort_by(f32::total_cmp);
    frames.dedup_by(|b, a| (*b - *a).abs() < SAME_FRAME);
    frames
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn wave(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|k| {
                let x = k as f32 * 0.3;
                Vec3::new(x, x.sin(), 0.5 * (0.7 * x).cos())
            })
            .collect()
    }

    #[test]
    fn rdp_ends_and_all_and_monotone() {
        let v = wave(40);
        assert_eq!(rdp_indices(&v, 0.0).len(), 40, "0 % keeps every frame");
        assert_eq!(rdp_indices(&v, 100.0), vec![0, 39], "100 % keeps the ends");
        let mut last = usize::MAX;
        for p in 0..=100 {
            let n = rdp_indices(&v, p as f32).len();
            assert!(n <= last, "count rose from {last} to {n} at {p} %");
            last = n;
        }
        // A straight line at 1 %: nothing to keep but the ends.
        let line: Vec<Vec3> = (0..10).map(|k| Vec3::splat(k as f32)).collect();
        assert_eq!(rdp_indices(&line, 1.0), vec![0, 9], "collinear");
    }

    #[test]
    fn exact_fit_recovers_a_cubic() {
        // A Hermite span sampled: the fit must give back its tangents.
        let (va, vb, ma, mb) = (Vec3::ZERO, Vec3::ONE, Vec3::splat(0.5), Vec3::splat(-0.2));
        let c = Curve::new(vec![
            Key {
                frame: 0.0,
                value: 0.0,
                in_tangent: 0.0,
                out_tangent: 0.5,
            },
            Key {
                frame: 10.0,
                value: 1.0,
                in_tangent: -0.2,
                out_tangent: 0.0,
            },
        ])
        .expect("valid");
        let samples: Vec<(f32, Vec3)> = (1..10)
            .map(|f| (f as f32, Vec3::splat(c.eval(f as f32))))
            .collect();
        let (out_a, in_b) = fit_span((0.0, va, Vec3::ZERO), (10.0, vb, Vec3::ZERO), &samples);
        assert!(out_a.abs_diff_eq(ma, 2e-3), "{out_a}");
        assert!(in_b.abs_diff_eq(mb, 2e-3), "{in_b}");
        let s = slope(&c, 5.0);
        let num = (c.eval(5.01) - c.eval(4.99)) / 0.02;
        assert!((s - num).abs() < 1e-3, "slope {s} vs {num}");
    }

    #[test]
    fn rebuild_keeps_the_outside_and_follows_the_inside() {
        let old = Curve::from_samples(
            &(0..=30)
                .step_by(5)
                .map(|f| (f as f32, (f as f32 * 0.1).sin()))
                .collect::<Vec<_>>(),
        )
        .expect("ok");
        let targets: Vec<Vec3> = (10..=20)
            .map(|f| Vec3::new(1.0 + 0.01 * f as f32, 0.0, 0.0))
            .collect();
        let olds = [
            OldChannel::Curve(&old),
            OldChannel::Constant(0.0),
            OldChannel::Constant(0.0),
        ];
        let existing = union_key_frames(&olds);
        let r = rebuild(
            olds,
            &existing,
            10,
            &targets,
            (0.0, 30.0),
            KeyMode::Rdp,
            0.0,
        )
        .expect("ok");
        assert_eq!(r.interval_keys.len(), 11, "one key per frame at 0 %");
        assert!(r.max_error < 1e-5, "passes through: {}", r.max_error);
        for f in (0..=8).chain(22..=30) {
            let (a, b) = (r.curves[0].eval(f as f32), old.eval(f as f32));
            assert!((a - b).abs() < 1e-5, "outside frame {f}: {a} vs {b}");
        }
        let keep = rebuild(
            olds,
            &existing,
            10,
            &targets,
            (0.0, 30.0),
            KeyMode::KeepKeys { add: false },
            10.0,
        )
        .expect("ok");
        let frames: Vec<f32> = keep.curves[0].keys().iter().map(|k| k.frame).collect();
        assert_eq!(frames, existing, "key frames unchanged");
        let added = rebuild(
            olds,
            &existing,
            10,
            &targets,
            (0.0, 30.0),
            KeyMode::KeepKeys { add: true },
            1.0,
        )
        .expect("ok");
        assert!(
            added.max_error <= keep.max_error,
            "addition lowers the error"
        );
        assert!(
            added.max_error <= added.tolerance + 1e-6,
            "below tolerance: {} > {}",
            added.max_error,
            added.tolerance
        );
    }
}
