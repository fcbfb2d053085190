//! Restarts of a limited FABRIK solve from other start poses.
//!
//! FABRIK with joint limits has no global search: a chain can stall
//! against a limit on the way to a target its limits allow (measured on
//! random limited chains: 1 target in 13 with twisting cones, 1 in 7
//! without). A frame whose solve ran all its iterations without reaching
//! targets within its reach is solved again: first from a neighbouring
//! frame's solve that reached (a stalled stretch of an edit is entered
//! from both ends, one frame per round, which keeps the frames of an edit
//! alike), then from the pose a search in the limits' own coordinates
//! finds ([`crate::tools::fabrik_search`]: a limb's hinge angles, cone
//! tilts and rolls, started from the stalled solve, the input pose and the
//! fixed start poses), then from those fixed start poses themselves, which
//! spread the limited bones over their limits — each hinge at a point of
//! its arc, each cone's bone at its rest direction or tilted to one side.
//!
//! A start pose changes the input rows only: the limited bones' new
//! directions, the joints below moved with them (every other bone keeps
//! its direction) and each limited joint's frame row turned by the minimal
//! rotation of the bone into it, as the kernel turns frames. A solve from
//! there keeps the limits *as measured from the start pose*: its frames
//! have come the long way round, and differ from the input's frames turned
//! straight onto the solved bones by a roll about each bone. That roll is
//! a twist of the bone above (a thigh turned in its hip), which a cone
//! limits (or forbids, without a twist). So a restart is kept only when
//! the solved pose also keeps every limit measured from the input pose,
//! as the read-back into rotations measures it
//! ([`crate::tools::fabrik::pose_from_positions`]); then it reads back
//! like any solve. The first start that reaches its targets and keeps the
//! limits wins; when none does, the solve from the input pose stays (the
//! pose nearest the animator's).
//!
//! Only the frames that need it run again, batched per start through the
//! same [`Runner`], so every backend restarts alike.

use crate::tools::fabrik_search::Limb;
use croquis_reference::kernel::{Ran, RunError, Runner};
use croquis_reference::kernels::fabrik::{
    hinge_twist, limit_frame_basis, limited_direction, Fabrik,
};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_BAD_BATCH, FABRIK_MAX_JOINTS,
    FABRIK_ROOT, LINK_CONE, LINK_EFFECTOR, LINK_HINGE,
};
use glam::{DVec3, Quat, Vec3};
use std::f32::consts::TAU;

/// Restarts a solve tries by default: all the start poses defined.
pub const DEFAULT_RESTARTS: u32 = 5;
/// Start poses defined (fixed start `i` uses the `i`-th of each list).
pub const MAX_RESTARTS: u32 = 5;

/// Where fixed start `i` puts each hinge's bone, as a fraction of
/// its arc from min to max: the middle first, then either side.
const HINGE_AT: [f32; 5] = [0.5, 0.2, 0.8, 0.35, 0.65];
/// How fixed start `i` tilts each cone's bone from its rest direction, as a
/// fraction of the cone's angle (sign: which way) and about which frame
/// vector (`false`: the axis row, `true`: square to it and the rest).
const CONE_TILT: [(f32, bool); 5] = [
    (0.0, false),
    (0.6, false),
    (-0.6, false),
    (0.6, true),
    (-0.6, true),
];

/// Largest angle (radians, 0.05°) by which a restarted solve's bone may
/// lie outside a limit measured from the input pose: half the 0.1° the
/// solve keeps, as this measure and a checker's differ by rounding.
const MAX_EXCESS: f32 = 8.727e-4;

/// Runs `items` through `runner` into `out`, then restarts every work item
/// that ran all its iterations short of targets within its reach: from a
/// neighbouring work item's solve in the same frame sequence (`sequences`:
/// their lengths, in order; none: every item alone), then from up to
/// a search in the limits' coordinates (from the stalled solve, the input
/// pose and the first `restarts` fixed start poses), then from up to
/// `restarts` fixed starts (at most [`MAX_RESTARTS`]; 0: no restart at
/// all), keeping the first restart that reaches its targets and keeps the
/// limits measured from the input;
/// nothing restarts without a limited joint in `links` or with a zero
/// tolerance (no solve converges then). Returns where the first solve ran
/// and how many work items kept a restart.
pub fn run_with_restarts<R: Runner>(
    runner: &mut R,
    params: &FabrikParams,
    links: &[FabrikLink],
    items: &[FabrikJoint],
    restarts: u32,
    sequences: &[usize],
    out: &mut [FabrikOut],
) -> Result<(Ran, usize), RunError> {
    let ran = runner.run::<Fabrik>(params, links, items, out)?;
    let stride = links.len();
    if !links.iter().any(limited) || params.tolerance <= 0.0 || stride == 0 {
        return Ok((ran, 0));
    }
    let lane = |w: usize| w * stride..(w + 1) * stride;
    let lanes = items.len() / stride;
    // Work items at their targets (a neighbour to start from).
    let mut done: Vec<bool> = (0..lanes)
        .map(|w| {
            let solved = &out[lane(w)];
            solved[0].iterations != FABRIK_BAD_BATCH
                && reached(params, links, &items[lane(w)], solved)
        })
        .collect();
    let mut left: Vec<usize> = (0..lanes)
        .filter(|&w| {
            let it = out[lane(w)][0].iterations;
            !done[w] && it != 0 && it != FABRIK_BAD_BATCH && within_reach(links, &items[lane(w)])
        })
        .collect();
    let mut kept = 0;
    let mut tries = Vec::new();
    // Neighbours first: a stalled frame next to one that reached starts
    // from that solve, one frame further into a stalled stretch per round.
    let rounds = if restarts == 0 { 0 } else { MAX_WARM_ROUNDS };
    for _ in 0..rounds {
        tries.clear();
        tries.extend(left.iter().filter_map(|&w| {
            let next = (w + 1 < lanes && same_sequence(sequences, w, w + 1)).then_some(w + 1);
            let prev = (w > 0 && same_sequence(sequences, w - 1, w)).then(|| w - 1);
            prev.into_iter()
                .chain(next)
                .find(|&n| done[n])
                .map(|n| (w, Origin::Neighbour(n)))
        }));
        let won = restart_round(runner, params, links, items, out, &tries, &[], &mut done)?;
        kept += won;
        left.retain(|&w| !done[w]);
        if won == 0 {
            break;
        }
    }
    if restarts > 0 && !left.is_empty() {
        let starts = restarts.min(MAX_RESTARTS) as usize;
        kept += search_round(runner, params, links, items, out, &left, starts, &mut done)?;
        left.retain(|&w| !done[w]);
    }
    for i in 0..restarts.min(MAX_RESTARTS) as usize {
        if left.is_empty() {
            break;
        }
        tries.clear();
        tries.extend(left.iter().map(|&w| (w, Origin::Fixed(i))));
        kept += restart_round(runner, params, links, items, out, &tries, &[], &mut done)?;
        left.retain(|&w| !done[w]);
    }
    Ok((ran, kept))
}

/// Most rounds of neighbour starts: how far into a stalled stretch of
/// frames a neighbour's solve is carried from each end.
const MAX_WARM_ROUNDS: u32 = 16;

/// Work items `a` and `b` (`a < b`) in the same frame sequence of
/// `sequences` (their lengths, in order; none: every item alone).
fn same_sequence(sequences: &[usize], a: usize, b: usize) -> bool {
    let mut end = 0;
    for &n in sequences {
        end += n;
        if a < end {
            return b < end;
        }
    }
    false
}

/// Which start a restart of a work item takes.
#[derive(Clone, Copy)]
enum Origin {
    /// The solve of this neighbouring work item.
    Neighbour(usize),
    /// Fixed start `i` (0-based).
    Fixed(usize),
    /// Work item `i` of the poses a search found.
    Searched(usize),
}

/// One batch of restarts `(work item, start)` (`searched`: the poses
/// [`Origin::Searched`] names, a work item each). Keeps each restart that
/// reaches its targets and keeps the limits measured from the input,
/// setting its `done` flag; returns how many.
#[allow(clippy::too_many_arguments)]
fn restart_round<R: Runner>(
    runner: &mut R,
    params: &FabrikParams,
    links: &[FabrikLink],
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
    tries: &[(usize, Origin)],
    searched: &[FabrikOut],
    done: &mut [bool],
) -> Result<usize, RunError> {
    if tries.is_empty() {
        return Ok(0);
    }
    let stride = links.len();
    let lane = |w: usize| w * stride..(w + 1) * stride;
    let mut rows = Vec::with_capacity(tries.len() * stride);
    for &(w, origin) in tries {
        let start = match origin {
            Origin::Neighbour(n) => Start::Like(&out[lane(n)]),
            Origin::Fixed(i) => Start::Fixed(i),
            Origin::Searched(i) => Start::Like(&searched[lane(i)]),
        };
        start_rows(links, &items[lane(w)], start, &mut rows);
    }
    let mut outs = vec![FabrikOut::default(); rows.len()];
    runner.run::<Fabrik>(params, links, &rows, &mut outs)?;
    let mut won = 0;
    for (n, &(w, _)) in tries.iter().enumerate() {
        let solved = &outs[lane(n)];
        if reached(params, links, &rows[lane(n)], solved)
            && keeps_limits(links, &items[lane(w)], solved)
        {
            out[lane(w)].copy_from_slice(solved);
            done[w] = true;
            won += 1;
        }
    }
    Ok(won)
}

/// The stalled work items `left` searched in their limits' coordinates
/// ([`Limb::search`]) from their stalled solve, their input pose and the
/// first `starts` fixed start poses, until a search brings the effectors
/// onto their targets in a pose that keeps the limits; those found run
/// from that pose, in one batch ([`restart_round`]). Returns how many
/// were kept.
#[allow(clippy::too_many_arguments)]
fn search_round<R: Runner>(
    runner: &mut R,
    params: &FabrikParams,
    links: &[FabrikLink],
    items: &[FabrikJoint],
    out: &mut [FabrikOut],
    left: &[usize],
    starts: usize,
    done: &mut [bool],
) -> Result<usize, RunError> {
    let stride = links.len();
    let lane = |w: usize| w * stride..(w + 1) * stride;
    let (mut tries, mut searched) = (Vec::new(), Vec::new());
    let (mut at, mut fixed) = (vec![DVec3::ZERO; stride], Vec::new());
    let mut found = vec![FabrikOut::default(); stride];
    for &w in left {
        let rows = &items[lane(w)];
        let Some(mut limb) = Limb::new(links, rows) else {
            continue;
        };
        // Half the kernel's tolerance: the pose is rounded to f32 after.
        let tol = 0.5 * f64::from(params.tolerance) * limb.reach();
        for start in 0..2 + starts {
            let pose = match start {
                0 => points(out[lane(w)].iter().map(|o| o.position)),
                1 => points(rows.iter().map(|r| r.position)),
                i => {
                    fixed.clear();
                    start_rows(links, rows, Start::Fixed(i - 2), &mut fixed);
                    points(fixed.iter().map(|r| r.position))
                }
            };
            let Some(mut x) = limb.start(&pose) else {
                continue;
            };
            if !limb.search(&mut x, tol, &mut at) {
                continue;
            }
            found.copy_from_slice(&out[lane(w)]);
            for (o, p) in found.iter_mut().zip(&at) {
                o.position = p.as_vec3().to_array();
            }
            if reached(params, links, rows, &found) && keeps_limits(links, rows, &found) {
                tries.push((w, Origin::Searched(tries.len())));
                searched.extend_from_slice(&found);
                break;
            }
        }
    }
    restart_round(runner, params, links, items, out, &tries, &searched, done)
}

/// `positions` in f64.
fn points(positions: impl Iterator<Item = [f32; 3]>) -> Vec<DVec3> {
    positions.map(|p| Vec3::from(p).as_dvec3()).collect()
}

/// Every limited bone of a solved work item (`out`) inside its limit in
/// the frame of its input rows (`rows`) turned straight onto the solved
/// bone into the joint, and rolled as the cone above a hinge lets it
/// ([`hinge_twist`]): how the solved positions read back into rotations.
fn keeps_limits(links: &[FabrikLink], rows: &[FabrikJoint], out: &[FabrikOut]) -> bool {
    let at = |i: usize| Vec3::from(rows[i].position);
    let now = |i: usize| Vec3::from(out[i].position);
    links.iter().enumerate().all(|(k, link)| {
        let Some(c) = first_child(links, k).filter(|_| limited(link)) else {
            return true;
        };
        let f = &rows[link.frame as usize];
        let (mut r, mut h) = frame(Vec3::from(f.position), Vec3::from(f.target));
        let Some(d) = (now(c) - now(k)).try_normalize() else {
            return true;
        };
        let p = link.parent as usize;
        if p < k {
            let into = (at(k) - at(p)).try_normalize();
            let Some((u, v)) = into.zip((now(k) - now(p)).try_normalize()) else {
                return true;
            };
            let turn = Quat::from_rotation_arc(u, v);
            (r, h) = (turn * r, turn * h);
            let cone = &links[p];
            let twists =
                cone.flags & LINK_CONE != 0 && (cone.limit[2] != 0.0 || cone.limit[3] != 0.0);
            if link.flags & LINK_HINGE != 0 && twists {
                let (cos, sin) = hinge_twist(d.to_array(), v.to_array(), h.to_array(), cone);
                let roll = Quat::from_axis_angle(v, sin.atan2(cos));
                (r, h) = (roll * r, roll * h);
            }
        }
        let e = limited_direction(link, d.to_array(), r.to_array(), h.to_array());
        d.angle_between(Vec3::from(e)) <= MAX_EXCESS
    })
}

/// A joint with a hinge or cone limit.
fn limited(link: &FabrikLink) -> bool {
    link.flags & (LINK_HINGE | LINK_CONE) != 0
}

/// The first child of joint `k` in `links`: the bone its limit bounds.
fn first_child(links: &[FabrikLink], k: usize) -> Option<usize> {
    (k + 1..links.len()).find(|&c| links[c].parent as usize == k)
}

/// Every effector of one work item within `tolerance × reach` of its
/// target, as the kernel tests it (reach: the summed bone lengths of the
/// rows the solve started from).
fn reached(
    params: &FabrikParams,
    links: &[FabrikLink],
    rows: &[FabrikJoint],
    out: &[FabrikOut],
) -> bool {
    let at = |i: usize| Vec3::from(rows[i].position);
    let reach: f32 = links
        .iter()
        .enumerate()
        .filter(|(_, l)| l.parent != FABRIK_ROOT)
        .map(|(i, l)| at(i).distance(at(l.parent as usize)))
        .sum();
    let tol = params.tolerance * reach;
    links.iter().enumerate().all(|(i, l)| {
        l.flags & LINK_EFFECTOR == 0
            || Vec3::from(out[i].position).distance_squared(Vec3::from(rows[i].target)) <= tol * tol
    })
}

/// Every effector's target within reach of its root (the summed bone
/// lengths between them): a target beyond it no start pose reaches, so
/// its frame is not restarted.
fn within_reach(links: &[FabrikLink], rows: &[FabrikJoint]) -> bool {
    let at = |i: usize| Vec3::from(rows[i].position);
    links.iter().enumerate().all(|(e, l)| {
        if l.flags & LINK_EFFECTOR == 0 {
            return true;
        }
        let (mut k, mut path) = (e, 0.0f32);
        // Parents come before their children (checked at the seam), so
        // the walk ends within `links.len()` steps.
        while let Some(p) = Some(links[k].parent as usize).filter(|&p| p < k) {
            path += at(k).distance(at(p));
            k = p;
        }
        at(k).distance(Vec3::from(rows[e].target)) <= path
    })
}

/// Appends to `out` the rows of one work item (`rows`, table `links`)
/// moved to `start` (copied as they are for an unknown fixed start): each
/// bone turned onto its start direction (for a fixed start, only the
/// limited bones, in their joints' frames as the bone into each has
/// turned), everything below it carried along, and each limited joint's
/// frame row turned with the bone into it.
fn start_rows(
    links: &[FabrikLink],
    rows: &[FabrikJoint],
    start: Start<'_>,
    out: &mut Vec<FabrikJoint>,
) {
    let first = out.len();
    out.extend_from_slice(rows);
    // The rotation each joint's incoming bone has turned by. Joints per
    // item are at most FABRIK_MAX_JOINTS (a longer batch is flagged bad by
    // the first solve and never restarted).
    let mut turn = [Quat::IDENTITY; FABRIK_MAX_JOINTS as usize];
    if matches!(start, Start::Fixed(i) if i >= HINGE_AT.len()) || links.len() > turn.len() {
        return;
    }
    let at = |k: usize| Vec3::from(rows[k].position);
    for c in 0..links.len() {
        let p = links[c].parent;
        if p == FABRIK_ROOT || p as usize >= c {
            continue;
        }
        let p = p as usize;
        let bone = at(c) - at(p);
        let len = bone.length();
        let was = bone.try_normalize().unwrap_or(Vec3::Y);
        let limit = &links[p];
        let dir = match start {
            Start::Fixed(i) if limited(limit) && first_child(links, p) == Some(c) => {
                let f = &rows[limit.frame as usize];
                let (r, h) = frame(
                    turn[p] * Vec3::from(f.position),
                    turn[p] * Vec3::from(f.target),
                );
                restart_dir(limit, r, h, i)
            }
            Start::Fixed(_) => was,
            Start::Like(solved) => {
                let bone = Vec3::from(solved[c].position) - Vec3::from(solved[p].position);
                bone.try_normalize().unwrap_or(was)
            }
        };
        turn[c] = Quat::from_rotation_arc(was, dir);
        let moved = Vec3::from(out[first + p].position) + dir * len;
        out[first + c].position = moved.to_array();
    }
    for (k, l) in links.iter().enumerate() {
        if limited(l) {
            let f = &mut out[first + l.frame as usize];
            f.position = (turn[k] * Vec3::from(f.position)).to_array();
            f.target = (turn[k] * Vec3::from(f.target)).to_array();
        }
    }
}

/// Where a restart starts from.
#[derive(Clone, Copy)]
enum Start<'a> {
    /// Fixed start `i` (0-based) of [`HINGE_AT`] and [`CONE_TILT`].
    Fixed(usize),
    /// Every bone along its direction in another frame's solve (a
    /// neighbouring frame that reached its targets).
    Like(&'a [FabrikOut]),
}

/// The orthonormal frame of a frame row, as the kernel makes it.
fn frame(r: Vec3, h: Vec3) -> (Vec3, Vec3) {
    let (r, h) = limit_frame_basis(r.to_array(), h.to_array());
    (Vec3::from(r), Vec3::from(h))
}

/// The direction restart `i` (0-based) gives the bone out of a limited
/// joint in its frame `(r, h)`.
fn restart_dir(link: &FabrikLink, r: Vec3, h: Vec3, i: usize) -> Vec3 {
    let [c0, s0, c1, s1] = link.limit;
    if link.flags & LINK_HINGE != 0 {
        let min = s0.atan2(c0);
        let mut max = s1.atan2(c1);
        if max < min {
            max += TAU;
        }
        let a = min + HINGE_AT[i] * (max - min);
        return Quat::from_axis_angle(h, a) * r;
    }
    let (share, square) = CONE_TILT[i];
    let axis = if square { h.cross(r) } else { h };
    Quat::from_axis_angle(axis, share * s0.atan2(c0)) * r
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;
    use croquis_reference::kernel::CpuRunner;

    /// A straight arm up +Y from the origin: a shoulder cone of `cone`
    /// radians twisting by `twist` at joint 0, an elbow hinge on `0…hinge`
    /// radians about +Z at joint 1 (1 from the shoulder), the wrist (joint
    /// 2, `forearm` from the elbow) aimed at `target`; frame rows 3 and 4.
    pub(crate) fn arm_aimed(
        cone: f64,
        twist: f64,
        hinge: f64,
        forearm: f32,
        target: [f32; 3],
    ) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        let links = vec![
            FabrikLink::cone(FABRIK_ROOT, 3, cone).with_twist(twist),
            FabrikLink::hinge(0, 4, 0.0, hinge),
            FabrikLink::new(1, LINK_EFFECTOR),
            FabrikLink::new(FABRIK_ROOT, 0),
            FabrikLink::new(FABRIK_ROOT, 0),
        ];
        let row = |p: [f32; 3], t: [f32; 3]| FabrikJoint {
            position: p,
            target: t,
        };
        let rows = vec![
            row([0.0; 3], target),
            row([0.0, 1.0, 0.0], target),
            row([0.0, 1.0 + forearm, 0.0], target),
            row([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            row([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ];
        (links, rows)
    }

    /// A cone then a hinge ([`arm_aimed`]), its wrist aimed out of reach
    /// of its limits.
    fn arm() -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        arm_aimed(0.5, 0.0, 2.5, 1.0, [0.3, 1.2, 0.1])
    }

    #[test]
    fn a_start_keeps_bone_lengths_and_puts_a_hinge_on_its_arc() {
        let (links, rows) = arm();
        for (start, share) in HINGE_AT.iter().enumerate() {
            let mut out = Vec::new();
            start_rows(&links, &rows, Start::Fixed(start), &mut out);
            let p = |k: usize| Vec3::from(out[k].position);
            assert!((p(1).distance(p(0)) - 1.0).abs() < 1e-6);
            assert!((p(2).distance(p(1)) - 1.0).abs() < 1e-6);
            // The hinge's bone lies in its plane, at its share of the arc.
            let (r, h) = (Vec3::from(out[4].position), Vec3::from(out[4].target));
            let d = (p(2) - p(1)).normalize();
            assert!(d.dot(h).abs() < 1e-5, "start {start}: off the hinge plane");
            let angle = d.dot(h.cross(r)).atan2(d.dot(r));
            let want = share * 2.5;
            assert!(
                (angle - want).abs() < 1e-4,
                "start {start}: {angle} vs {want}"
            );
        }
    }

    #[test]
    fn an_unknown_start_changes_nothing_and_a_solve_is_copied_bone_by_bone() {
        let (links, rows) = arm();
        let mut out = Vec::new();
        start_rows(&links, &rows, Start::Fixed(HINGE_AT.len()), &mut out);
        assert_eq!(out, rows);
        // A neighbour's solve moved along: its bone directions, this root.
        let solved: Vec<FabrikOut> = [
            [5.0, 0.0, 0.0],
            [5.0, 0.0, 1.0],
            [6.0, 0.0, 1.0],
            [0.0; 3],
            [0.0; 3],
        ]
        .map(|p| FabrikOut {
            position: p,
            ..FabrikOut::default()
        })
        .to_vec();
        out.clear();
        start_rows(&links, &rows, Start::Like(&solved), &mut out);
        let p = |k: usize| Vec3::from(out[k].position);
        assert_eq!(
            [p(0), p(1), p(2)],
            [Vec3::ZERO, Vec3::Z, Vec3::new(1.0, 0.0, 1.0)]
        );
        // The cone's frame row is the root's (unturned); the hinge's turned
        // with the bone into it, +Y onto +Z.
        assert_eq!(out[3], rows[3]);
        assert!(Vec3::from(out[4].position).abs_diff_eq(Vec3::Z, 1e-6));
    }

    /// Batch parameters for [`arm`]: one iteration, `tolerance`.
    fn params(tolerance: f32) -> FabrikParams {
        FabrikParams {
            joints: 5,
            max_iterations: 1,
            tolerance,
            flags: 0,
        }
    }

    /// The CPU reference, counting its runs.
    struct Counting(usize);

    impl Runner for Counting {
        fn run<K: croquis_reference::kernel::Kernel>(
            &mut self,
            params: &K::Params,
            table: &[K::Table],
            items: &[K::Item],
            out: &mut [K::Out],
        ) -> Result<Ran, RunError> {
            self.0 += 1;
            CpuRunner::Seq.run::<K>(params, table, items, out)
        }
    }

    #[test]
    fn a_stalled_frame_restarts_unless_its_target_is_beyond_reach() {
        let (links, mut rows) = arm();
        let params = params(1e-6);
        let mut out = vec![FabrikOut::default(); rows.len()];
        let mut runner = Counting(0);
        run_with_restarts(&mut runner, &params, &links, &rows, 2, &[], &mut out).unwrap();
        assert_eq!(runner.0, 3, "one iteration does not reach: two restarts");
        for r in &mut rows[..3] {
            r.target = [0.0, 2.5, 0.0];
        }
        let mut runner = Counting(0);
        let (_, kept) =
            run_with_restarts(&mut runner, &params, &links, &rows, 2, &[], &mut out).unwrap();
        assert_eq!((runner.0, kept), (1, 0), "beyond reach");
    }

    #[test]
    fn neighbours_are_taken_within_a_sequence_only() {
        assert!(same_sequence(&[2, 3], 0, 1));
        assert!(!same_sequence(&[2, 3], 1, 2), "across two plans");
        assert!(same_sequence(&[2, 3], 3, 4));
        assert!(!same_sequence(&[2, 3], 4, 5), "past the last");
        assert!(!same_sequence(&[], 0, 1), "every item alone");
    }

    #[test]
    fn nothing_restarts_without_limits_or_tolerance() {
        let (links, rows) = arm();
        let plain: Vec<FabrikLink> = links
            .iter()
            .map(|l| FabrikLink::new(l.parent, l.flags & LINK_EFFECTOR))
            .collect();
        let mut params = params(1e-4);
        let mut out = vec![FabrikOut::default(); rows.len()];
        let mut runner = Counting(0);
        run_with_restarts(&mut runner, &params, &plain, &rows, 5, &[], &mut out).unwrap();
        assert_eq!(runner.0, 1, "no limits");
        params.tolerance = 0.0;
        let mut runner = Counting(0);
        run_with_restarts(&mut runner, &params, &links, &rows, 5, &[], &mut out).unwrap();
        assert_eq!(runner.0, 1, "no tolerance");
    }
}
