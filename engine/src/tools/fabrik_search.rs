//! A search in the limits' own coordinates for a limited limb that FABRIK
//! left short of a target within its reach.
//!
//! FABRIK moves joints and brings each bone back inside its limit; where
//! the limits leave about as much freedom as the target needs (a cone then
//! a hinge: a shoulder and an elbow) it can settle at a fixed point short of
//! a target the limits allow. This search moves the limits' coordinates
//! instead — each hinge's angle on its arc, each cone's tilt and its
//! direction, the roll a twisting cone gives the hinge after it, a free
//! bone's direction — and drives the end onto its target by damped least
//! squares (Levenberg–Marquardt), every coordinate kept inside its bounds.
//! Each joint's frame is its input frame turned straight onto the bone into
//! the joint, as [`super::fabrik_restart`] measures limits, so a pose found
//! keeps the limits by construction; that measure still decides whether
//! the pose is kept, after the kernel has run from it through the
//! [`croquis_reference::kernel::Runner`] like any restart.
//!
//! Written for the limbs a rig's limits make: a plain chain (each joint
//! the parent of the next) with its one effector at the end and its frame
//! rows after it; other shapes are not searched.

use croquis_reference::kernels::fabrik::{hinge_twist, limit_frame_basis};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FABRIK_MAX_JOINTS, FABRIK_ROOT, LINK_CONE, LINK_EFFECTOR, LINK_HINGE,
    LINK_POLE,
};
use glam::{DQuat, DVec3, Vec3};
use std::f64::consts::TAU;

/// Most damped steps one search takes.
const MAX_STEPS: usize = 200;
/// Step of the finite differences that give the end's derivatives.
const DIFF: f64 = 1e-7;
/// Most coordinates a searched limb has: a step costs about their cube,
/// and a frame that no pose reaches runs up to seven full searches (a
/// 12-joint chain with every joint limited has at most 22).
const MAX_COORDINATES: usize = 24;

/// What bounds the bone out of one joint.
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

/// One bone of a limb: its joint's limit and frame.
struct Bone {
    len: f64,
    kind: Kind,
    /// The joint's orthonormal frame in the input (rest direction, axis).
    r: DVec3,
    h: DVec3,
    /// The input direction of the bone into the joint (none at the root).
    into: Option<DVec3>,
    /// The cone above a hinge with a roll: its link, for the kernel's
    /// roll rule.
    cone: Option<FabrikLink>,
}

/// A plain limited chain of one work item, set up for the search.
pub(crate) struct Limb {
    root: DVec3,
    target: DVec3,
    bones: Vec<Bone>,
    /// The joints in the chain (the effector is the last).
    joints: usize,
    /// Per free bone: the direction its coordinates turn about, and two
    /// directions square to it (set from each start pose).
    base: Vec<[DVec3; 3]>,
}

/// A row's vector, in f64.
fn f64v(a: [f32; 3]) -> DVec3 {
    Vec3::from(a).as_dvec3()
}

impl Limb {
    /// The limb of one work item (`rows`, table `links`), or `None` when
    /// the table is not a plain chain with limits and one effector at its
    /// end followed by root rows only, or has more than
    /// [`MAX_COORDINATES`] coordinates.
    pub(crate) fn new(links: &[FabrikLink], rows: &[FabrikJoint]) -> Option<Self> {
        let joints = links.iter().position(|l| l.flags & LINK_EFFECTOR != 0)? + 1;
        let limited = |l: &FabrikLink| l.flags & (LINK_HINGE | LINK_CONE) != 0;
        let plain = links.len() == rows.len()
            && links.len() <= FABRIK_MAX_JOINTS as usize
            && joints >= 2
            && links.iter().enumerate().all(|(i, l)| {
                if i >= joints {
                    // Frame rows: roots (a pole flag on a root is ignored).
                    return l.parent == FABRIK_ROOT && l.flags & LINK_EFFECTOR == 0 && !limited(l);
                }
                let parent = if i == 0 { FABRIK_ROOT } else { i as u32 - 1 };
                l.parent == parent
                    && (i + 1 == joints) == (l.flags & LINK_EFFECTOR != 0)
                    && (i == 0 || l.flags & LINK_POLE == 0)
                    && (!limited(l) || (i + 1 < joints && (l.frame as usize) < rows.len()))
            });
        if !plain || !links[..joints].iter().any(limited) {
            return None;
        }
        let at = |i: usize| f64v(rows[i].position);
        let mut bones = Vec::with_capacity(joints - 1);
        for k in 0..joints - 1 {
            let link = &links[k];
            let len = at(k + 1).distance(at(k));
            let into = (k > 0)
                .then(|| (at(k) - at(k - 1)).try_normalize())
                .flatten();
            if len <= 0.0 || (k > 0 && into.is_none()) {
                return None;
            }
            let (mut r, mut h) = (DVec3::Y, DVec3::X);
            let mut cone = None;
            let angle = |s: f32, c: f32| f64::from(s).atan2(f64::from(c));
            let kind = if link.flags & (LINK_HINGE | LINK_CONE) == 0 {
                Kind::Free
            } else {
                let f = &rows[link.frame as usize];
                let (fr, fh) = limit_frame_basis(f.position, f.target);
                (r, h) = (f64v(fr), f64v(fh));
                let [c0, s0, c1, s1] = link.limit;
                if link.flags & LINK_HINGE != 0 {
                    let min = angle(s0, c0);
                    let mut max = angle(s1, c1);
                    if max < min {
                        max += TAU;
                    }
                    let twisting = (k > 0).then(|| links[k - 1]).filter(|p| {
                        p.flags & LINK_CONE != 0 && (p.limit[2] != 0.0 || p.limit[3] != 0.0)
                    });
                    cone = twisting;
                    let roll = twisting.map(|p| angle(p.limit[3], 1.0 - p.limit[2]));
                    Kind::Hinge { min, max, roll }
                } else {
                    Kind::Cone {
                        angle: angle(s0, c0),
                    }
                }
            };
            bones.push(Bone {
                len,
                kind,
                r,
                h,
                into,
                cone,
            });
        }
        let limb = Self {
            root: at(0),
            target: f64v(rows[joints - 1].target),
            base: vec![[DVec3::Y, DVec3::X, DVec3::Z]; joints - 1],
            bones,
            joints,
        };
        (limb.bounds().len() <= MAX_COORDINATES).then_some(limb)
    }

    /// The summed bone lengths.
    pub(crate) fn reach(&self) -> f64 {
        self.bones.iter().map(|b| b.len).sum()
    }

    /// The joints in the chain (the rows after them are its frames).
    pub(crate) fn joints(&self) -> usize {
        self.joints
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

    /// The chain's joint positions for coordinates `x`, into `at`; the end.
    fn pose(&self, x: &[f64], at: &mut [DVec3]) -> DVec3 {
        let (mut p, mut v, mut i) = (self.root, None, 0);
        at[0] = p;
        for (k, b) in self.bones.iter().enumerate() {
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
            p += d * b.len;
            at[k + 1] = p;
            v = Some(d);
        }
        p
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

    /// The coordinates of the pose `at` (the chain's joint positions),
    /// each brought inside its bounds; `None` when two joints coincide.
    pub(crate) fn start(&mut self, at: &[DVec3]) -> Option<Vec<f64>> {
        let mut x = Vec::new();
        let mut v = None;
        for k in 0..self.bones.len() {
            let d = (at[k + 1] - at[k]).try_normalize()?;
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
            v = Some(d);
        }
        Some(x)
    }

    /// Moves `x` until the end is within `tol` of the target, every
    /// coordinate inside its bounds; whether it got there. The joint
    /// positions of the last `x` are left in `at`.
    pub(crate) fn search(&self, x: &mut [f64], tol: f64, at: &mut [DVec3]) -> bool {
        let n = x.len();
        let bounds = self.bounds();
        let clamp = |y: &mut [f64]| {
            for (v, &(lo, hi)) in y.iter_mut().zip(&bounds) {
                *v = v.clamp(lo, hi);
            }
        };
        clamp(x);
        let mut scratch = vec![DVec3::ZERO; at.len()];
        let mut miss = self.pose(x, at) - self.target;
        let mut cost = miss.length_squared();
        let mut damping = 1e-3;
        let (mut jac, mut y) = (vec![DVec3::ZERO; n], vec![0.0; n]);
        let (mut a, mut g, mut step) = (vec![0.0; n * n], vec![0.0; n], vec![0.0; n]);
        for _ in 0..MAX_STEPS {
            if cost <= tol * tol {
                break;
            }
            y.copy_from_slice(x);
            for i in 0..n {
                y[i] = x[i] + DIFF;
                jac[i] = (self.pose(&y, &mut scratch) - self.target - miss) / DIFF;
                y[i] = x[i];
            }
            // A coordinate at a bound that the descent would push past it
            // is held there for this step.
            let held: Vec<bool> = (0..n)
                .map(|i| {
                    let (lo, hi) = bounds[i];
                    let down = -jac[i].dot(miss);
                    (x[i] <= lo && down < 0.0) || (x[i] >= hi && down > 0.0)
                })
                .collect();
            let mut better = false;
            while !better && damping < 1e9 {
                for i in 0..n {
                    g[i] = if held[i] { 0.0 } else { -jac[i].dot(miss) };
                    for j in 0..n {
                        a[i * n + j] = if held[i] || held[j] {
                            f64::from(u8::from(i == j))
                        } else {
                            jac[i].dot(jac[j])
                        };
                    }
                    if !held[i] {
                        a[i * n + i] += damping * (a[i * n + i] + 1e-9);
                    }
                }
                if solve(&mut a, &g, &mut step, n) {
                    for i in 0..n {
                        y[i] = x[i] + step[i];
                    }
                    clamp(&mut y);
                    let m = self.pose(&y, &mut scratch) - self.target;
                    if m.length_squared() < cost {
                        x.copy_from_slice(&y);
                        (miss, cost) = (m, m.length_squared());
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
        cost <= tol * tol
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

    #[test]
    fn coordinates_read_from_a_pose_give_that_pose_back() {
        for twist in [0.0, 0.5] {
            let (links, rows) = arm(twist, [0.0; 3]);
            let mut limb = Limb::new(&links, &rows).unwrap();
            let (mut at, mut again) = ([DVec3::ZERO; 3], [DVec3::ZERO; 3]);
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

    #[test]
    fn the_search_reaches_the_targets_fabrik_stalls_on_inside_the_limits() {
        for twist in [0.0, 0.5] {
            let (links, rows) = arm(twist, [0.0; 3]);
            let limb = Limb::new(&links, &rows).unwrap();
            let mut at = [DVec3::ZERO; 3];
            let mut items = Vec::new();
            let targets: Vec<DVec3> = inside(&limb, 400)
                .iter()
                .map(|x| limb.pose(x, &mut at))
                .collect();
            for t in &targets {
                let (_, lane) = arm(twist, t.as_vec3().to_array());
                items.extend(lane);
            }
            let params = FabrikParams {
                joints: links.len() as u32,
                max_iterations: 400,
                tolerance: 1e-4,
                flags: 0,
            };
            let solve = |restarts: u32| {
                let mut out = vec![FabrikOut::default(); items.len()];
                let mut runner = CpuRunner::Seq;
                run_with_restarts(
                    &mut runner,
                    &params,
                    &links,
                    &items,
                    restarts,
                    &[],
                    &mut out,
                )
                .unwrap();
                out
            };
            let reached = |out: &[FabrikOut]| {
                targets
                    .iter()
                    .enumerate()
                    .filter(|(w, t)| {
                        let end = Vec3::from(out[w * links.len() + 2].position).as_dvec3();
                        end.distance(**t) <= 1e-4 * limb.reach() * 1.0001
                    })
                    .count()
            };
            let (plain, restarted) = (solve(0), solve(5));
            let (before, after) = (reached(&plain), reached(&restarted));
            eprintln!(
                "twist {twist}: {before} -> {after} of {} reached",
                targets.len()
            );
            assert!(
                before < targets.len(),
                "FABRIK alone reaches every target: nothing searched"
            );
            assert_eq!(
                after,
                targets.len(),
                "twist {twist}: a target inside the limits missed"
            );
            // Every solved arm keeps its limits: its coordinates, read
            // inside the bounds, give the solved pose back.
            let mut limb = limb;
            for w in 0..targets.len() {
                let lane = &restarted[w * links.len()..][..3];
                let pose: Vec<DVec3> = lane
                    .iter()
                    .map(|o| Vec3::from(o.position).as_dvec3())
                    .collect();
                let x = limb.start(&pose).unwrap();
                limb.pose(&x, &mut at);
                for (a, b) in at.iter().zip(&pose) {
                    assert!(a.distance(*b) < 1e-4, "arm {w} is outside its limits");
                }
            }
        }
    }

    #[test]
    fn only_a_limb_is_searched() {
        let (links, rows) = arm(0.0, [0.0; 3]);
        assert!(Limb::new(&links, &rows).is_some());
        let unlimited: Vec<FabrikLink> = links
            .iter()
            .map(|l| FabrikLink::new(l.parent, l.flags & LINK_EFFECTOR))
            .collect();
        assert!(Limb::new(&unlimited, &rows).is_none(), "no limit");
        let mut tree = links.clone();
        tree[3] = FabrikLink::new(1, LINK_EFFECTOR);
        assert!(Limb::new(&tree, &rows).is_none(), "a second effector");
        let mut pole = links.clone();
        pole[1].flags |= LINK_POLE;
        assert!(Limb::new(&pole, &rows).is_none(), "a pole on the elbow");
        let mut far = links.clone();
        far[1].frame = 9;
        assert!(
            Limb::new(&far, &rows).is_none(),
            "a frame row past the item"
        );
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
