//! Batched FABRIK (Aristidou & Lasenby 2011, Graphical Models 73(5)): the
//! twin of `shaders/fabrik.comp`. One work item = one chain (or chain tree)
//! at one frame; the batch = frames × chains of one shape (see
//! [`crate::layout::FabrikLink`]).
//!
//! The solver is written once, generic over a *lane* type: `f32` gives the
//! per-item function behind [`Kernel::eval`] (and so `CpuRunner::Seq`/`Rayon`),
//! and register groups of lanes give [`fabrik_simd`], a blocked
//! structure-of-arrays driver with lanes across chains. Both run the same
//! operations in the same order (fused multiply-adds in fast mode only,
//! fused in every lane type alike), and a lane
//! that has converged is written out as it stops (the block iterates on
//! while any lane does), so the two agree bit for bit.
//!
//! Per iteration, for a tree (the paper's multiple end effectors):
//! - forward (leaves → roots): each effector goes to its target; each other
//!   joint with pulling children goes to the centroid of the positions its
//!   children ask for (a sub-base), each at its bone length from the child;
//! - backward (roots → leaves): roots go back to their input positions;
//!   each joint goes to its bone length from its parent, towards where the
//!   forward pass left it;
//! - bend plane (joints flagged [`LINK_POLE`]): the joint turns about the
//!   line from its parent to its child onto the half-plane of its pole
//!   point, which keeps both bone lengths.
//!
//! - joint limits ([`LINK_HINGE`], [`LINK_CONE`]): in both passes, the
//!   bone out of a limited joint is brought back inside the limit (onto the
//!   hinge's arc, or onto the cone) in the joint's frame, turned with the
//!   bone into the joint as it stands; the forward pass so proposes only
//!   bends the backward pass can keep, and since the backward pass places
//!   every limited bone last, every iteration ends in a pose that keeps
//!   every limit.
//!
//! A simple chain whose target is farther than its reach is laid straight
//! towards the target at once (0 iterations). A segment of zero length, or
//! a target on top of the parent joint, takes the +Y direction, so there is
//! never a division by zero.

use crate::kernel::{table_count, validate, BatchError, Kernel};
use crate::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_BAD_BATCH, FABRIK_FAST,
    FABRIK_MAX_JOINTS, FABRIK_ROOT, LINK_CONE, LINK_EFFECTOR, LINK_HINGE, LINK_POLE, MIN_SEGMENT,
};
use lanes::{Block, Group, Lane, Lanes, GROUPS, PLAIN_GROUPS};
use rayon::prelude::*;

mod lanes;
#[cfg(target_arch = "x86_64")]
mod x86;

const MAXJ: usize = FABRIK_MAX_JOINTS as usize;

/// Longest limited chain with a shader variant (`fabrik.comp`'s
/// `LIMITED_JOINTS=2..=8`): a limb is 3 to 5 joints, and each variant is
/// one more shader to compile at build time.
const LIMITED_VARIANT_JOINTS: usize = 8;

/// Largest coordinate magnitude a FABRIK batch may hold (checked at the
/// seam): squared distances stay far inside f32.
pub const FABRIK_MAX_COORD: f32 = 1e18;
const NONE: usize = usize::MAX;

/// The batch's chain shape, checked and derived once from the table.
#[derive(Clone, Copy, Debug)]
struct Topology {
    joints: usize,
    parent: [usize; MAXJ],
    effector: [bool; MAXJ],
    /// Children whose subtree holds an effector (they pull in the forward pass).
    pulls: [u32; MAXJ],
    /// The subtree of the joint holds an effector.
    contributes: [bool; MAXJ],
    /// For bend-plane joints, the single child; else `NONE`.
    pole_child: [usize; MAXJ],
    /// Joint 0 → 1 → … → J−1 with the only effector at the end.
    simple: bool,
    /// [`LINK_HINGE`], [`LINK_CONE`] or 0 (no limit).
    limit_kind: [u32; MAXJ],
    /// A limited joint's cosines and sines.
    limit: [[f32; 4]; MAXJ],
    /// A limited joint's frame row.
    frame: [usize; MAXJ],
}

/// The first limited joint of `links` that breaks a rule of
/// [`FabrikLink`], with the rule: `None` when every limit is well formed.
/// Shared by the seam's typed check and the kernel's own guard.
pub fn limit_problem(links: &[FabrikLink]) -> Option<(usize, &'static str)> {
    let pole = |i: usize| links.get(i).is_some_and(|l| l.flags & LINK_POLE != 0);
    let children = |i: usize| links.iter().filter(|l| l.parent as usize == i).count();
    for (i, link) in links.iter().enumerate() {
        let kind = link.flags & (LINK_HINGE | LINK_CONE);
        if kind == 0 {
            continue;
        }
        let f = link.frame as usize;
        let pairs = if kind == LINK_HINGE { 2 } else { 1 };
        let unit_pair = |c: f32, s: f32| {
            let n = c * c + s * s;
            n.is_finite() && (n - 1.0).abs() <= 1e-3
        };
        let unit = link.limit[..2 * pairs]
            .chunks_exact(2)
            .all(|cs| unit_pair(cs[0], cs[1]));
        // A cone's twist: 1 − cos and sin of an angle from 0 to π.
        let [_, _, omc, sin] = link.limit;
        let twist_ok = kind != LINK_CONE || (unit_pair(1.0 - omc, sin) && sin >= 0.0);
        let problem = if kind == LINK_HINGE | LINK_CONE {
            "a joint is either a hinge or a cone"
        } else if !unit {
            "limit cosines and sines must be finite unit pairs"
        } else if !twist_ok {
            "a cone's twist must be 1 - cos and sin of 0 to 180 degrees"
        } else if f == i
            || links
                .get(f)
                .is_none_or(|l| l.parent != FABRIK_ROOT || l.flags != 0)
            || children(f) != 0
        {
            "the frame row must be another row, a root without flags or children"
        } else if children(i) != 1 {
            "a limited joint must have exactly one child (the bone it limits)"
        } else if pole(i)
            || pole(link.parent as usize)
            || links
                .iter()
                .position(|l| l.parent as usize == i)
                .is_some_and(pole)
        {
            "a limit and a bend-plane pole cannot share a bone"
        } else {
            continue;
        };
        return Some((i, problem));
    }
    None
}

impl Topology {
    fn new(params: &FabrikParams, links: &[FabrikLink]) -> Option<Self> {
        let j = params.joints as usize;
        if j == 0 || j > MAXJ || links.len() < j || links[0].parent != FABRIK_ROOT {
            return None;
        }
        let mut t = Self {
            joints: j,
            parent: [NONE; MAXJ],
            effector: [false; MAXJ],
            pulls: [0; MAXJ],
            contributes: [false; MAXJ],
            pole_child: [NONE; MAXJ],
            simple: j >= 2,
            limit_kind: [0; MAXJ],
            limit: [[0.0; 4]; MAXJ],
            frame: [NONE; MAXJ],
        };
        let mut children = [0u32; MAXJ];
        let mut last_child = [NONE; MAXJ];
        for (i, link) in links[..j].iter().enumerate() {
            if link.parent != FABRIK_ROOT {
                let p = link.parent as usize;
                if p >= i {
                    return None;
                }
                t.parent[i] = p;
                children[p] += 1;
                last_child[p] = i;
            }
            t.effector[i] = link.flags & LINK_EFFECTOR != 0;
            t.simple &= (i == 0 || t.parent[i] == i - 1) && (t.effector[i] == (i == j - 1));
        }
        for i in (0..j).rev() {
            t.contributes[i] |= t.effector[i];
            let p = t.parent[i];
            if t.contributes[i] && p != NONE {
                t.contributes[p] = true;
                t.pulls[p] += 1;
            }
        }
        for (i, link) in links[..j].iter().enumerate() {
            if link.flags & LINK_POLE != 0 && t.parent[i] != NONE && children[i] == 1 {
                t.pole_child[i] = last_child[i];
            }
            t.limit_kind[i] = link.flags & (LINK_HINGE | LINK_CONE);
            t.limit[i] = link.limit;
            t.frame[i] = link.frame as usize;
        }
        if limit_problem(&links[..j]).is_some() {
            return None;
        }
        Some(t)
    }
}

/// The chain shape as the solver reads it: the checked [`Topology`] of any
/// table, or [`SimpleChain`], the same answers known at compile time so that
/// the block driver's branches on the shape fold away and its passes are
/// the plain chain's ([`chain_pass`]).
trait Shape: Copy {
    fn joints(&self) -> usize;
    fn parent(&self, i: usize) -> usize;
    fn effector(&self, i: usize) -> bool;
    fn pulls(&self, i: usize) -> u32;
    fn contributes(&self, i: usize) -> bool;
    fn pole_child(&self, i: usize) -> usize;
    fn simple(&self) -> bool;
    /// A plain chain known at compile time ([`SimpleChain`]): its passes
    /// place each joint straight from its neighbour ([`chain_pass`]).
    const PLAIN: bool = false;
    /// Whether joint `i`'s target row is read (an effector's target, a
    /// pole point, a frame row's axis); the SIMD driver loads only those.
    fn reads_target(&self, _i: usize) -> bool {
        true
    }
    /// Sets up the limited joints' frames before the first pass. The
    /// limit hooks are methods whose defaults do nothing, so that shapes
    /// without limits never instantiate (or inline) the limit code.
    fn init_limits<L: Lane, const N: usize>(&self, _w: &mut Work<L, N>) {}
    /// Whether joint `k` limits the bone out of it: the passes then place
    /// that bone through the two hooks below instead of [`toward`].
    #[inline(always)]
    fn limited(&self, _k: usize) -> bool {
        false
    }
    /// Backward pass: where the child at `c` of limited joint `k` goes
    /// ([`limit_child`]).
    #[inline(always)]
    fn limit_child<L: Lane, const N: usize>(
        &self,
        _w: &mut Work<L, N>,
        _k: usize,
        c: V3<L>,
    ) -> V3<L> {
        c
    }
    /// Forward pass: where limited joint `k` goes, pulled by its placed
    /// child at `c` ([`limit_parent`]).
    #[inline(always)]
    fn limit_parent<L: Lane, const N: usize>(&self, _w: &Work<L, N>, _k: usize, c: V3<L>) -> V3<L> {
        c
    }
}

impl Shape for Topology {
    #[inline(always)]
    fn joints(&self) -> usize {
        self.joints
    }
    #[inline(always)]
    fn parent(&self, i: usize) -> usize {
        self.parent[i]
    }
    #[inline(always)]
    fn effector(&self, i: usize) -> bool {
        self.effector[i]
    }
    #[inline(always)]
    fn pulls(&self, i: usize) -> u32 {
        self.pulls[i]
    }
    #[inline(always)]
    fn contributes(&self, i: usize) -> bool {
        self.contributes[i]
    }
    #[inline(always)]
    fn pole_child(&self, i: usize) -> usize {
        self.pole_child[i]
    }
    #[inline(always)]
    fn simple(&self) -> bool {
        self.simple
    }
    #[inline(always)]
    fn init_limits<L: Lane, const N: usize>(&self, w: &mut Work<L, N>) {
        init_limits(self, w);
    }
    #[inline(always)]
    fn limited(&self, k: usize) -> bool {
        self.limit_kind[k] != 0
    }
    #[inline(always)]
    fn limit_child<L: Lane, const N: usize>(
        &self,
        w: &mut Work<L, N>,
        k: usize,
        c: V3<L>,
    ) -> V3<L> {
        limit_child(self, w, k, c)
    }
    #[inline(always)]
    fn limit_parent<L: Lane, const N: usize>(&self, w: &Work<L, N>, k: usize, c: V3<L>) -> V3<L> {
        limit_parent(self, w, k, c)
    }
}

impl Topology {
    /// A simple chain without bend-plane joints (and so without frame
    /// rows, which are extra roots): exactly what [`SimpleChain`] answers
    /// for its joint count.
    fn is_plain_chain(&self) -> bool {
        self.simple && self.pole_child[..self.joints].iter().all(|&c| c == NONE)
    }

    /// The joint count `J` of a *limited chain*: rows `0..J` a chain
    /// (parent `i − 1`) with its only effector at the end and no bend
    /// plane, then only roots with no effector or limit (frame rows, which
    /// the checked table's limited joints all name, as it allows no other
    /// frame; a root has no children here, and a pole flag on it is
    /// ignored); `None` for any other shape. The shader has a variant for
    /// them ([`Kernel::variant`]), whose table check is the same rule.
    fn limited_chain_joints(&self) -> Option<usize> {
        let j = (0..self.joints).find(|&i| self.effector[i])? + 1;
        let chain = (1..j).all(|i| self.parent[i] == i - 1);
        let frames = (j..self.joints)
            .all(|i| self.parent[i] == NONE && !self.effector[i] && self.limit_kind[i] == 0);
        let no_pole = self.pole_child[..self.joints].iter().all(|&c| c == NONE);
        (j >= 2 && j < self.joints && chain && frames && no_pole).then_some(j)
    }
}

/// Joint 0 → 1 → … → J−1, the only effector at the end, no bend plane:
/// what [`Topology::new`] derives for such a table, as constants.
#[derive(Clone, Copy, Debug)]
struct SimpleChain<const J: usize>;

impl<const J: usize> Shape for SimpleChain<J> {
    const PLAIN: bool = true;
    #[inline(always)]
    fn joints(&self) -> usize {
        J
    }
    #[inline(always)]
    fn parent(&self, i: usize) -> usize {
        if i == 0 {
            NONE
        } else {
            i - 1
        }
    }
    #[inline(always)]
    fn effector(&self, i: usize) -> bool {
        i == J - 1
    }
    #[inline(always)]
    fn pulls(&self, i: usize) -> u32 {
        u32::from(i + 1 < J)
    }
    #[inline(always)]
    fn contributes(&self, _i: usize) -> bool {
        true
    }
    #[inline(always)]
    fn pole_child(&self, _i: usize) -> usize {
        NONE
    }
    #[inline(always)]
    fn simple(&self) -> bool {
        J >= 2
    }
    #[inline(always)]
    fn reads_target(&self, i: usize) -> bool {
        i == J - 1
    }
}

/// Per-joint state of one item (or one block of lanes), structure of
/// arrays; `N` is the joint capacity (the joint count itself for
/// [`SimpleChain`], so nothing is zeroed or carried beyond it).
struct Work<L, const N: usize> {
    px: [L; N],
    py: [L; N],
    pz: [L; N],
    tx: [L; N],
    ty: [L; N],
    tz: [L; N],
    len: [L; N],
    ax: [L; N],
    ay: [L; N],
    az: [L; N],
    /// A limited joint's frame: rest direction `r`, axis `h` (orthonormal)
    /// and the input direction `u` of the bone into the joint.
    limits: Limits<L, N>,
}

/// Per-joint frames of the limited joints (see [`Work`]); set and read
/// only for joints with a limit.
struct Limits<L, const N: usize> {
    r: [(L, L, L); N],
    h: [(L, L, L); N],
    u: [(L, L, L); N],
    /// The frame `(r, h)` turned with the bone into the joint as the last
    /// backward pass left it (the input at first), which is where the
    /// forward pass finds that bone: computed once per iteration.
    fr: [(L, L, L); N],
    fh: [(L, L, L); N],
    /// Length of the bone out of the joint.
    child_len: [L; N],
}

impl<L: Lane, const N: usize> Work<L, N> {
    #[inline(always)]
    fn new() -> Self {
        let z = [L::splat(0.0); N];
        Self {
            px: z,
            py: z,
            pz: z,
            tx: z,
            ty: z,
            tz: z,
            len: z,
            ax: z,
            ay: z,
            az: z,
            limits: Limits {
                r: [(L::splat(0.0), L::splat(1.0), L::splat(0.0)); N],
                h: [(L::splat(1.0), L::splat(0.0), L::splat(0.0)); N],
                u: [(L::splat(0.0), L::splat(1.0), L::splat(0.0)); N],
                fr: [(L::splat(0.0), L::splat(1.0), L::splat(0.0)); N],
                fh: [(L::splat(1.0), L::splat(0.0), L::splat(0.0)); N],
                child_len: z,
            },
        }
    }
}

type V3<L> = (L, L, L);

/// `1 / sqrt(x)`: the estimate refined by one Newton step (fast mode),
/// `y (1.5 − x y² / 2)` with its last product and sum fused.
#[inline(always)]
fn rsqrt<L: Lane>(x: L) -> L {
    let y = x.rsqrt_estimate();
    let h = L::splat(-0.5) * x * y;
    y * h.mul_add(y, L::splat(1.5))
}

#[inline(always)]
fn length<L: Lane>(x: L, y: L, z: L) -> L {
    (x * x + y * y + z * z).sqrt()
}

/// `d` over the segment's length `r` (exact), or `d` times the refined
/// reciprocal square root of its squared length `r` (`FAST`).
#[inline(always)]
fn scale<L: Lane, const FAST: bool>(d: L, r: L) -> L {
    if FAST {
        d * rsqrt(r)
    } else {
        d / r
    }
}

/// `q + c s`, fused in fast mode.
#[inline(always)]
fn step<L: Lane, const FAST: bool>(c: L, s: L, q: L) -> L {
    if FAST {
        c.mul_add(s, q)
    } else {
        q + c * s
    }
}

/// The point at distance `d` from `q` towards `p` (+Y when they coincide);
/// `FAST`: scaled by a refined reciprocal square root instead of a square
/// root and a division, with fused multiply-adds.
#[inline(always)]
fn toward<L: Lane, const FAST: bool>(q: V3<L>, p: V3<L>, d: L) -> V3<L> {
    let (dx, dy, dz) = (p.0 - q.0, p.1 - q.1, p.2 - q.2);
    let min = L::splat(MIN_SEGMENT);
    let (r, bad) = if FAST {
        let l2 = dz.mul_add(dz, dy.mul_add(dy, dx * dx));
        (l2, l2.le(min * min))
    } else {
        let len = length(dx, dy, dz);
        (len, len.le(min))
    };
    // A block without a segment too short to give a direction (the rule)
    // skips the fallback's selects: the same bits, 7-10 % less time.
    if !L::any(bad) {
        let s = scale::<L, FAST>(d, r);
        return (
            step::<L, FAST>(dx, s, q.0),
            step::<L, FAST>(dy, s, q.1),
            step::<L, FAST>(dz, s, q.2),
        );
    }
    let s = scale::<L, FAST>(d, L::select(bad, L::splat(1.0), r));
    let zero = L::splat(0.0);
    (
        L::select(bad, q.0 + zero, step::<L, FAST>(dx, s, q.0)),
        L::select(bad, q.1 + d, step::<L, FAST>(dy, s, q.1)),
        L::select(bad, q.2 + zero, step::<L, FAST>(dz, s, q.2)),
    )
}

#[inline(always)]
fn dot<L: Lane>(a: V3<L>, b: V3<L>) -> L {
    a.0 * b.0 + a.1 * b.1 + a.2 * b.2
}

#[inline(always)]
fn cross<L: Lane>(a: V3<L>, b: V3<L>) -> V3<L> {
    (
        a.1 * b.2 - a.2 * b.1,
        a.2 * b.0 - a.0 * b.2,
        a.0 * b.1 - a.1 * b.0,
    )
}

#[inline(always)]
fn scaled<L: Lane>(a: V3<L>, s: L) -> V3<L> {
    (a.0 * s, a.1 * s, a.2 * s)
}

#[inline(always)]
fn select3<L: Lane>(m: L::Mask, a: V3<L>, b: V3<L>) -> V3<L> {
    (
        L::select(m, a.0, b.0),
        L::select(m, a.1, b.1),
        L::select(m, a.2, b.2),
    )
}

/// `v` divided by its length `len`; `fallback` when `len` is too short to
/// give a direction.
#[inline(always)]
fn unit<L: Lane>(v: V3<L>, len: L, fallback: V3<L>) -> V3<L> {
    let bad = len.le(L::splat(MIN_SEGMENT));
    let s = L::splat(1.0) / L::select(bad, L::splat(1.0), len);
    select3(bad, fallback, scaled(v, s))
}

/// The orthonormal frame of a limited joint from its frame row: the rest
/// direction `r` (+Y when zero), and the axis `h` made square to it (a
/// fixed direction across `r` when `h` is zero or along `r`).
#[inline(always)]
fn frame_basis<L: Lane>(r: V3<L>, h: V3<L>) -> (V3<L>, V3<L>) {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let r = unit(r, dot(r, r).sqrt(), (zero, one, zero));
    let k = dot(h, r);
    let h = (h.0 - r.0 * k, h.1 - r.1 * k, h.2 - r.2 * k);
    let mostly_x = L::le(L::splat(0.25), r.0 * r.0);
    let across = cross(r, select3(mostly_x, (zero, one, zero), (one, zero, zero)));
    let across = unit(across, dot(across, across).sqrt(), (zero, zero, one));
    (r, unit(h, dot(h, h).sqrt(), across))
}

/// The minimal rotation taking unit `u` onto unit `v` (Rodrigues with
/// `w = u × v`, `c = u · v`), set up once for the frame's two vectors;
/// the identity when `v` is nearly `−u`, where it is undefined.
struct Turn<L: Lane> {
    w: V3<L>,
    c: L,
    inv: L,
    ok: L::Mask,
}

impl<L: Lane> Turn<L> {
    #[inline(always)]
    fn new(u: V3<L>, v: V3<L>) -> Self {
        let c = dot(u, v);
        let den = L::splat(1.0) + c;
        let ok = den.gt(L::splat(1e-6));
        let inv = L::splat(1.0) / L::select(ok, den, L::splat(1.0));
        Self {
            w: cross(u, v),
            c,
            inv,
            ok,
        }
    }

    /// `x` turned.
    #[inline(always)]
    fn apply(&self, x: V3<L>) -> V3<L> {
        let (w, c) = (self.w, self.c);
        let k = dot(w, x) * self.inv;
        let wx = cross(w, x);
        let t = (
            x.0 * c + wx.0 + w.0 * k,
            x.1 * c + wx.1 + w.1 * k,
            x.2 * c + wx.2 + w.2 * k,
        );
        select3(self.ok, t, x)
    }
}

/// Unit direction `d` brought onto a hinge's arc: its part in the plane
/// across the axis `h`, or the arc's nearer end when outside it (`r`: the
/// rest direction, angle 0; `lim`: `[cos min, sin min, cos max, sin max]`).
#[inline(always)]
fn hinge<L: Lane>(d: V3<L>, r: V3<L>, h: V3<L>, lim: [f32; 4]) -> V3<L> {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let b = cross(h, r);
    let (x, y) = (dot(d, r), dot(d, b));
    let tiny = (x * x + y * y).le(L::splat(MIN_SEGMENT));
    let (x, y) = (L::select(tiny, one, x), L::select(tiny, zero, y));
    let [cmin, smin, cmax, smax] = lim.map(L::splat);
    // sin(angle − min) and sin(max − angle), times the planar length.
    let s1 = y * cmin - x * smin;
    let s2 = x * smax - y * cmax;
    let wide = lim[3] * lim[0] - lim[2] * lim[1] < 0.0;
    let (in1, in2) = (zero.le(s1), zero.le(s2));
    let inside = if wide {
        L::or(in1, in2)
    } else {
        L::and(in1, in2)
    };
    let use_min = (x * cmax + y * smax).le(x * cmin + y * smin);
    let inv = one / (x * x + y * y).sqrt();
    let c = L::select(inside, x * inv, L::select(use_min, cmin, cmax));
    let s = L::select(inside, y * inv, L::select(use_min, smin, smax));
    (r.0 * c + b.0 * s, r.1 * c + b.1 * s, r.2 * c + b.2 * s)
}

/// Unit direction `d` brought within a cone about `r` (`lim[0]`, `lim[1]`:
/// cosine and sine of its angle), towards `h` when `d` is straight against
/// `r`.
#[inline(always)]
fn cone<L: Lane>(d: V3<L>, r: V3<L>, h: V3<L>, lim: [f32; 4]) -> V3<L> {
    let (cos, sin) = (L::splat(lim[0]), L::splat(lim[1]));
    let k = dot(d, r);
    let inside = cos.le(k);
    let q = (d.0 - r.0 * k, d.1 - r.1 * k, d.2 - r.2 * k);
    let q = unit(q, dot(q, q).sqrt(), h);
    let e = (
        r.0 * cos + q.0 * sin,
        r.1 * cos + q.1 * sin,
        r.2 * cos + q.2 * sin,
    );
    select3(inside, d, e)
}

/// The frame of limited joint `k` turned with the bone into `k` as it
/// stands now (unturned for a root), and that bone's unit direction (the
/// input's for a root).
#[inline(always)]
fn limit_frame<L: Lane, const N: usize>(
    t: &Topology,
    w: &Work<L, N>,
    k: usize,
) -> (V3<L>, V3<L>, V3<L>) {
    let (r, h, u) = (w.limits.r[k], w.limits.h[k], w.limits.u[k]);
    let p = t.parent[k];
    if p == NONE {
        return (r, h, u);
    }
    let into = (w.px[k] - w.px[p], w.py[k] - w.py[p], w.pz[k] - w.pz[p]);
    // Made unit by its own length, not the bone's: near a half turn the
    // rotation is ill-conditioned, and the rounding of a length kept only
    // to ~1e-7 showed as 0.1° of limit there.
    let v = unit(into, dot(into, into).sqrt(), u);
    let turn = Turn::new(u, v);
    (turn.apply(r), turn.apply(h), v)
}

/// The twist of a cone joint's bone that the hinge after it may take, as
/// `[1 − cos, sin]` ([`LINK_CONE`]): `None` unless `k` is a hinge whose
/// parent is a cone with a twist.
#[inline(always)]
fn twist_of(t: &Topology, k: usize) -> Option<[f32; 2]> {
    let p = t.parent[k];
    if t.limit_kind[k] != LINK_HINGE || p == NONE || t.limit_kind[p] != LINK_CONE {
        return None;
    }
    let [_, _, omc, sin] = t.limit[p];
    (omc != 0.0 || sin != 0.0).then_some([omc, sin])
}

/// Cosine and sine of the roll about the unit bone `v` into a hinge (axis
/// `h`) that brings unit direction `d` into the hinge's plane, the smaller
/// of the two such rolls, kept within ±twist (`[1 − cos, sin]`); as close
/// as a roll gets when none does; none when `d` or `h` lies along `v`.
/// With `h(φ) = h cos φ + (v × h) sin φ + v (v·h)(1 − cos φ)`, `h(φ)·d =
/// a + b cos φ + c sin φ`, zero at `φ = ψ ± δ`, `(cos ψ, sin ψ) = (b, c) / ρ`,
/// `cos δ = −a / ρ`.
#[inline(always)]
fn hinge_roll<L: Lane>(d: V3<L>, v: V3<L>, h: V3<L>, twist: [f32; 2]) -> (L, L) {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let a = dot(h, v) * dot(v, d);
    let b = dot(h, d) - a;
    let c = dot(cross(v, h), d);
    let rho2 = b * b + c * c;
    let along = rho2.le(L::splat(MIN_SEGMENT));
    let inv = one / L::select(along, one, rho2).sqrt();
    let (cp, sp) = (b * inv, c * inv);
    let q = zero - a * inv;
    let cd = L::select(
        q.le(L::splat(-1.0)),
        L::splat(-1.0),
        L::select(one.le(q), one, q),
    );
    let s2 = one - cd * cd;
    let sd = L::select(s2.le(zero), zero, s2).sqrt();
    let (c1, s1) = (cp * cd + sp * sd, sp * cd - cp * sd);
    let (c2, s2) = (cp * cd - sp * sd, sp * cd + cp * sd);
    let first = c2.le(c1);
    let (cf, sf) = (L::select(first, c1, c2), L::select(first, s1, s2));
    let (cw, sw) = (one - L::splat(twist[0]), L::splat(twist[1]));
    let past = cw.gt(cf);
    let sw = L::select(zero.gt(sf), zero - sw, sw);
    let (cf, sf) = (L::select(past, cw, cf), L::select(past, sw, sf));
    (L::select(along, one, cf), L::select(along, zero, sf))
}

/// The roll the solve gives the frame of a hinge whose parent is a cone
/// with a twist (`cone.limit`, [`LINK_CONE`]), for code that reads a solved
/// pose back: cosine and sine of the roll about the unit bone `v` into the
/// hinge (axis `h`, turned with that bone) that brings the unit bone `d`
/// out of it into the hinge's plane, as the kernel chooses it.
pub fn hinge_twist(d: [f32; 3], v: [f32; 3], h: [f32; 3], cone: &FabrikLink) -> (f32, f32) {
    let v3 = |a: [f32; 3]| (a[0], a[1], a[2]);
    hinge_roll(v3(d), v3(v), v3(h), [cone.limit[2], cone.limit[3]])
}

/// The orthonormal frame a limited joint's frame row gives the solve (rest
/// direction, axis; [`FabrikLink`]), for code that measures a solved pose
/// in the kernel's own frame.
pub fn limit_frame_basis(r: [f32; 3], h: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let v3 = |a: [f32; 3]| (a[0], a[1], a[2]);
    let (r, h) = frame_basis(v3(r), v3(h));
    ([r.0, r.1, r.2], [h.0, h.1, h.2])
}

/// Unit bone direction `d` out of a joint with limit `link` brought
/// inside it in the joint's orthonormal frame `(r, h)`, as the solve
/// brings it ([`LINK_HINGE`] or [`LINK_CONE`]; `d` itself otherwise), for
/// code that checks a solved pose against the limits.
pub fn limited_direction(link: &FabrikLink, d: [f32; 3], r: [f32; 3], h: [f32; 3]) -> [f32; 3] {
    let v3 = |a: [f32; 3]| (a[0], a[1], a[2]);
    let (d, r, h) = (v3(d), v3(r), v3(h));
    let e = match link.flags & (LINK_HINGE | LINK_CONE) {
        LINK_HINGE => hinge(d, r, h, link.limit),
        LINK_CONE => cone(d, r, h, link.limit),
        _ => d,
    };
    let e = unit(e, dot(e, e).sqrt(), r);
    [e.0, e.1, e.2]
}

/// `x` rolled about unit `v` by the angle of cosine `c` and sine `s`.
#[inline(always)]
fn rolled<L: Lane>(x: V3<L>, v: V3<L>, c: L, s: L) -> V3<L> {
    let vx = cross(v, x);
    let k = dot(v, x) * (L::splat(1.0) - c);
    (
        x.0 * c + vx.0 * s + v.0 * k,
        x.1 * c + vx.1 * s + v.1 * k,
        x.2 * c + vx.2 * s + v.2 * k,
    )
}

/// Unit direction `d` of the bone out of limited joint `k` brought inside
/// its limit, in the frame `(r, h)`, and made unit again: a frame turned
/// near a half turn is not quite orthonormal, and the bone must keep its
/// length whatever the frame.
#[inline(always)]
fn bone_dir<L: Lane>(t: &Topology, k: usize, d: V3<L>, r: V3<L>, h: V3<L>) -> V3<L> {
    let e = if t.limit_kind[k] == LINK_HINGE {
        hinge(d, r, h, t.limit[k])
    } else {
        cone(d, r, h, t.limit[k])
    };
    unit(e, dot(e, e).sqrt(), r)
}

/// Backward pass: where the child at `c` of limited joint `k` goes: at the
/// bone's length from `k`, in the direction of `c` brought inside the
/// limit (+Y when `c` is on `k`, as [`toward`] takes); keeps the frame it
/// used for the next forward pass. Inlined like every function over a
/// lane type: out of line it is compiled without the SIMD build's target
/// features, and the AVX lane groups' instructions then become calls
/// (measured: limited chains 7x slower than the scalar reference).
#[inline(always)]
fn limit_child<L: Lane, const N: usize>(
    t: &Topology,
    w: &mut Work<L, N>,
    k: usize,
    c: V3<L>,
) -> V3<L> {
    let len = w.limits.child_len[k];
    let (mut r, mut h, into) = limit_frame(t, w, k);
    let pk = (w.px[k], w.py[k], w.pz[k]);
    let v = (c.0 - pk.0, c.1 - pk.1, c.2 - pk.2);
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let d = unit(v, dot(v, v).sqrt(), (zero, one, zero));
    if let Some(twist) = twist_of(t, k) {
        let (cos, sin) = hinge_roll(d, into, h, twist);
        (r, h) = (rolled(r, into, cos, sin), rolled(h, into, cos, sin));
    }
    (w.limits.fr[k], w.limits.fh[k]) = (r, h);
    let e = bone_dir(t, k, d, r, h);
    (pk.0 + e.0 * len, pk.1 + e.1 * len, pk.2 + e.2 * len)
}

/// Forward pass: where limited joint `k` goes, pulled by its placed child
/// at `c`: at the bone's length from `c`, the bone's direction (from
/// where `k` is now to `c`; −Y when they coincide, as [`toward`] takes)
/// brought inside the limit of the frame the bone into `k` gave it last
/// pass (kept by [`limit_child`]: neither `k` nor its parent has moved
/// since). Inlined, like [`limit_child`].
#[inline(always)]
fn limit_parent<L: Lane, const N: usize>(
    t: &Topology,
    w: &Work<L, N>,
    k: usize,
    c: V3<L>,
) -> V3<L> {
    let len = w.limits.child_len[k];
    let (r, h) = (w.limits.fr[k], w.limits.fh[k]);
    let v = (c.0 - w.px[k], c.1 - w.py[k], c.2 - w.pz[k]);
    let (zero, down) = (L::splat(0.0), L::splat(-1.0));
    let d = unit(v, dot(v, v).sqrt(), (zero, down, zero));
    let e = bone_dir(t, k, d, r, h);
    (c.0 - e.0 * len, c.1 - e.1 * len, c.2 - e.2 * len)
}

/// Frames of the limited joints from their frame rows, the input
/// direction of the bone into each, the length of the bone out of it
/// (bone lengths already measured) and the frame the first forward pass
/// reads.
#[inline(always)]
fn init_limits<L: Lane, const N: usize>(t: &Topology, w: &mut Work<L, N>) {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    for k in 0..t.joints {
        if t.limit_kind[k] == 0 {
            continue;
        }
        let f = t.frame[k];
        (w.limits.r[k], w.limits.h[k]) =
            frame_basis((w.px[f], w.py[f], w.pz[f]), (w.tx[f], w.ty[f], w.tz[f]));
        let p = t.parent[k];
        if p != NONE {
            let into = (w.px[k] - w.px[p], w.py[k] - w.py[p], w.pz[k] - w.pz[p]);
            w.limits.u[k] = unit(into, w.len[k], (zero, one, zero));
        }
        if let Some(c) = (k + 1..t.joints).find(|&c| t.parent[c] == k) {
            w.limits.child_len[k] = w.len[c];
        }
        let (r, h, _) = limit_frame(t, w, k);
        (w.limits.fr[k], w.limits.fh[k]) = (r, h);
    }
}

/// Every effector within `tol2` (squared absolute tolerance) of its target.
#[inline(always)]
fn converged<L: Lane, S: Shape, const N: usize>(t: &S, w: &Work<L, N>, tol2: L) -> L::Mask {
    let mut ok = L::le(L::splat(0.0), L::splat(0.0));
    for i in 0..t.joints() {
        if t.effector(i) {
            let (dx, dy, dz) = (w.px[i] - w.tx[i], w.py[i] - w.ty[i], w.pz[i] - w.tz[i]);
            ok = L::and(ok, (dx * dx + dy * dy + dz * dz).le(tol2));
        }
    }
    ok
}

/// Solves the item(s) held in `w.p*` / `w.t*`, writing each lane to `rows`
/// once, when it stops. The passes run on every lane of a register group
/// that has a lane still iterating, those that stopped too: a select that
/// keeps a stopped lane's stored value compiles to a masked store
/// (`vmaskmovps`), which AMD cores run in microcode (the SIMD driver ran
/// 1.3–1.8× slower with it). A plain chain's passes skip the groups whose
/// lanes all stopped (`live`, see [`chain_step`]).
#[inline(always)]
fn solve<L: Lane, S: Shape, const N: usize>(
    t: &S,
    params: &FabrikParams,
    w: &mut Work<L, N>,
    rows: &mut impl Rows<L, N>,
) {
    let j = t.joints();
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let mut reach = zero;
    for i in 1..j {
        let p = t.parent(i);
        if p != NONE {
            w.len[i] = length(w.px[i] - w.px[p], w.py[i] - w.py[p], w.pz[i] - w.pz[p]);
            reach = reach + w.len[i];
        }
    }
    let tol = L::splat(params.tolerance) * reach;
    let tol2 = tol * tol;
    t.init_limits(w);

    // Unreachable simple chain: straight from the root towards the target.
    let mut straight = L::le(one, zero);
    if t.simple() {
        let e = j - 1;
        let (dx, dy, dz) = (w.tx[e] - w.px[0], w.ty[e] - w.py[0], w.tz[e] - w.pz[0]);
        let dist = length(dx, dy, dz);
        straight = dist.gt(reach);
        // Skipped when no lane is straight: a select stored back in place
        // compiles to a masked store (see `solve`).
        if L::any(straight) {
            let s = one / L::select(straight, dist, one);
            let (ux, uy, uz) = (dx * s, dy * s, dz * s);
            for i in 1..j {
                let d = w.len[i];
                w.px[i] = L::select(straight, w.px[i - 1] + ux * d, w.px[i]);
                w.py[i] = L::select(straight, w.py[i - 1] + uy * d, w.py[i]);
                w.pz[i] = L::select(straight, w.pz[i - 1] + uz * d, w.pz[i]);
            }
        }
    }

    let mut iters = 0;
    let mut active = L::and(L::not(straight), L::not(converged(t, w, tol2)));
    if !L::all(active) {
        rows.write(w, L::not(active), iters);
    }
    for _ in 0..params.max_iterations {
        if !L::any(active) {
            break;
        }
        if params.flags & FABRIK_FAST != 0 {
            pass::<L, S, N, true>(t, w, L::live_parts(active));
        } else {
            pass::<L, S, N, false>(t, w, L::live_parts(active));
        }
        iters += 1;
        let still = L::and(active, L::not(converged(t, w, tol2)));
        if !L::all(still) {
            let done = L::and(active, L::not(still));
            if L::any(done) {
                rows.write(w, done, iters);
            }
        }
        active = still;
    }
    if L::any(active) {
        rows.write(w, active, iters);
    }
}

/// Where [`solve`] writes its lanes, each once, when it stops iterating.
trait Rows<L: Lane, const N: usize> {
    /// Writes the lanes set in `lanes`, solved in `iterations`.
    fn write(&mut self, w: &Work<L, N>, lanes: L::Mask, iterations: u32);
}

/// One item's output rows.
impl<const N: usize> Rows<f32, N> for &mut [FabrikOut] {
    #[inline(always)]
    fn write(&mut self, w: &Work<f32, N>, _: bool, iterations: u32) {
        for (i, o) in self.iter_mut().enumerate() {
            *o = FabrikOut {
                position: [w.px[i], w.py[i], w.pz[i]],
                iterations,
            };
        }
    }
}

/// A block's output rows: `chains` chains of `joints` rows (fewer than the
/// block's lanes in a short last block).
struct BlockRows<'a> {
    out: &'a mut [FabrikOut],
    chains: usize,
    joints: usize,
}

impl<G: Group, const K: usize, const N: usize> Rows<Block<G, K>, N> for BlockRows<'_> {
    /// The stopping lanes found one after the other from the block's mask
    /// bits: a register group whose lanes all stop is transposed into rows,
    /// any other lane writes its own rows. Lanes stop one or two at a time
    /// in a block that goes on, so walking the set bits costs a few
    /// instructions per lane where a walk over the groups cost ~100 per
    /// event (callgrind). A method, not a closure, so that it is inlined
    /// into the SIMD build and its intrinsics with it.
    #[inline(always)]
    fn write(&mut self, w: &Work<Block<G, K>, N>, lanes: [G::Mask; K], iterations: u32) {
        let (n, j) = (self.chains, self.joints);
        let full = u64::MAX >> (64 - G::WIDTH);
        // Lanes past the block's chains (a short last block) never write.
        let mut left = Block::<G, K>::bits(lanes) & (u64::MAX >> (64 - n.clamp(1, 64)));
        while left != 0 {
            let l = left.trailing_zeros() as usize;
            let (g, k) = (l / G::WIDTH, l % G::WIDTH);
            // `l` is the lowest bit left: a group's first lane when all its
            // lanes stop.
            if k == 0 && left >> l & full == full {
                left &= !(full << l);
                let out = &mut self.out[l * j..(l + G::WIDTH) * j];
                let counts = G::splat(f32::from_bits(iterations));
                for i in 0..j {
                    let regs = [
                        w.px[i].groups()[g],
                        w.py[i].groups()[g],
                        w.pz[i].groups()[g],
                        counts,
                    ];
                    G::lanes_to_rows(regs, |r, row| out[r * j + i] = bytemuck::cast(row));
                }
                continue;
            }
            left &= left - 1;
            for (i, o) in self.out[l * j..(l + 1) * j].iter_mut().enumerate() {
                let at = |v: &[Block<G, K>; N]| v[i].groups()[g].lanes()[k];
                *o = FabrikOut {
                    position: [at(&w.px), at(&w.py), at(&w.pz)],
                    iterations,
                };
            }
        }
    }
}

/// One FABRIK iteration on the active lanes: the forward pass (effectors to
/// their targets, leaves → roots, a sub-base at the centroid of its pulling
/// children's proposals) then the backward pass (roots stay, every other
/// joint follows its parent at its bone length). Bit `k` of `live` is set
/// where register group `k` has a lane still iterating.
#[inline(always)]
fn pass<L: Lane, S: Shape, const N: usize, const FAST: bool>(t: &S, w: &mut Work<L, N>, live: u64) {
    let j = t.joints();
    if S::PLAIN {
        return chain_pass::<L, N, FAST>(j, w, live);
    }
    let zero = L::splat(0.0);
    // Children have larger indices, so a joint's pulls are all in before it
    // is placed; one pull is stored, several are summed from zero.
    for i in 0..j {
        if t.pulls(i) > 1 {
            w.ax[i] = zero;
            w.ay[i] = zero;
            w.az[i] = zero;
        }
    }
    for i in (1..j).rev() {
        let p = t.parent(i);
        if p == NONE {
            continue;
        }
        if t.effector(i) {
            w.px[i] = w.tx[i];
            w.py[i] = w.ty[i];
            w.pz[i] = w.tz[i];
        } else if t.pulls(i) > 0 {
            let (qx, qy, qz) = if t.pulls(i) == 1 {
                (w.ax[i], w.ay[i], w.az[i])
            } else {
                let n = L::splat(t.pulls(i) as f32);
                (w.ax[i] / n, w.ay[i] / n, w.az[i] / n)
            };
            w.px[i] = qx;
            w.py[i] = qy;
            w.pz[i] = qz;
        }
        if t.contributes(i) && t.parent(p) != NONE {
            let pi = (w.px[i], w.py[i], w.pz[i]);
            let c = if t.limited(p) {
                t.limit_parent(w, p, pi)
            } else {
                toward::<L, FAST>(pi, (w.px[p], w.py[p], w.pz[p]), w.len[i])
            };
            if t.pulls(p) == 1 {
                (w.ax[p], w.ay[p], w.az[p]) = c;
            } else {
                w.ax[p] = w.ax[p] + c.0;
                w.ay[p] = w.ay[p] + c.1;
                w.az[p] = w.az[p] + c.2;
            }
        }
    }
    for i in 1..j {
        let p = t.parent(i);
        if p == NONE {
            continue;
        }
        let pi = (w.px[i], w.py[i], w.pz[i]);
        let c = if t.limited(p) {
            t.limit_child(w, p, pi)
        } else {
            toward::<L, FAST>((w.px[p], w.py[p], w.pz[p]), pi, w.len[i])
        };
        w.px[i] = c.0;
        w.py[i] = c.1;
        w.pz[i] = c.2;
        if t.pole_child(p) == i {
            bend_plane(t, w, p);
        }
    }
}

/// [`pass`] on a plain chain of `j` joints, the same operations in the
/// same order: the end onto its target, each joint back to its bone
/// length from the one after it (the root stays), then each joint out
/// from the one before it, without the tree's pull accumulators, on the
/// register groups set in `live`.
#[inline(always)]
fn chain_pass<L: Lane, const N: usize, const FAST: bool>(j: usize, w: &mut Work<L, N>, live: u64) {
    let e = j - 1;
    (w.px[e], w.py[e], w.pz[e]) = (w.tx[e], w.ty[e], w.tz[e]);
    for i in (2..j).rev() {
        chain_step::<L, N, FAST>(w, i, i - 1, live);
    }
    for i in 1..j {
        chain_step::<L, N, FAST>(w, i - 1, i, live);
    }
}

/// Joint `to` moved to its bone's length from the neighbouring joint
/// `from`, towards where it was ([`toward`]), one register group after
/// the other: a group's temporaries then fit in registers, where an
/// operation at a time across the block's groups spilled them (callgrind,
/// J = 4: 38 → 32 instructions per chain and iteration). The groups'
/// dependency chains still overlap in the core's out-of-order window.
/// A group not set in `live` (every lane of it stopped and written) is
/// skipped: with early stop a block otherwise iterates all its groups
/// until its slowest lane converges (B = 100 000 random J = 4 chains,
/// tolerance 1e-4, ≤ 64 iterations: 1 064 → 687 instructions per chain).
#[inline(always)]
fn chain_step<L: Lane, const N: usize, const FAST: bool>(
    w: &mut Work<L, N>,
    from: usize,
    to: usize,
    live: u64,
) {
    // Up to eight parts (PLAIN_GROUPS), each called out: a loop over them,
    // even over a constant list, was not unrolled (6.3 M instructions for
    // 3.0 M).
    const { assert!(L::PARTS <= 8, "chain_step calls out eight parts") };
    macro_rules! parts {
        ($($k:literal)*) => {$(
            if L::PARTS > $k && live >> $k & 1 != 0 {
                chain_part::<L, N, FAST>(w, from, to, $k);
            }
        )*};
    }
    parts!(0 1 2 3 4 5 6 7);
}

/// [`chain_step`] on part `k` of the lanes.
#[inline(always)]
fn chain_part<L: Lane, const N: usize, const FAST: bool>(
    w: &mut Work<L, N>,
    from: usize,
    to: usize,
    k: usize,
) {
    let f = (w.px[from].part(k), w.py[from].part(k), w.pz[from].part(k));
    let t = (w.px[to].part(k), w.py[to].part(k), w.pz[to].part(k));
    let c = toward::<L::Part, FAST>(f, t, w.len[from.max(to)].part(k));
    w.px[to].set_part(k, c.0);
    w.py[to].set_part(k, c.1);
    w.pz[to].set_part(k, c.2);
}

/// Turns joint `k` about the line parent → child onto the half-plane of its
/// pole point (`w.t*[k]`); both bone lengths are kept. Run once the child
/// has been placed by the backward pass.
#[inline(always)]
fn bend_plane<L: Lane, S: Shape, const N: usize>(t: &S, w: &mut Work<L, N>, k: usize) {
    let (p, c) = (t.parent(k), t.pole_child(k));
    let (ax, ay, az) = (w.px[c] - w.px[p], w.py[c] - w.py[p], w.pz[c] - w.pz[p]);
    let a2 = ax * ax + ay * ay + az * az;
    let (ux, uy, uz) = (w.px[k] - w.px[p], w.py[k] - w.py[p], w.pz[k] - w.pz[p]);
    let (vx, vy, vz) = (w.tx[k] - w.px[p], w.ty[k] - w.py[p], w.tz[k] - w.pz[p]);
    let min = L::splat(MIN_SEGMENT);
    let good_axis = L::gt(a2, min * min);
    let a2s = L::select(good_axis, a2, L::splat(1.0));
    let ku = (ux * ax + uy * ay + uz * az) / a2s;
    let kv = (vx * ax + vy * ay + vz * az) / a2s;
    let (upx, upy, upz) = (ux - ax * ku, uy - ay * ku, uz - az * ku);
    let (vpx, vpy, vpz) = (vx - ax * kv, vy - ay * kv, vz - az * kv);
    let lu = length(upx, upy, upz);
    let lv = length(vpx, vpy, vpz);
    let ok = L::and(L::and(good_axis, lu.gt(min)), lv.gt(min));
    let s = lu / L::select(ok, lv, L::splat(1.0));
    let turned = (
        w.px[p] + ax * ku + vpx * s,
        w.py[p] + ay * ku + vpy * s,
        w.pz[p] + az * ku + vpz * s,
    );
    // Every lane turns in the rule; a select stored back in place would be
    // a masked store (see `solve`), so it is kept for blocks that need it.
    if L::all(ok) {
        (w.px[k], w.py[k], w.pz[k]) = turned;
    } else {
        w.px[k] = L::select(ok, turned.0, w.px[k]);
        w.py[k] = L::select(ok, turned.1, w.py[k]);
        w.pz[k] = L::select(ok, turned.2, w.pz[k]);
    }
}

/// Copies positions through and marks the item [`FABRIK_BAD_BATCH`].
fn reject(input: &[FabrikJoint], out: &mut [FabrikOut]) {
    for (o, i) in out.iter_mut().zip(input) {
        *o = FabrikOut {
            position: i.position,
            iterations: FABRIK_BAD_BATCH,
        };
    }
}

/// The FABRIK kernel: one work item = `params.joints` joint rows of one
/// chain (tree) at one frame; the table is the batch's chain shape.
pub struct Fabrik;

impl Kernel for Fabrik {
    const NAME: &'static str = "fabrik";
    type Params = FabrikParams;
    type Table = FabrikLink;
    type Item = FabrikJoint;
    type Out = FabrikOut;

    /// One link per joint, no more joints than a work item holds, a
    /// finite non-negative tolerance (a negative one would read as
    /// converged before the first pass), no unknown flag and well-formed
    /// limits ([`limit_problem`]).
    fn check_table(params: &FabrikParams, table: &[FabrikLink]) -> Result<(), BatchError> {
        if !(params.tolerance.is_finite() && params.tolerance >= 0.0) {
            return Err(BatchError::ParamValue {
                kernel: Self::NAME,
                field: "tolerance",
                value: params.tolerance,
                expected: "a finite tolerance >= 0",
            });
        }
        if params.joints > FABRIK_MAX_JOINTS {
            return Err(BatchError::ParamRange {
                kernel: Self::NAME,
                field: "joints",
                value: params.joints.into(),
                max: FABRIK_MAX_JOINTS.into(),
            });
        }
        if params.flags > FABRIK_FAST {
            return Err(BatchError::ParamRange {
                kernel: Self::NAME,
                field: "flags",
                value: params.flags.into(),
                max: FABRIK_FAST.into(),
            });
        }
        table_count::<Self>("joints", params.joints, table.len())?;
        match limit_problem(table) {
            Some((row, problem)) => Err(BatchError::TableRow {
                kernel: Self::NAME,
                row,
                problem,
            }),
            None => Ok(()),
        }
    }

    /// Positions and targets must be finite and within
    /// [`FABRIK_MAX_COORD`]: past it a squared distance overflows f32 and
    /// the chain would collapse onto its root.
    fn check_items(_params: &FabrikParams, items: &[FabrikJoint]) -> Result<(), BatchError> {
        // A branch-free scan on all cores first (this runs on every batch);
        // the offending row is looked for only when there is one.
        let coords: &[f32] = bytemuck::cast_slice(items);
        let bad = |c: &[f32]| {
            c.iter().fold(false, |bad, v| {
                bad | v.is_nan() | (v.abs() > FABRIK_MAX_COORD)
            })
        };
        if !coords.par_chunks(1 << 15).any(bad) {
            return Ok(());
        }
        for (row, item) in items.iter().enumerate() {
            for (field, v) in [("position", item.position), ("target", item.target)] {
                if let Some(&value) = v.iter().find(|c| bad(std::slice::from_ref(c))) {
                    return Err(BatchError::ItemValue {
                        kernel: Self::NAME,
                        row,
                        field,
                        value,
                        max: FABRIK_MAX_COORD,
                    });
                }
            }
        }
        Ok(())
    }

    fn inputs_per_work(params: &FabrikParams) -> usize {
        params.joints as usize
    }

    fn outputs_per_work(params: &FabrikParams) -> usize {
        params.joints as usize
    }

    const CPU_DRIVER: &'static str = "simd-rayon";

    fn run_cpu_fast(
        params: &FabrikParams,
        table: &[FabrikLink],
        input: &[FabrikJoint],
        out: &mut [FabrikOut],
    ) -> Result<(), BatchError> {
        fabrik_simd_par(params, table, input, out);
        Ok(())
    }

    /// `fabrik.comp` is built for joint counts `JOINTS` = 2…16: that build
    /// solves plain simple chains fully unrolled, and only them, which
    /// keeps each variant's JIT on lavapipe to the unrolled solver; and
    /// for `LIMITED_JOINTS` = 2…8, a limited chain of that many joints
    /// ([`Topology::limited_chain_joints`], [`LIMITED_VARIANT_JOINTS`]). Trees,
    /// poles and longer limited chains run the plain build.
    fn variant(params: &FabrikParams, table: &[FabrikLink]) -> Option<(&'static str, u32)> {
        let t = Topology::new(params, table)?;
        if t.is_plain_chain() {
            return Some(("JOINTS", params.joints));
        }
        t.limited_chain_joints()
            .filter(|&j| j <= LIMITED_VARIANT_JOINTS)
            .map(|j| ("LIMITED_JOINTS", j as u32))
    }

    /// Relative to the coordinates' magnitude (at least 1): floats carry a
    /// relative error, and rigs come in metres or centimetres.
    fn tolerance() -> f32 {
        1e-4
    }

    /// Largest coordinate difference over `max(1, largest |coordinate|)`;
    /// infinite when the iteration counts differ.
    fn difference(a: &FabrikOut, b: &FabrikOut) -> f32 {
        if a.iterations != b.iterations {
            return f32::INFINITY;
        }
        let mut scale = 1.0f32;
        let mut worst = 0.0f32;
        for k in 0..3 {
            scale = scale.max(a.position[k].abs()).max(b.position[k].abs());
            let d = (a.position[k] - b.position[k]).abs();
            worst = if d > worst || d.is_nan() { d } else { worst };
        }
        worst / scale
    }

    fn eval(
        params: &FabrikParams,
        table: &[FabrikLink],
        input: &[FabrikJoint],
        out: &mut [FabrikOut],
    ) {
        let Some(t) = Topology::new(params, table) else {
            return reject(input, out);
        };
        let mut w = Work::<f32, MAXJ>::new();
        for (i, row) in input.iter().take(t.joints).enumerate() {
            [w.px[i], w.py[i], w.pz[i]] = row.position;
            [w.tx[i], w.ty[i], w.tz[i]] = row.target;
        }
        let rows = out.len().min(t.joints);
        solve(&t, params, &mut w, &mut &mut out[..rows]);
    }
}

/// Solves consecutive items a block at a time (`K` groups `G` of lanes; a
/// short last block repeats its last item in the spare lanes and drops
/// their results). `N` is the joint capacity of the state: `S::joints()`
/// for [`SimpleChain`], [`FABRIK_MAX_JOINTS`] for a [`Topology`].
///
/// # Safety
/// The CPU must run `G`'s instructions ([`Lanes`] need nothing beyond the
/// target's baseline; `x86::Avx8` AVX2, `x86::Avx16` AVX-512F).
#[inline(always)]
unsafe fn simd_blocks<S: Shape, const N: usize, G: Group, const K: usize>(
    t: &S,
    params: &FabrikParams,
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) {
    let j = t.joints();
    let rows = Block::<G, K>::LANES * j;
    let mut w = Work::<Block<G, K>, N>::new();
    for (ib, ob) in items.chunks(rows).zip(out.chunks_mut(rows)) {
        let n = ib.len() / j;
        if n == 0 {
            continue;
        }
        // Joint by joint, a register group at a time; a short block
        // repeats its last chain. A full block's rows are indexed as they
        // are, which leaves LLVM no bound to check in the loads.
        for i in 0..j {
            for g in 0..K {
                if n == Block::<G, K>::LANES {
                    let ib = &ib[..rows];
                    let row = |l: usize| -> &[f32; 6] {
                        bytemuck::cast_ref(&ib[(g * G::WIDTH + l) * j + i])
                    };
                    load_joint(t, &mut w, i, g, row);
                } else {
                    let row = |l: usize| -> &[f32; 6] {
                        bytemuck::cast_ref(&ib[(g * G::WIDTH + l).min(n - 1) * j + i])
                    };
                    load_joint(t, &mut w, i, g, row);
                }
            }
        }
        let mut rows = BlockRows {
            out: ob,
            chains: n,
            joints: j,
        };
        solve(t, params, &mut w, &mut rows);
    }
}

/// Register group `g` of joint `i`'s position (and target, where the
/// shape reads it) from the group's rows.
#[inline(always)]
fn load_joint<'a, S: Shape, G: Group, const K: usize, const N: usize>(
    t: &S,
    w: &mut Work<Block<G, K>, N>,
    i: usize,
    g: usize,
    row: impl Fn(usize) -> &'a [f32; 6] + Copy,
) {
    load_group([&mut w.px[i], &mut w.py[i], &mut w.pz[i]], g, row, 0);
    if t.reads_target(i) {
        load_group([&mut w.tx[i], &mut w.ty[i], &mut w.tz[i]], g, row, 3);
    }
}

/// Sets register group `g` of `dst` to floats `at..at + 3` of the group's
/// rows (a [`FabrikJoint`] is six floats: position, target), through one
/// transposition of four floats per row, which stay inside the row.
#[inline(always)]
fn load_group<'a, G: Group, const K: usize>(
    dst: [&mut Block<G, K>; 3],
    g: usize,
    row: impl Fn(usize) -> &'a [f32; 6],
    at: usize,
) {
    let start = at.min(2);
    let regs = G::rows_to_lanes(|l| {
        let r = row(l);
        [r[start], r[start + 1], r[start + 2], r[start + 3]]
    });
    for (k, d) in dst.into_iter().enumerate() {
        d.groups_mut()[g] = regs[at - start + k];
    }
}

/// [`simd_blocks`] compiled for AVX2 and FMA: `K` 8-lane registers per
/// value, `8 K` chains per block (FMA only where the scalar path fuses too:
/// rounding stays that of the scalar path).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn simd_blocks_avx2<S: Shape, const N: usize, const K: usize>(
    t: &S,
    params: &FabrikParams,
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) {
    // SAFETY: the caller guarantees AVX2 and FMA.
    unsafe { simd_blocks::<S, N, x86::Avx8, K>(t, params, items, out) }
}

/// [`simd_blocks`] compiled for AVX-512: four 16-lane registers per value,
/// 64 chains per block.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn simd_blocks_avx512<S: Shape, const N: usize>(
    t: &S,
    params: &FabrikParams,
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) {
    // SAFETY: the caller guarantees AVX-512F.
    unsafe { simd_blocks::<S, N, x86::Avx16, GROUPS>(t, params, items, out) }
}

/// The widest build of `simd_blocks` this CPU runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdBuild {
    /// 16-lane registers.
    Avx512,
    /// 8-lane registers (AVX2 and FMA).
    Avx2,
    /// The baseline target's code for 32-lane blocks.
    Baseline,
}

/// Which build [`fabrik_simd`] runs here; `CROQUIS_SIMD=avx2|baseline`
/// (read once per process) caps it, to compare builds or to rule one out.
pub fn simd_build() -> SimdBuild {
    static BUILD: std::sync::OnceLock<SimdBuild> = std::sync::OnceLock::new();
    *BUILD.get_or_init(|| {
        let cap = std::env::var("CROQUIS_SIMD").unwrap_or_default();
        let allowed = match cap.as_str() {
            "baseline" => &[SimdBuild::Baseline][..],
            "avx2" => &[SimdBuild::Avx2, SimdBuild::Baseline],
            _ => &[SimdBuild::Avx512, SimdBuild::Avx2, SimdBuild::Baseline],
        };
        allowed
            .iter()
            .copied()
            .find(|b| b.supported())
            .unwrap_or(SimdBuild::Baseline)
    })
}

impl SimdBuild {
    /// Whether this CPU can run the build.
    pub fn supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            SimdBuild::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            SimdBuild::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            SimdBuild::Baseline => true,
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// [`simd_blocks`] for one shape in `build`, which must be
/// [supported](SimdBuild::supported) (an unsupported one runs the
/// baseline); `AVX2_GROUPS` register groups per block in the AVX2 build
/// ([`PLAIN_GROUPS`] for a plain chain, else [`GROUPS`]).
fn simd_shape<S: Shape, const N: usize, const AVX2_GROUPS: usize>(
    t: &S,
    params: &FabrikParams,
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
    build: SimdBuild,
) {
    match build {
        // SAFETY: AVX-512F support is checked at run time.
        #[cfg(target_arch = "x86_64")]
        SimdBuild::Avx512 if build.supported() => unsafe {
            simd_blocks_avx512::<S, N>(t, params, items, out)
        },
        // SAFETY: AVX2 support is checked at run time.
        #[cfg(target_arch = "x86_64")]
        SimdBuild::Avx2 if build.supported() => unsafe {
            simd_blocks_avx2::<S, N, AVX2_GROUPS>(t, params, items, out)
        },
        // SAFETY: `Lanes` run the target's baseline instructions.
        _ => unsafe { simd_blocks::<S, N, Lanes<8>, GROUPS>(t, params, items, out) },
    }
}

/// `simd_shape::<SimpleChain<J>, J, PLAIN_GROUPS>` for `$j` = J in 2..=16,
/// else `$other`.
/// Longer plain chains run the table-driven kernel: each size here is four
/// specialised passes in three builds, and sizes past 16 cost compile minutes
/// for chains no rig of ours has (a CMU spine and arm is 10).
macro_rules! simple_chain_blocks {
    ($j:expr, $other:expr, $params:ident, $items:ident, $out:ident, $build:ident) => {
        simple_chain_blocks!(@arms $j, $other, $params, $items, $out, $build;
            2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    };
    (@arms $j:expr, $other:expr, $params:ident, $items:ident, $out:ident, $build:ident;
     $($n:literal)*) => {
        match $j {
            $($n => simd_shape::<SimpleChain<$n>, $n, PLAIN_GROUPS>(
                &SimpleChain::<$n>, $params, $items, $out, $build),)*
            _ => $other,
        }
    };
}

/// The dispatch rule of the SIMD drivers: a plain simple chain (joint
/// `i`'s parent is `i − 1`, one effector at the end, no bend-plane joint)
/// runs the block kernel specialised for its joint count (constant loop
/// bounds, the plain passes, no table reads); any other shape (trees with
/// sub-bases, bend planes) runs the same solver reading the topology
/// tables at run time.
fn simd_dispatch(
    t: &Topology,
    params: &FabrikParams,
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
    build: SimdBuild,
) {
    if t.is_plain_chain() {
        simple_chain_blocks!(
            t.joints,
            simd_shape::<Topology, MAXJ, GROUPS>(t, params, items, out, build),
            params,
            items,
            out,
            build
        )
    } else {
        simd_shape::<Topology, MAXJ, GROUPS>(t, params, items, out, build)
    }
}

/// The FABRIK batch on one thread, a block of chains per step (lanes
/// across chains, blocked structure of arrays; see `simd_dispatch` for
/// which shapes get the specialised block kernel); bit-identical to
/// `CpuRunner::Seq`.
pub fn fabrik_simd(
    params: &FabrikParams,
    table: &[FabrikLink],
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) -> Result<(), BatchError> {
    fabrik_simd_in(simd_build(), params, table, items, out)
}

/// [`fabrik_simd`] in a chosen build, to compare builds in one process; an
/// unsupported build runs the baseline.
pub fn fabrik_simd_in(
    build: SimdBuild,
    params: &FabrikParams,
    table: &[FabrikLink],
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) -> Result<(), BatchError> {
    validate::<Fabrik>(params, table, items, out.len())?;
    match Topology::new(params, table) {
        Some(t) => simd_dispatch(&t, params, items, out, build),
        None => reject(items, out),
    }
    Ok(())
}

/// Items per rayon task in [`fabrik_simd_par`]: enough blocks to amortise
/// the task (16 of the widest build), few enough to balance two cores on a
/// 240-frame edit.
const PAR_ITEMS: usize = 1024;

/// [`fabrik_simd`] with rayon over groups of blocks, on a batch that
/// already passed [`validate`]; same results. The kernel's fastest CPU
/// driver ([`Kernel::run_cpu_fast`]).
fn fabrik_simd_par(
    params: &FabrikParams,
    table: &[FabrikLink],
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
) {
    let Some(t) = Topology::new(params, table) else {
        return reject(items, out);
    };
    let rows = PAR_ITEMS * t.joints;
    let build = simd_build();
    items
        .par_chunks(rows)
        .zip(out.par_chunks_mut(rows))
        .for_each(|(i, o)| simd_dispatch(&t, params, i, o, build));
}
