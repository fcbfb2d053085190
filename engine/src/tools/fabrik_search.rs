//! A search in the limits' own coordinates for a limited chain (tree)
//! that FABRIK left short of targets within its reach.
//!
//! FABRIK moves joints and brings each bone back inside its limit; where
//! the limits leave about as much freedom as the target needs (a cone then
//! a hinge: a shoulder and an elbow) it can settle at a fixed point short of
//! a target the limits allow. This search moves the limits' coordinates
//! instead — each hinge's angle on its arc, each cone's tilt and its
//! direction, the roll a twisting cone gives the hinge after it, a free
//! bone's direction — and drives the effectors onto their targets by damped
//! least squares (Levenberg–Marquardt), every coordinate kept inside its
//! bounds. Each joint's frame is its input frame turned straight onto the
//! bone into the joint, as [`super::fabrik_restart`] measures limits, so a
//! pose found keeps the limits by construction; that measure still decides
//! whether the pose is kept, after the kernel has run from it through the
//! [`croquis_reference::kernel::Runner`] like any restart.
//!
//! Written for what a rig's limits make: a chain or tree (an arm, a leg,
//! both arms off a spine) whose joints come after their parents, roots
//! fixed, frame rows among the roots; a table with a bend plane (a pole on
//! a joint that is not a root) is not searched.

use croquis_reference::kernels::fabrik::{hinge_twist, limit_frame_basis};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FABRIK_MAX_JOINTS, FABRIK_ROOT, LINK_CONE, LINK_EFFECTOR, LINK_HINGE,
    LINK_POLE,
};
use glam::{DQuat, DVec3, Vec3};
use std::f64::consts::TAU;

/// Most damped steps one search takes.
const MAX_STEPS: usize = 200;
/// Step of the finite differences that give the effectors' derivatives.
const DIFF: f64 = 1e-7;
/// Most coordinates a searched table has: a step costs about their cube,
/// and a frame that no pose reaches runs up to seven full searches (a
/// 12-joint chain with every joint limited has at most 22).
const MAX_COORDINATES: usize = 24;
/// Joints per work item (the kernel's bound).
const MAXJ: usize = FABRIK_MAX_JOINTS as usize;

/// What bounds one bone.
#[derive(Clone, Copy)]
enum Kind {
    /// No limit: a direction, two coordinates about a base direction.
    Free,
    /// An angle on `[min, max]` in the hinge's plane, and, after a cone
    /// with a twist, a roll of the hinge's frame within `±roll`.
    Hinge {
        min: f64,
        max: f64,
        roll: Option<f64>,
    },
    /// A tilt within `±angle` from the rest direction, towards a direction
    /// of its own.
    Cone { angle: f64 },
}

/// One bone, from joint `from` to joint `to`, and the limit of `from`.
struct Bone {
    from: usize,
    to: usize,
    len: f64,
    kind: Kind,
    /// The limited joint's orthonormal frame in the input (rest
    /// direction, axis).
    r: DVec3,
    h: DVec3,
    /// The input direction of the bone into `from` (none at a root).
    into: Option<DVec3>,
    /// The cone above a hinge with a roll: its link, for the kernel's
    /// roll rule.
    cone: Option<FabrikLink>,
}

/// The bones and effectors of one work item, set up for the search.
pub(crate) struct Limb {
    /// Every row's input position (roots, frame rows among them, stay).
    rest: Vec<DVec3>,
    /// Each joint's parent (`None`: a root).
    parent: Vec<Option<usize>>,
    /// The effectors and their targets.
    effectors: Vec<(usize, DVec3)>,
    /// In the order of the joints they reach (a parent's bone first).
    bones: Vec<Bone>,
    /// Per free bone: the direction its coordinates turn about, and two
    /// directions square to it (set from each start pose).
    base: Vec<[DVec3; 3]>,
}

/// A row's vector, in f64.
fn f64v(a: [f32; 3]) -> DVec3 {
    Vec3::from(a).as_dvec3()
}

impl Limb {
    /// The search's set-up for one work item (`rows`, table `links`), or
    /// `None` when it has no limit, a bend plane, a joint before its
    /// parent, a bone of zero length, or more than [`MAX_COORDINATES`]
    /// coordinates.
    pub(crate) fn new(links: &[FabrikLink], rows: &[FabrikJoint]) -> Option<Self> {
        let limited = |l: &FabrikLink| l.flags & (LINK_HINGE | LINK_CONE) != 0;
        let parent: Vec<Option<usize>> = links
            .iter()
            .map(|l| (l.parent != FABRIK_ROOT).then_some(l.parent as usize))
            .collect();
        let ordered = parent
            .iter()
            .enumerate()
            .all(|(i, p)| p.is_none_or(|p| p < i));
        let bend = links
            .iter()
            .zip(&parent)
            .any(|(l, p)| p.is_some() && l.flags & LINK_POLE != 0);
        if links.len() != rows.len() || links.len() > MAXJ || !ordered || bend {
            return None;
        }
        if !links.iter().any(limited) {
            return None;
        }
        let rest: Vec<DVec3> = rows.iter().map(|r| f64v(r.position)).collect();
        let effectors: Vec<(usize, DVec3)> = (0..links.len())
            .filter(|&i| links[i].flags & LINK_EFFECTOR != 0)
            .map(|i| (i, f64v(rows[i].target)))
            .collect();
        let angle = |s: f32, c: f32| f64::from(s).atan2(f64::from(c));
        let mut bones = Vec::new();
        for (to, &from) in parent.iter().enumerate() {
            let Some(from) = from else {
                continue;
            };
            let len = rest[to].distance(rest[from]);
            let into = match parent[from] {
                Some(p) => Some((rest[from] - rest[p]).try_normalize()?),
                None => None,
            };
            if len <= 0.0 {
                return None;
            }
            let link = &links[from];
            let (mut r, mut h, mut cone) = (DVec3::Y, DVec3::X, None);
            let kind = if !limited(link) {
                Kind::Free
            } else {
                let f = rows.get(link.frame as usize)?;
                let (fr, fh) = limit_frame_basis(f.position, f.target);
                (r, h) = (f64v(fr), f64v(fh));
                let [c0, s0, c1, s1] = link.limit;
                if link.flags & LINK_HINGE != 0 {
                    let min = angle(s0, c0);
                    let mut max = angle(s1, c1);
                    if max < min {
                        max += TAU;
                    }
                    cone = parent[from].map(|p| links[p]).filter(|p| {
                        p.flags & LINK_CONE != 0 && (p.limit[2] != 0.0 || p.limit[3] != 0.0)
                    });
                    let roll = cone.map(|p| angle(p.limit[3], 1.0 - p.limit[2]));
                    Kind::Hinge { min, max, roll }
                } else {
                    Kind::Cone {
                        angle: angle(s0, c0),
                    }
                }
            };
            bones.push(Bone {
                from,
                to,
                len,
                kind,
                r,
                h,
                into,
                cone,
            });
        }
        let limb = Self {
            base: vec![[DVec3::Y, DVec3::X, DVec3::Z]; bones.len()],
            rest,
            parent,
            effectors,
            bones,
        };
        let coordinates = limb.bounds().len();
        (!limb.effectors.is_empty() && coordinates <= MAX_COORDINATES).then_some(limb)
    }

    /// The summed bone lengths.
    pub(crate) fn reach(&self) -> f64 {
        self.bones.iter().map(|b| b.len).sum()
    }

    /// Bone `k`'s frame turned straight onto the bone into its joint, `v`.
    fn turned(&self, k: usize, v: Option<DVec3>) -> (DVec3, DVec3) {
        let b = &self.bones[k];
        match b.into.zip(v) {
            Some((u, v)) => {
                let q = DQuat::from_rotation_arc(u, v);
                (q * b.r, q * b.h)
            }
            None => (b.r, b.h),
        }
    }

    /// Every row's position for coordinates `x`, into `at`.
    fn pose(&self, x: &[f64], at: &mut [DVec3]) {
        at.copy_from_slice(&self.rest);
        // The direction of the bone into each joint, as placed.
        let mut dirs = [None; MAXJ];
        let mut i = 0;
        for (k, b) in self.bones.iter().enumerate() {
            let v = dirs[b.from];
            let d = match b.kind {
                Kind::Free => {
                    let [base, e1, e2] = self.base[k];
                    let (s, t) = (x[i], x[i + 1]);
                    i += 2;
                    let a = s.hypot(t);
                    if a > 0.0 {
                        base * a.cos() + (e1 * s + e2 * t) * (a.sin() / a)
                    } else {
                        base
                    }
                }
                Kind::Hinge { roll, .. } => {
                    let (mut r, mut h) = self.turned(k, v);
                    if let (Some(_), Some(v)) = (roll, v) {
                        let q = DQuat::from_axis_angle(v, x[i + 1]);
                        (r, h) = (q * r, q * h);
                    }
                    let a = x[i];
                    i += if roll.is_some() { 2 } else { 1 };
                    r * a.cos() + h.cross(r) * a.sin()
                }
                Kind::Cone { .. } => {
                    let (r, h) = self.turned(k, v);
                    let (t, phi) = (x[i], x[i + 1]);
                    i += 2;
                    r * t.cos() + (h * phi.cos() + h.cross(r) * phi.sin()) * t.sin()
                }
            };
            at[b.to] = at[b.from] + d * b.len;
            dirs[b.to] = Some(d);
        }
    }

    /// Each effector's distance vector from its target in the pose `at`.
    fn misses(&self, at: &[DVec3], out: &mut [DVec3]) {
        for (o, &(e, t)) in out.iter_mut().zip(&self.effectors) {
            *o = at[e] - t;
        }
    }

    /// Each coordinate's bounds, in the order of [`Limb::pose`].
    fn bounds(&self) -> Vec<(f64, f64)> {
        let free = (f64::NEG_INFINITY, f64::INFINITY);
        let mut out = Vec::new();
        for b in &self.bones {
            match b.kind {
                Kind::Free => out.extend([free, free]),
                Kind::Hinge { min, max, roll } => {
                    out.push((min, max));
                    out.extend(roll.map(|r| (-r, r)));
                }
                Kind::Cone { angle } => out.extend([(-angle, angle), free]),
            }
        }
        out
    }

    /// The coordinates of the pose `at` (every row's position), each
    /// brought inside its bounds; `None` when two joints coincide.
    pub(crate) fn start(&mut self, at: &[DVec3]) -> Option<Vec<f64>> {
        let mut x = Vec::new();
        for k in 0..self.bones.len() {
            let (from, to) = (self.bones[k].from, self.bones[k].to);
            let d = (at[to] - at[from]).try_normalize()?;
            let v = match self.parent[from] {
                Some(p) => Some((at[from] - at[p]).try_normalize()?),
                None => None,
            };
            match self.bones[k].kind {
                Kind::Free => {
                    let (e1, e2) = d.any_orthonormal_pair();
                    self.base[k] = [d, e1, e2];
                    x.extend([0.0, 0.0]);
                }
                Kind::Hinge { min, max, roll } => {
                    let (mut r, mut h) = self.turned(k, v);
                    let mut rho = 0.0;
                    if let (Some(bound), Some(v), Some(cone)) = (roll, v, &self.bones[k].cone) {
                        let f = |a: DVec3| a.as_vec3().to_array();
                        let (c, s) = hinge_twist(f(d), f(v), f(h), cone);
                        rho = f64::from(s).atan2(f64::from(c)).clamp(-bound, bound);
                        let q = DQuat::from_axis_angle(v, rho);
                        (r, h) = (q * r, q * h);
                    }
                    let mut a = d.dot(h.cross(r)).atan2(d.dot(r));
                    if a < min {
                        a += TAU;
                    }
                    if a > max {
                        // Outside the arc: its nearer end.
                        a = if a - max < min + TAU - a { max } else { min };
                    }
                    x.push(a);
                    x.extend(roll.map(|_| rho));
                }
                Kind::Cone { angle } => {
                    let (r, h) = self.turned(k, v);
                    let t = d.dot(r).clamp(-1.0, 1.0).acos().min(angle);
                    x.extend([t, d.dot(h.cross(r)).atan2(d.dot(h))]);
                }
            }
        }
        Some(x)
    }

    /// Moves `x` until every effector is within `tol` of its target,
    /// every coordinate inside its bounds; whether it got there. The
    /// positions of the last `x` are left in `at` (a row each).
    pub(crate) fn search(&self, x: &mut [f64], tol: f64, at: &mut [DVec3]) -> bool {
        let (n, e) = (x.len(), self.effectors.len());
        let bounds = self.bounds();
        let clamp = |y: &mut [f64]| {
            for (v, &(lo, hi)) in y.iter_mut().zip(&bounds) {
                *v = v.clamp(lo, hi);
            }
        };
        let cost = |m: &[DVec3]| m.iter().map(|v| v.length_squared()).sum::<f64>();
        let reached = |m: &[DVec3]| m.iter().all(|v| v.length_squared() <= tol * tol);
        clamp(x);
        let mut scratch = vec![DVec3::ZERO; at.len()];
        let (mut miss, mut trial) = (vec![DVec3::ZERO; e], vec![DVec3::ZERO; e]);
        self.pose(x, at);
        self.misses(at, &mut miss);
        let mut now = cost(&miss);
        let mut damping = 1e-3;
        // Column i of the Jacobian: each effector's derivative along x[i].
        let (mut jac, mut y) = (vec![DVec3::ZERO; n * e], vec![0.0; n]);
        let (mut a, mut g, mut step) = (vec![0.0; n * n], vec![0.0; n], vec![0.0; n]);
        let mut held = vec![false; n];
        for _ in 0..MAX_STEPS {
            if reached(&miss) {
                break;
            }
            y.copy_from_slice(x);
            for i in 0..n {
                y[i] = x[i] + DIFF;
                self.pose(&y, &mut scratch);
                self.misses(&scratch, &mut trial);
                for (c, (t, m)) in jac[i * e..][..e].iter_mut().zip(trial.iter().zip(&miss)) {
                    *c = (*t - *m) / DIFF;
                }
                y[i] = x[i];
            }
            let column = |i: usize| &jac[i * e..][..e];
            let dot =
                |a: &[DVec3], b: &[DVec3]| a.iter().zip(b).map(|(a, b)| a.dot(*b)).sum::<f64>();
            for i in 0..n {
                g[i] = -dot(column(i), &miss);
                // A coordinate at a bound that the descent would push past
                // it is held there for this step.
                let (lo, hi) = bounds[i];
                held[i] = (x[i] <= lo && g[i] < 0.0) || (x[i] >= hi && g[i] > 0.0);
            }
            let mut better = false;
            while !better && damping < 1e9 {
                for i in 0..n {
                    for j in 0..n {
                        a[i * n + j] = if held[i] || held[j] {
                            f64::from(u8::from(i == j))
                        } else {
                            dot(column(i), column(j))
                        };
                    }
                    if held[i] {
                        g[i] = 0.0;
                    } else {
                        a[i * n + i] += damping * (a[i * n + i] + 1e-9);
                    }
                }
                if solve(&mut a, &g, &mut step, n) {
                    for i in 0..n {
                        y[i] = x[i] + step[i];
                    }
                    clamp(&mut y);
                    self.pose(&y, &mut scratch);
                    self.misses(&scratch, &mut trial);
                    if cost(&trial) < now {
                        x.copy_from_slice(&y);
                        miss.copy_from_slice(&trial);
                        now = cost(&miss);
                        damping = (damping / 3.0).max(1e-12);
                        better = true;
                        continue;
                    }
                }
                damping *= 4.0;
            }
            if !better {
                break;
            }
        }
        self.pose(x, at);
        reached(&miss)
    }
}

/// Solves `a s = g` for `s` (`a`: `n × n`, symmetric positive definite,
/// overwritten by its Cholesky factor); false when it is not.
fn solve(a: &mut [f64], g: &[f64], s: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !d.is_finite() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut v = a[i * n + j];
            for k in 0..j {
                v -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = v / d;
        }
    }
    for i in 0..n {
        let mut v = g[i];
        for k in 0..i {
            v -= a[i * n + k] * s[k];
        }
        s[i] = v / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = s[i];
        for k in i + 1..n {
            v -= a[k * n + i] * s[k];
        }
        s[i] = v / a[i * n + i];
    }
    true
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::tools::fabrik_restart::run_with_restarts;
    use crate::tools::fabrik_restart::tests::arm_aimed;
    use croquis_reference::kernel::CpuRunner;
    use croquis_reference::layout::{FabrikOut, FabrikParams};

    /// A shoulder cone of 45° twisting by `twist` and an elbow hinge on
    /// 0°…150° ([`arm_aimed`]), the wrist aimed at `target`.
    fn arm(twist: f64, target: [f32; 3]) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        arm_aimed(45f64.to_radians(), twist, 150f64.to_radians(), 0.8, target)
    }

    /// `n` coordinate sets spread inside `limb`'s bounds (a fixed sequence).
    fn inside(limb: &Limb, n: usize) -> Vec<Vec<f64>> {
        let bounds = limb.bounds();
        let mut seed = 0x5eed_u64;
        let mut unit = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let span = |(lo, hi): (f64, f64)| (lo.max(-3.0), hi.min(3.0));
                bounds
                    .iter()
                    .map(|&b| span(b))
                    .map(|(lo, hi)| lo + (hi - lo) * unit())
                    .collect()
            })
            .collect()
    }

    /// Two arms ([`arm_aimed`]'s, 45° cones and 0°…150° hinges) off a
    /// spine root at the origin, their shoulders at ±X, up +Y; wrists
    /// (joints 3 and 6) aimed at `left` and `right`; frame rows 7…10.
    fn arms(twist: f64, left: [f32; 3], right: [f32; 3]) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        let (cone, hinge) = (45f64.to_radians(), 150f64.to_radians());
        let mut links = vec![FabrikLink::new(FABRIK_ROOT, 0)];
        let mut rows = vec![FabrikJoint {
            position: [0.0; 3],
            target: [0.0; 3],
        }];
        for (side, target, frames) in [(-1.0f32, left, 7), (1.0, right, 9)] {
            let at = links.len() as u32;
            links.extend([
                FabrikLink::cone(0, frames, cone).with_twist(twist),
                FabrikLink::hinge(at, frames + 1, 0.0, hinge),
                FabrikLink::new(at + 1, LINK_EFFECTOR),
            ]);
            for y in [0.0, 1.0, 1.8] {
                rows.push(FabrikJoint {
                    position: [side * 0.3, y + 0.2, 0.0],
                    target,
                });
            }
        }
        for _ in 0..4 {
            links.push(FabrikLink::new(FABRIK_ROOT, 0));
            rows.push(FabrikJoint {
                position: [0.0, 1.0, 0.0],
                target: [0.0, 0.0, 1.0],
            });
        }
        (links, rows)
    }

    #[test]
    fn coordinates_read_from_a_pose_give_that_pose_back() {
        for twist in [0.0, 0.5] {
            for (links, rows) in [arm(twist, [0.0; 3]), arms(twist, [0.0; 3], [0.0; 3])] {
                let mut limb = Limb::new(&links, &rows).unwrap();
                let (mut at, mut again) =
                    (vec![DVec3::ZERO; rows.len()], vec![DVec3::ZERO; rows.len()]);
                for x in inside(&limb, 500) {
                    limb.pose(&x, &mut at);
                    let y = limb.start(&at).unwrap();
                    limb.pose(&y, &mut again);
                    for (a, b) in at.iter().zip(&again) {
                        assert!(a.distance(*b) < 1e-5, "twist {twist}: {x:?} -> {y:?}");
                    }
                }
            }
        }
    }

    /// Solves `rows` (a work item) aimed at the effector positions of
    /// every coordinate set inside the bounds of `inside`, with and
    /// without restarts; asserts that every target is reached after them
    /// (some not before) in a pose inside the limits.
    fn reaches_what_fabrik_stalls_on(links: &[FabrikLink], rows: &[FabrikJoint], name: &str) {
        let limb = Limb::new(links, rows).unwrap();
        let stride = rows.len();
        let mut at = vec![DVec3::ZERO; stride];
        let mut items = Vec::new();
        for x in inside(&limb, 400) {
            limb.pose(&x, &mut at);
            items.extend(rows.iter().enumerate().map(|(i, r)| FabrikJoint {
                target: if links[i].flags & LINK_EFFECTOR != 0 {
                    at[i].as_vec3().to_array()
                } else {
                    r.target
                },
                ..*r
            }));
        }
        let lanes = items.len() / stride;
        let params = FabrikParams {
            joints: stride as u32,
            max_iterations: 400,
            tolerance: 1e-4,
            flags: 0,
        };
        let solve = |restarts: u32| {
            let mut out = vec![FabrikOut::default(); items.len()];
            let mut runner = CpuRunner::Seq;
            run_with_restarts(&mut runner, &params, links, &items, restarts, &[], &mut out)
                .unwrap();
            out
        };
        let tol = 1e-4 * limb.reach() * 1.0001;
        let reached = |out: &[FabrikOut]| {
            (0..lanes)
                .filter(|w| {
                    limb.effectors.iter().all(|&(e, _)| {
                        let end = Vec3::from(out[w * stride + e].position);
                        end.distance(Vec3::from(items[w * stride + e].target)) as f64 <= tol
                    })
                })
                .count()
        };
        let (plain, restarted) = (solve(0), solve(5));
        let (before, after) = (reached(&plain), reached(&restarted));
        eprintln!("{name}: {before} -> {after} of {lanes} reached");
        assert!(before < lanes, "{name}: FABRIK alone reaches every target");
        assert_eq!(after, lanes, "{name}: a target inside the limits missed");
        // Every solved pose keeps its limits: its coordinates, read inside
        // the bounds, give its joints back (frame rows come out as the
        // solve's start turned them).
        let mut limb = limb;
        let joints: Vec<usize> = (0..stride)
            .filter(|&i| i == 0 || links[i].parent != FABRIK_ROOT)
            .collect();
        for w in 0..lanes {
            let pose: Vec<DVec3> = restarted[w * stride..][..stride]
                .iter()
                .map(|o| Vec3::from(o.position).as_dvec3())
                .collect();
            let x = limb.start(&pose).unwrap();
            limb.pose(&x, &mut at);
            for &i in &joints {
                let off = at[i].distance(pose[i]);
                assert!(
                    off < 1e-4,
                    "{name}: pose {w}, joint {i} {off} outside its limits"
                );
            }
        }
    }

    #[test]
    fn the_search_reaches_the_targets_fabrik_stalls_on_inside_the_limits() {
        for twist in [0.0, 0.5] {
            let (links, rows) = arm(twist, [0.0; 3]);
            reaches_what_fabrik_stalls_on(&links, &rows, &format!("arm, twist {twist}"));
            let (links, rows) = arms(twist, [0.0; 3], [0.0; 3]);
            reaches_what_fabrik_stalls_on(&links, &rows, &format!("two arms, twist {twist}"));
        }
    }

    #[test]
    fn what_is_not_searched() {
        let (links, rows) = arm(0.0, [0.0; 3]);
        assert!(Limb::new(&links, &rows).is_some());
        let unlimited: Vec<FabrikLink> = links
            .iter()
            .map(|l| FabrikLink::new(l.parent, l.flags & LINK_EFFECTOR))
            .collect();
        let changed = |change: fn(&mut Vec<FabrikLink>)| {
            let mut table = links.clone();
            change(&mut table);
            table
        };
        for (table, why) in [
            (unlimited, "no limit"),
            (changed(|t| t[2].flags = 0), "no effector"),
            (changed(|t| t[1].parent = 2), "a joint before its parent"),
            (changed(|t| t[1].flags |= LINK_POLE), "a pole on the elbow"),
            (changed(|t| t[1].frame = 9), "a frame row past the item"),
        ] {
            assert!(Limb::new(&table, &rows).is_none(), "{why}");
        }
        assert!(
            Limb::new(&links, &rows[..4]).is_none(),
            "rows and table disagree"
        );
        // A chain of `cones` cones up +Y, then its end: two coordinates each.
        let chain = |cones: usize| {
            let mut links: Vec<FabrikLink> = (0..cones)
                .map(|i| {
                    let parent = if i == 0 { FABRIK_ROOT } else { i as u32 - 1 };
                    FabrikLink::cone(parent, (cones + 1 + i) as u32, 0.5)
                })
                .collect();
            links.push(FabrikLink::new(cones as u32 - 1, LINK_EFFECTOR));
            links.extend((0..cones).map(|_| FabrikLink::new(FABRIK_ROOT, 0)));
            let row = |p: [f32; 3], t: [f32; 3]| FabrikJoint {
                position: p,
                target: t,
            };
            let rows: Vec<FabrikJoint> = (0..=cones)
                .map(|i| row([0.0, i as f32, 0.0], [1.0, 1.0, 0.0]))
                .chain((0..cones).map(|_| row([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])))
                .collect();
            Limb::new(&links, &rows)
        };
        assert!(chain(MAX_COORDINATES / 2).is_some());
        assert!(
            chain(MAX_COORDINATES / 2 + 1).is_none(),
            "too many coordinates"
        );
    }
}
