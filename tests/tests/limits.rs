//! Joint limits in the FABRIK kernel: properties on ≥ 10⁵ seeded chains
//! with random hinges and cones (no output outside a limit by more than
//! 0.1°, bone lengths kept, reachable targets inside the limits reached),
//! CPU seq / SIMD / Vulkan agreement, and real CMU legs and arms.
//!
//! The checks measure angles with their own arithmetic (glam's
//! `Quat::from_rotation_arc` for the frame a limit turns with), not the
//! kernel's.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import::{self, ImportedScene};
use croquis_engine::model::clip::Clip;
use croquis_engine::model::limits::JointLimit;
use croquis_engine::model::pose::Pose;
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::chain::{ChainOptions, ChainStop, ChainTree};
use croquis_engine::tools::fabrik::{
    pose_from_positions, EffectorTargets, FabrikOptions, FabrikProblem,
};
use croquis_engine::tools::fabrik_restart::{run_with_restarts, DEFAULT_RESTARTS};
use croquis_engine::tools::limits;
use croquis_engine::Ran;
use croquis_reference::kernel::{CpuRunner, Kernel, Runner};
use croquis_reference::kernels::fabrik::{fabrik_simd, Fabrik};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_BAD_BATCH, FABRIK_ROOT, LINK_CONE,
    LINK_EFFECTOR, LINK_HINGE, LINK_POLE,
};
use croquis_tests::{assert_no_validation_messages, data_dir, gpu_engine, Pcg32};
use glam::{Quat, Vec3};

/// A limit of a random chain, angles in radians.
#[derive(Clone, Copy, Debug)]
enum Limit {
    Hinge {
        min: f32,
        max: f32,
    },
    /// `twist`: how far the hinge after it may roll about the bone.
    Cone {
        angle: f32,
        twist: f32,
    },
}

/// One batch of random limited chains sharing a shape: `j` joints, every
/// joint but the end limited, their frame rows after the joints.
struct Batch {
    j: usize,
    params: FabrikParams,
    links: Vec<FabrikLink>,
    items: Vec<FabrikJoint>,
    limits: Vec<Limit>,
    reach: Vec<f32>,
    reachable: Vec<bool>,
    /// Its cones twist.
    twisting: bool,
}

/// A unit vector square to `d`.
fn across(rng: &mut Pcg32, d: Vec3) -> Vec3 {
    loop {
        let v = rng.unit_vector();
        if let Some(u) = (v - d * v.dot(d)).try_normalize() {
            return u;
        }
    }
}

/// A direction inside `limit` in the frame `(r, h)`.
fn inside(rng: &mut Pcg32, limit: Limit, r: Vec3, h: Vec3) -> Vec3 {
    match limit {
        Limit::Hinge { min, max } => {
            let a = rng.range(min, max);
            Quat::from_axis_angle(h, a) * r
        }
        Limit::Cone { angle, .. } => {
            let a = rng.range(0.0, angle);
            let side = across(rng, r);
            Quat::from_axis_angle(side, a) * r
        }
    }
}

/// The frame `(r, h)` of a limited joint turned by the minimal rotation
/// from the bone's input direction `u` to its direction `v` now.
fn turned(r: Vec3, h: Vec3, u: Vec3, v: Vec3) -> (Vec3, Vec3) {
    let q = Quat::from_rotation_arc(u, v);
    (q * r, q * h)
}

/// Degrees by which bone direction `d` is outside `limit` in `(r, h)`.
fn violation(limit: Limit, d: Vec3, r: Vec3, h: Vec3) -> f32 {
    match limit {
        Limit::Hinge { min, max } => {
            let off_plane = d.dot(h).clamp(-1.0, 1.0).asin().abs();
            let b = h.cross(r);
            let a = d.dot(b).atan2(d.dot(r));
            // Angles equal modulo a turn: measure from the arc's middle.
            let mid = 0.5 * (min + max);
            let rel = (a - mid + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            let outside = (rel.abs() - 0.5 * (max - min)).max(0.0);
            off_plane.max(outside).to_degrees()
        }
        Limit::Cone { angle, .. } => (d.dot(r).clamp(-1.0, 1.0).acos() - angle)
            .max(0.0)
            .to_degrees(),
    }
}

/// How far the frame of hinge `k` may roll: its cone parent's twist (0
/// when `k` is no hinge or its parent no cone).
fn twist_into(limits: &[Limit], k: usize) -> f32 {
    match (k.checked_sub(1).map(|p| limits[p]), limits[k]) {
        (Some(Limit::Cone { twist, .. }), Limit::Hinge { .. }) => twist,
        _ => 0.0,
    }
}

/// Degrees by which bone direction `d` out of a hinge is outside it for
/// every roll within ±`twist` of its frame `(r, h)` about the unit bone `v`
/// into it: measured at the rolls (each side's two, clamped) that bring `d`
/// into the hinge's plane, solved here with trigonometry.
fn rolled_violation(limit: Limit, d: Vec3, r: Vec3, h: Vec3, v: Vec3, twist: f32) -> f32 {
    // h rolled by φ: h·d = a + b cos φ + c sin φ.
    let a = h.dot(v) * v.dot(d);
    let (b, c) = (h.dot(d) - a, v.cross(h).dot(d));
    let psi = c.atan2(b);
    let delta = (-a / b.hypot(c)).clamp(-1.0, 1.0).acos();
    [psi - delta, psi + delta, twist, -twist]
        .into_iter()
        .map(|phi| {
            let phi = (phi + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            let roll = Quat::from_axis_angle(v, phi.clamp(-twist, twist));
            violation(limit, d, roll * r, roll * h)
        })
        .fold(f32::INFINITY, f32::min)
}

/// `n` chains of `j` joints, bones 0.2…1, limits chosen per joint for the
/// whole batch (hinges −60°…0° to 30°…160°, cones 15°…120° with a twist
/// of 10°…90° when `twisting`, else none) with frames drawn per chain; the input pose and the
/// target pose (70 % of targets) both inside the limits (a hinge after a
/// twisting cone rolled within its twist), so those targets are
/// reachable; 30 % of the targets beyond the reach.
fn random_batch(j: usize, n: usize, seed: u64, twisting: bool) -> Batch {
    let mut rng = Pcg32::new(seed);
    // Twists and rolls draw from their own stream: with every twist at
    // zero the batch is the one drawn before twists were read.
    let mut twists = Pcg32::new(seed ^ 0x7715_7715);
    let limited = j - 1;
    let limits: Vec<Limit> = (0..limited)
        .map(|_| {
            if rng.range(0.0, 1.0) < 0.5 {
                Limit::Hinge {
                    min: rng.range(-60f32, 0.0).to_radians(),
                    max: rng.range(30f32, 160.0).to_radians(),
                }
            } else {
                Limit::Cone {
                    angle: rng.range(15f32, 120.0).to_radians(),
                    twist: if twisting {
                        twists.range(10f32, 90.0).to_radians()
                    } else {
                        0.0
                    },
                }
            }
        })
        .collect();
    let mut links = Vec::with_capacity(j + limited);
    for i in 0..j {
        let parent = if i == 0 { FABRIK_ROOT } else { i as u32 - 1 };
        let frame = (j + i) as u32;
        links.push(match limits.get(i) {
            Some(&Limit::Hinge { min, max }) => {
                FabrikLink::hinge(parent, frame, f64::from(min), f64::from(max))
            }
            Some(&Limit::Cone { angle, twist }) => {
                FabrikLink::cone(parent, frame, f64::from(angle)).with_twist(f64::from(twist))
            }
            None => FabrikLink::new(parent, LINK_EFFECTOR),
        });
    }
    links.extend((0..limited).map(|_| FabrikLink::new(FABRIK_ROOT, 0)));
    let mut items = Vec::with_capacity(n * links.len());
    let (mut reach, mut reachable) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let lens: Vec<f32> = (1..j).map(|_| rng.range(0.2, 1.0)).collect();
        // Input pose: each bone inside its limit; the frames around it.
        let root = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0);
        let mut frames = Vec::with_capacity(limited);
        let mut pts = vec![root];
        for (k, limit) in limits.iter().enumerate() {
            let d = rng.unit_vector();
            let (r, h) = match *limit {
                Limit::Hinge { min, max } => {
                    let h = across(&mut rng, d);
                    let a = rng.range(min, max);
                    (Quat::from_axis_angle(h, -a) * d, h)
                }
                Limit::Cone { angle, .. } => {
                    let side = across(&mut rng, d);
                    let r = Quat::from_axis_angle(side, rng.range(0.0, angle)) * d;
                    (r, across(&mut rng, r))
                }
            };
            // The input's bones must be the frames' own: bone k's
            // direction is d in the frame as it stands (the frames of
            // deeper joints are drawn in the input pose directly).
            frames.push((r, h));
            pts.push(pts[k] + d * lens[k]);
        }
        // Target pose: the same chain moved inside its limits, each frame
        // turned with the bone into its joint (and a hinge's rolled within
        // its cone parent's twist).
        let ok = rng.range(0.0, 1.0) < 0.7;
        let total: f32 = lens.iter().sum();
        let target = if ok {
            let mut p = root;
            let mut prev: Option<(Vec3, Vec3)> = None;
            for (k, limit) in limits.iter().enumerate() {
                let (mut r, mut h) = frames[k];
                if let Some((u, v)) = prev {
                    (r, h) = turned(r, h, u, v);
                    let twist = twist_into(&limits, k);
                    if twist > 0.0 {
                        let roll = Quat::from_axis_angle(v, twists.range(-twist, twist));
                        (r, h) = (roll * r, roll * h);
                    }
                }
                let d = inside(&mut rng, *limit, r, h);
                let u = (pts[k + 1] - pts[k]).normalize();
                prev = Some((u, d));
                p += d * lens[k];
            }
            p
        } else {
            root + rng.unit_vector() * total * rng.range(1.05, 2.0)
        };
        for q in &pts {
            items.push(FabrikJoint {
                position: q.to_array(),
                target: target.to_array(),
            });
        }
        for (r, h) in &frames {
            items.push(FabrikJoint {
                position: r.to_array(),
                target: h.to_array(),
            });
        }
        reach.push(total);
        reachable.push(ok);
    }
    Batch {
        j,
        params: FabrikParams {
            joints: links.len() as u32,
            max_iterations: 10,
            tolerance: 0.0,
            flags: 0,
        },
        links,
        items,
        limits,
        reach,
        reachable,
        twisting,
    }
}

/// 7 shapes × 15 000 chains = 105 000 chains.
const SHAPES: [usize; 7] = [2, 3, 4, 5, 6, 8, 12];
const PER_SHAPE: usize = 15_000;

fn batches() -> Vec<Batch> {
    SHAPES
        .iter()
        .flat_map(|&j| [false, true].map(|t| random_batch(j, PER_SHAPE, 7000 + j as u64, t)))
        .collect()
}

/// `1 + u · v` below which the bone into a limited joint has turned from
/// its input direction `u` to within 0.3° of a half turn: the minimal
/// rotation that carries the joint's frame is undefined there (the kernel
/// leaves the frame unturned, glam picks an axis), so the frame, and the
/// limit's angles, are not comparable.
const HALF_TURN: f32 = 1.5e-5;

/// Worst limit violation (degrees), bone-length error (× reach) of the
/// solved chains of `b`, and how many joints were not measured because the
/// bone into them turned by a half turn ([`HALF_TURN`]).
fn check(b: &Batch, out: &[FabrikOut]) -> (f32, f32, usize) {
    let stride = b.links.len();
    let (mut worst_angle, mut worst_len, mut singular) = (0.0f32, 0.0f32, 0);
    for (c, (rows, solved)) in b
        .items
        .chunks_exact(stride)
        .zip(out.chunks_exact(stride))
        .enumerate()
    {
        let at = |k: usize| Vec3::from(rows[k].position);
        let now = |k: usize| Vec3::from(solved[k].position);
        assert!(now(0) == at(0), "chain {c}: the root moved");
        for k in 0..b.j - 1 {
            let len = (at(k + 1) - at(k)).length();
            let err = ((now(k + 1) - now(k)).length() - len).abs() / b.reach[c];
            worst_len = worst_len.max(err);
            let f = b.j + k;
            let (mut r, mut h) = (at(f), Vec3::from(rows[f].target));
            let (mut den, mut v) = (2.0f32, Vec3::Y);
            if k > 0 {
                let u = (at(k) - at(k - 1)).normalize();
                v = (now(k) - now(k - 1)).normalize();
                den = 1.0 + u.dot(v);
                (r, h) = turned(r, h, u, v);
            }
            let d = (now(k + 1) - now(k)).normalize();
            if den < HALF_TURN {
                singular += 1;
                continue;
            }
            let twist = twist_into(&b.limits, k);
            let off = if twist > 0.0 {
                rolled_violation(b.limits[k], d, r, h, v, twist)
            } else {
                violation(b.limits[k], d, r, h)
            };
            worst_angle = worst_angle.max(off);
        }
    }
    (worst_angle, worst_len, singular)
}

#[test]
fn limits_hold_on_a_hundred_thousand_random_chains() {
    let (mut chains, mut worst_angle, mut worst_len) = (0, 0.0f32, 0.0f32);
    // [without twists, with], of the reachable targets: reached from the
    // input pose, reached after restarts.
    let (mut aimed, mut first, mut reached) = ([0; 2], [0; 2], [0; 2]);
    let (mut worst_miss, mut singular) = (0.0f32, 0);
    for mut b in batches() {
        b.params.max_iterations = 400;
        b.params.tolerance = 1e-4;
        let solve = |mut runner: CpuRunner, restarts: u32| {
            let mut out = vec![FabrikOut::default(); b.items.len()];
            run_with_restarts(
                &mut runner,
                &b.params,
                &b.links,
                &b.items,
                restarts,
                &[],
                &mut out,
            )
            .unwrap();
            out
        };
        let out = solve(CpuRunner::Fast, DEFAULT_RESTARTS);
        assert!(
            solve(CpuRunner::Seq, DEFAULT_RESTARTS) == out,
            "J={}: SIMD + rayon differ from seq",
            b.j
        );
        let unrestarted = solve(CpuRunner::Fast, 0);
        let (angle, len, half_turns) = check(&b, &out);
        singular += half_turns;
        assert!(angle <= 0.1, "J={}: a limit is broken by {angle}°", b.j);
        assert!(
            len <= 1e-5,
            "J={}: a bone length moved by {len} × reach",
            b.j
        );
        worst_angle = worst_angle.max(angle);
        worst_len = worst_len.max(len);
        let stride = b.links.len();
        let t = usize::from(b.twisting);
        let (mut shape_aimed, mut shape_reached) = (0, 0);
        let miss = |out: &[FabrikOut], c: usize| {
            let target = Vec3::from(b.items[c * stride].target);
            (Vec3::from(out[c * stride + b.j - 1].position) - target).length() / b.reach[c]
        };
        for c in (0..b.reach.len()).filter(|&c| b.reachable[c]) {
            shape_aimed += 1;
            worst_miss = worst_miss.max(miss(&out, c));
            shape_reached += usize::from(miss(&out, c) <= 1e-3);
            first[t] += usize::from(miss(&unrestarted, c) <= 1e-3);
        }
        eprintln!(
            "J={}{}: {shape_reached}/{shape_aimed} reachable targets reached, worst violation \
             {angle:.4}°",
            b.j,
            if b.twisting { " twisting" } else { "" }
        );
        aimed[t] += shape_aimed;
        reached[t] += shape_reached;
        chains += b.reach.len();
    }
    let pct = |n: usize, t: usize| 100.0 * n as f64 / aimed[t] as f64;
    eprintln!(
        "limits over {chains} chains: worst violation {worst_angle:.4}°, bone lengths within \
         {worst_len:e} × reach; reachable targets within 1e-3 × reach, from the input pose -> \
         with up to {DEFAULT_RESTARTS} restarts: without twists {} -> {}/{} ({:.2} % -> {:.2} %), \
         with twists {} -> {}/{} ({:.2} % -> {:.2} %), worst miss {worst_miss:e} × reach; \
         {singular} joints not measured (bone into them turned near a half turn)",
        first[0],
        reached[0],
        aimed[0],
        pct(first[0], 0),
        pct(reached[0], 0),
        first[1],
        reached[1],
        aimed[1],
        pct(first[1], 1),
        pct(reached[1], 1),
    );
    assert!(chains >= 100_000);
    assert!(singular * 1000 < chains, "half turns are rare: {singular}");
    // Limited FABRIK can stall against a limit on the way to a target its
    // limits allow (no global search), most where the limits leave about
    // as many degrees of freedom as the target needs (a cone then a hinge);
    // the search in the limits' coordinates that restarts run
    // (`fabrik_search`) finds nearly all of the rest (99.98 % and 99.96 %
    // measured).
    for (t, floor) in [(0, 0.998), (1, 0.998)] {
        assert!(
            reached[t] as f64 >= floor * aimed[t] as f64,
            "only {:.2} % of reachable targets reached (twists: {})",
            pct(reached[t], t),
            t == 1
        );
    }
}

/// Pole flags where the reference ignores them (on the root and on
/// extra roots after the chain) leave a limited chain one: the same
/// shader variant, the same results as the CPU, not a rejected batch.
/// Joints 0 and 1 lose their limits (a pole may not touch a limited
/// bone), so their frame rows become plain extra roots.
#[test]
fn ignored_pole_flags_keep_the_limited_chain_variant() {
    let Some(engine) = gpu_engine() else { return };
    let mut b = random_batch(4, 2_000, 4242, true);
    let j = b.j;
    b.links[0] = FabrikLink::new(FABRIK_ROOT, LINK_POLE);
    b.links[1] = FabrikLink::new(0, 0);
    for i in [j, j + 1] {
        b.links[i].flags |= LINK_POLE;
    }
    let variant = Fabrik::variant(&b.params, &b.links);
    assert_eq!(variant, Some(("LIMITED_JOINTS", 4)), "shader variant");
    let n = b.items.len();
    let mut seq = vec![FabrikOut::default(); n];
    CpuRunner::Seq
        .run::<Fabrik>(&b.params, &b.links, &b.items, &mut seq)
        .unwrap();
    assert!(
        seq.iter().all(|o| o.iterations != FABRIK_BAD_BATCH),
        "the reference solved every chain"
    );
    let mut gpu = vec![FabrikOut::default(); n];
    let mut session = engine.session::<Fabrik>(&b.links).unwrap();
    session
        .run_on(Ran::Vulkan, &b.params, &b.items, &mut gpu)
        .unwrap();
    assert!(gpu == seq, "Vulkan differs from the reference");
    assert_no_validation_messages(&engine);
}

/// The Vulkan comparison's shapes: each shape is a pipeline that
/// llvmpipe compiles, so 3 shapes × 35 000 chains rather than 7; 3 and 6
/// run the limited-chain variant, 12 the general shader.
const GPU_SHAPES: [usize; 3] = [3, 6, 12];

#[test]
fn seq_simd_and_vulkan_agree_with_limits() {
    let Some(engine) = gpu_engine() else { return };
    let (mut chains, mut worst) = (0, [0.0f32; 2]);
    let started = std::time::Instant::now();
    for b in GPU_SHAPES
        .iter()
        .map(|&j| random_batch(j, 35_000, 9000 + j as u64, j != 6))
    {
        let n = b.items.len();
        let stride = b.links.len();
        let mut seq = vec![FabrikOut::default(); n];
        CpuRunner::Seq
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut seq)
            .unwrap();
        let mut simd = vec![FabrikOut::default(); n];
        fabrik_simd(&b.params, &b.links, &b.items, &mut simd).unwrap();
        assert!(seq == simd, "J={}: SIMD differs from seq with limits", b.j);
        let variant = Fabrik::variant(&b.params, &b.links);
        let expected = (b.j <= 8).then_some(("LIMITED_JOINTS", b.j as u32));
        assert_eq!(variant, expected, "J={}: shader variant", b.j);
        let compile = std::time::Instant::now();
        let mut session = engine.session::<Fabrik>(&b.links).unwrap();
        eprintln!(
            "J={}: session in {:.1} s, shader {variant:?}",
            b.j,
            compile.elapsed().as_secs_f32()
        );
        let mut gpu = vec![FabrikOut::default(); n];
        session
            .run_on(Ran::Vulkan, &b.params, &b.items, &mut gpu)
            .unwrap();
        for (k, other) in [&simd, &gpu].into_iter().enumerate() {
            for (c, (x, y)) in seq
                .chunks_exact(stride)
                .zip(other.chunks_exact(stride))
                .enumerate()
            {
                assert_eq!(x[0].iterations, y[0].iterations, "J={} chain {c}", b.j);
                for (p, q) in x.iter().zip(y) {
                    let d = (Vec3::from(p.position) - Vec3::from(q.position)).length();
                    worst[k] = worst[k].max(d / b.reach[c]);
                }
            }
        }
        assert!(
            worst[1] <= 1e-4,
            "J={}: Vulkan {} × reach from seq",
            b.j,
            worst[1]
        );
        chains += b.reach.len();
    }
    eprintln!(
        "limits agreement over {chains} chains, 10 iterations: max |Δ| / reach vs cpu-seq: \
         simd {:e}, vulkan {:e} ({:.0} s)",
        worst[0],
        worst[1],
        started.elapsed().as_secs_f32()
    );
    assert!(chains >= 100_000);
    assert_no_validation_messages(&engine);
}

/// Restarts keep as many solves on Vulkan as on the CPU (they are decided
/// from outputs that agree), and the kept solves agree.
#[test]
fn restarts_agree_on_vulkan() {
    let Some(mut engine) = gpu_engine() else {
        return;
    };
    let (mut restarted, mut worst) = (0, 0.0f32);
    for j in [3, 4] {
        let mut b = random_batch(j, 15_000, 9100 + j as u64, true);
        b.params.max_iterations = 64;
        b.params.tolerance = 1e-4;
        let mut cpu = vec![FabrikOut::default(); b.items.len()];
        let mut gpu = cpu.clone();
        let args = (&b.params, &b.links, &b.items, DEFAULT_RESTARTS);
        let (_, on_cpu) = run_with_restarts(
            &mut CpuRunner::Fast,
            args.0,
            args.1,
            args.2,
            args.3,
            &[],
            &mut cpu,
        )
        .unwrap();
        let (ran, on_gpu) =
            run_with_restarts(&mut engine, args.0, args.1, args.2, args.3, &[], &mut gpu).unwrap();
        assert_eq!(ran, Ran::Vulkan);
        assert_eq!(on_cpu, on_gpu, "J={j}: as many restarts kept");
        restarted += on_cpu;
        let stride = b.links.len();
        for (c, (x, y)) in cpu
            .chunks_exact(stride)
            .zip(gpu.chunks_exact(stride))
            .enumerate()
        {
            assert_eq!(x[0].iterations, y[0].iterations, "J={j} chain {c}");
            for (p, q) in x.iter().zip(y) {
                let d = Vec3::from(p.position).distance(Vec3::from(q.position));
                worst = worst.max(d / b.reach[c]);
            }
        }
    }
    eprintln!(
        "restarts on Vulkan: {restarted} of 30000 chains kept a restart, as on the CPU; \
         max |Δ| / reach {worst:e}"
    );
    assert!(restarted > 0, "the batches stall somewhere");
    assert!(worst <= 1e-4);
    assert_no_validation_messages(&engine);
}

#[test]
fn limit_flags_name_their_kind() {
    // The flags a user writes in a kernel batch JSON.
    let hinge = FabrikLink::hinge(0, 3, 0.0, 1.0);
    let cone = FabrikLink::cone(0, 3, 1.0);
    assert_eq!((hinge.flags, cone.flags), (LINK_HINGE, LINK_CONE));
    assert!((hinge.limit[2] - 1f32.cos()).abs() < 1e-7);
}

/// Flexion of `joint` at each frame of `clip` in `frames` ([`flexion_of`]).
fn flexion(
    rig: &Rig,
    clip: &Clip,
    joint: usize,
    child: usize,
    frames: std::ops::RangeInclusive<i32>,
) -> Vec<(f32, f32)> {
    frames
        .map(|f| flexion_of(rig, &clip.sample(rig, f as f32), joint, child))
        .collect()
}

/// Flexion of `joint` in `pose` (degrees about its hinge axis from the
/// rest direction of the bone to `child`, turned with the posed parent),
/// and how far the bone leaves the hinge's plane.
fn flexion_of(rig: &Rig, pose: &Pose, joint: usize, child: usize) -> (f32, f32) {
    let Some(&JointLimit::Hinge { axis, .. }) = rig.limit(joint) else {
        panic!("{} has no hinge", rig.name(joint));
    };
    let world = pose.world_matrices(rig);
    let rest = pose.parent_world(rig, joint) * rig.rest(joint).to_mat4();
    let r = rest
        .transform_vector3(rig.rest(child).translation)
        .normalize();
    let h = rest.transform_vector3(Vec3::from(axis)).normalize();
    let bone = (world[child].w_axis - world[joint].w_axis)
        .truncate()
        .normalize();
    let b = h.cross(r);
    let angle = bone.dot(b).atan2(bone.dot(r)).to_degrees();
    (
        angle,
        bone.dot(h).clamp(-1.0, 1.0).asin().abs().to_degrees(),
    )
}

/// Frame `f` of a solved CMU limb batch (controllers: a cone joint, the
/// hinge below it, its end — hip, knee, ankle or shoulder, elbow, wrist)
/// read back into rotations: where the end lands and the most degrees by
/// which a limit is exceeded — the hinge's arc and plane, the cone's tilt,
/// and its twist (the roll about the bone out of the cone from the input
/// pose: the cone joint's turn less the swing carrying that bone over, as
/// the kernel measures it).
fn limb_read_back(
    rig: &Rig,
    p: &FabrikProblem,
    out: &[FabrikOut],
    f: usize,
    [hip, knee, ankle]: [usize; 3],
) -> (Vec3, f32) {
    let Some(&JointLimit::Hinge { min, max, .. }) = rig.limit(knee) else {
        panic!("the knee is a hinge")
    };
    let Some(
        cone @ &JointLimit::Cone {
            angle,
            twist: Some(twist),
            ..
        },
    ) = rig.limit(hip)
    else {
        panic!("the hip is a cone with a twist")
    };
    let rows = &out[f * p.stride()..][..p.tree.len()];
    let positions: Vec<Vec3> = rows.iter().map(|o| Vec3::from(o.position)).collect();
    let input = &p.poses[f];
    let posed = pose_from_positions(rig, input, &p.tree, &positions);
    let (was, world) = (input.world_positions(rig), posed.world_positions(rig));
    let (flex, off) = flexion_of(rig, &posed, knee, ankle);
    let rest_world = posed.parent_world(rig, hip) * rig.rest(hip).to_mat4();
    let (r, _) = cone.world_frame(&rest_world, posed.local[knee].translation);
    let tilt = (world[knee] - world[hip]).angle_between(r).to_degrees();
    let u = (was[knee] - was[hip]).normalize();
    let v = (world[knee] - world[hip]).normalize();
    let rotation = |pose: &Pose| {
        pose.world_matrices(rig)[hip]
            .to_scale_rotation_translation()
            .1
    };
    let roll =
        rotation(&posed) * rotation(input).inverse() * Quat::from_rotation_arc(u, v).inverse();
    let rolled = (2.0 * roll.xyz().dot(v).atan2(roll.w)).to_degrees().abs();
    let rolled = rolled.min((360.0 - rolled).abs());
    let excess = (min - flex)
        .max(flex - max)
        .max(tilt - angle)
        .max(off)
        .max(rolled - twist);
    (world[ankle], excess)
}

/// The CMU capture's left leg with the proposed limits, held in its pose
/// at frame 200 and aimed at `targets(hip, reach)`, one frame per target.
struct Leg {
    scene: ImportedScene,
    problem: FabrikProblem,
    /// Hip, knee, ankle.
    joints: [usize; 3],
    targets: Vec<Vec3>,
    /// Thigh plus shin.
    reach: f32,
}

/// `p` solved on the CPU route with up to `restarts` restarts (frame
/// sequences `sequences`): the output and the restarts kept.
fn restarted(p: &FabrikProblem, restarts: u32, sequences: &[usize]) -> (Vec<FabrikOut>, usize) {
    let mut out = vec![FabrikOut::default(); p.output_len()];
    let (_, kept) = run_with_restarts(
        &mut CpuRunner::Fast,
        &p.params,
        &p.links,
        &p.items,
        restarts,
        sequences,
        &mut out,
    )
    .unwrap();
    (out, kept)
}

/// The CMU 131_01 capture with the limits `croquis rig limits` proposes.
fn cmu_with_limits() -> Option<ImportedScene> {
    let dir = data_dir()?;
    let mut scene = import::load(
        &dir.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    scene.rig.set_limits(limits::propose(&scene.rig)).unwrap();
    Some(scene)
}

fn cmu_leg(targets: impl FnOnce(Vec3, f32) -> Vec<Vec3>) -> Option<Leg> {
    let scene = cmu_with_limits()?;
    let rig = &scene.rig;
    let joints = ["LeftHip", "LeftKnee", "LeftAnkle"].map(|n| rig.require(n).unwrap());
    let [hip, knee, ankle] = joints;
    let pose = scene.clips[0].sample(rig, 200.0);
    let w = pose.world_positions(rig);
    let reach = w[hip].distance(w[knee]) + w[knee].distance(w[ankle]);
    let targets = targets(w[hip], reach);
    let tree = ChainTree::single(
        rig,
        ankle,
        &ChainOptions {
            stop: ChainStop::At(hip),
        },
    )
    .unwrap();
    let effector = EffectorTargets {
        controller: ankle,
        targets: targets.clone(),
    };
    let poses = vec![pose; targets.len()];
    let problem =
        FabrikProblem::from_poses(rig, poses, tree, &[effector], 0, &Default::default()).unwrap();
    Some(Leg {
        scene,
        problem,
        joints,
        targets,
        reach,
    })
}

/// A CMU leg aimed at 400 random points around its hip, with the proposed
/// limits: the frames whose solve stalled and then reached from a restart
/// read back into a pose that reaches the target and keeps the knee on its
/// hinge's arc and plane, the thigh in its cone and its twist (the roll
/// about the thigh from the input pose) within the hip's.
#[test]
fn a_restarted_cmu_leg_reads_back_inside_its_limits() {
    let Some(leg) = cmu_leg(|hip, reach| {
        let mut rng = Pcg32::new(31);
        (0..400)
            .map(|_| hip + rng.unit_vector() * reach * rng.range(0.3, 0.95))
            .collect()
    }) else {
        return;
    };
    let ([hip, knee, ankle], reach) = (leg.joints, leg.reach);
    let (rig, p, targets) = (&leg.scene.rig, &leg.problem, &leg.targets);
    let solved = p.run(&mut CpuRunner::Fast).unwrap();
    let mut plain = p.clone();
    plain.set_restarts(0);
    let unrestarted = plain.run(&mut CpuRunner::Fast).unwrap();
    let stride = p.stride();
    let (mut restarted, mut worst_miss, mut worst_off) = (0, 0.0f32, 0.0f32);
    for (f, target) in targets.iter().enumerate() {
        let rows = &solved[f * stride..(f + 1) * stride];
        if rows == &unrestarted[f * stride..(f + 1) * stride] {
            continue;
        }
        restarted += 1;
        let (at, excess) = limb_read_back(rig, p, &solved, f, [hip, knee, ankle]);
        worst_miss = worst_miss.max(at.distance(*target) / reach);
        worst_off = worst_off.max(excess);
    }
    eprintln!(
        "CMU leg, 400 random targets: {restarted} frames kept a restart; read back, their \
         worst miss {worst_miss:e} × reach, worst limit excess {worst_off:.4}° (knee arc and \
         plane, thigh cone and twist)"
    );
    assert!(restarted > 0, "some frames stall from the input pose");
    assert!(
        worst_miss <= 2e-4,
        "a restarted frame reads back off its target"
    );
    assert!(
        worst_off <= 0.1,
        "a restarted frame reads back outside its limits"
    );
}

/// A CMU leg whose ankle sweeps 240 frames between random points round
/// its hip (the input pose held): stalled frames restart from a
/// neighbouring frame's solve before the fixed starts, every frame the
/// fixed starts reach is still reached, and every frame reads back inside
/// its limits; the largest knee jump between reached frames is printed.
#[test]
fn a_stalled_sweep_restarts_from_its_neighbouring_frames() {
    let frames = 240;
    let Some(leg) = cmu_leg(|hip, reach| {
        let mut rng = Pcg32::new(77);
        let keys: Vec<Vec3> = (0..=frames / 20)
            .map(|_| hip + rng.unit_vector() * reach * rng.range(0.4, 0.9))
            .collect();
        (0..frames)
            .map(|f| keys[f / 20].lerp(keys[f / 20 + 1], (f % 20) as f32 / 20.0))
            .collect()
    }) else {
        return;
    };
    let ([hip, knee, ankle], reach) = (leg.joints, leg.reach);
    let (rig, p, targets) = (&leg.scene.rig, &leg.problem, &leg.targets);
    let solve = |restarts: u32, sequences: &[usize]| restarted(p, restarts, sequences);
    let stride = p.stride();
    let measure = |out: &[FabrikOut]| {
        let (mut reached, mut jump) = (0, 0.0f32);
        let mut last: Option<Vec3> = None;
        for (f, target) in targets.iter().enumerate() {
            let at = |j: usize| Vec3::from(out[f * stride + j].position);
            let hit = at(2).distance(*target) <= 1e-3 * reach;
            reached += usize::from(hit);
            let k = at(1);
            if let Some(prev) = last.filter(|_| hit) {
                jump = jump.max(prev.distance(k) / reach);
            }
            last = hit.then_some(k);
        }
        (reached, jump)
    };
    let (plain, _) = solve(0, &[]);
    let (fixed, fixed_kept) = solve(DEFAULT_RESTARTS, &[]);
    let (warm, warm_kept) = solve(DEFAULT_RESTARTS, &[frames]);
    assert!(
        warm == p.run(&mut CpuRunner::Fast).unwrap(),
        "the problem's run is the warm one"
    );
    let [(r0, j0), (r1, j1), (r2, j2)] = [&plain, &fixed, &warm].map(|o| measure(o));
    eprintln!(
        "CMU leg sweep, {frames} frames: reached without restarts {r0} (worst knee jump between \
         reached frames {j0:.3} × reach), fixed starts {r1} ({fixed_kept} kept, {j1:.3}), \
         neighbours then fixed starts {r2} ({warm_kept} kept, {j2:.3})"
    );
    assert!(r2 >= r1 && r1 >= r0, "restarts only add reached frames");
    let worst = (0..frames)
        .map(|f| limb_read_back(rig, p, &warm, f, [hip, knee, ankle]).1)
        .fold(0.0f32, f32::max);
    eprintln!("  every frame read back within {worst:.4}° of its limits");
    assert!(worst <= 0.1, "a limit exceeded by {worst}°");
}

/// CMU arms with the proposed limits, held in the pose of frame 200 and
/// aimed at 200 random points around each shoulder: the search in the
/// limits' coordinates takes a tree too, so restarts add frames reached
/// on both arms off the upper spine (Chest2 → collar → shoulder cone →
/// elbow hinge → wrist, the tree the engine builds for two wrists) and on
/// the left arm from its shoulder; both read back inside their limits —
/// off the spine too, where the collars turn: the read-back rolls each
/// limited joint's parent onto the frame the kernel turned straight from
/// the input (before, elbows read back up to 153° outside their limits
/// there, bent backwards or off their planes).
#[test]
fn cmu_arms_restart_onto_more_targets_and_keep_their_limits() {
    let Some(scene) = cmu_with_limits() else {
        return;
    };
    let rig = &scene.rig;
    let arm = |side: &str| {
        ["Shoulder", "Elbow", "Wrist"].map(|n| rig.require(&format!("{side}{n}")).unwrap())
    };
    let pose = scene.clips[0].sample(rig, 200.0);
    let w = pose.world_positions(rig);
    let reach = |[s, e, h]: [usize; 3]| w[s].distance(w[e]) + w[e].distance(w[h]);
    let frames = 200;
    // Frames where every wrist reached, without and with restarts; the
    // restarts kept; the worst limit excess read back with them.
    let solve = |arms: &[[usize; 3]], stop: &str| {
        let mut rng = Pcg32::new(57);
        let targets: Vec<EffectorTargets> = arms
            .iter()
            .map(|&a| EffectorTargets {
                controller: a[2],
                targets: (0..frames)
                    .map(|_| w[a[0]] + rng.unit_vector() * reach(a) * rng.range(0.3, 0.95))
                    .collect(),
            })
            .collect();
        let ends: Vec<usize> = arms.iter().map(|a| a[2]).collect();
        let stop = ChainStop::At(rig.require(stop).unwrap());
        let tree = ChainTree::new(rig, &ends, &ChainOptions { stop }).unwrap();
        let poses = vec![pose.clone(); frames];
        let p =
            FabrikProblem::from_poses(rig, poses, tree, &targets, 0, &Default::default()).unwrap();
        let ((plain, _), (restarted, kept)) =
            (restarted(&p, 0, &[]), restarted(&p, DEFAULT_RESTARTS, &[]));
        let (mut reached, mut worst) = ([0; 2], 0.0f32);
        for f in 0..frames {
            for (n, out) in [&plain, &restarted].into_iter().enumerate() {
                let mut hit = true;
                for (a, t) in arms.iter().zip(&targets) {
                    let (at, excess) = limb_read_back(rig, &p, out, f, *a);
                    hit &= at.distance(t.targets[f]) <= 1e-3 * reach(*a);
                    if n == 1 {
                        worst = worst.max(excess);
                    }
                }
                reached[n] += usize::from(hit);
            }
        }
        (reached, kept, worst)
    };
    let (both, both_kept, worst_both) = solve(&[arm("Left"), arm("Right")], "Chest2");
    let (left, left_kept, worst_left) = solve(&[arm("Left")], "LeftShoulder");
    let worst = worst_both.max(worst_left);
    eprintln!(
        "CMU arms, {frames} frames: both wrists off Chest2 reached without restarts {}, with {} \
         ({both_kept} kept, worst limit excess read back {worst_both:.4}°); the left wrist from \
         its shoulder {} -> {} ({left_kept} kept, {worst_left:.4}°) (elbow arcs and planes, \
         shoulder cones and twists)",
        both[0], both[1], left[0], left[1]
    );
    assert!(
        both[1] > both[0] && left[1] > left[0],
        "restarts add frames reached"
    );
    assert!(worst <= 0.1, "a limit exceeded by {worst}°");
}

/// A CMU limb (`top` → `joint` → `end`) whose end is dragged over frames
/// 200..=260 from where it is to `offset` (world units, × limb reach)
/// behind and around the body, solved with and without the proposed
/// limits; returns the flexion ranges (min, max) of both and the worst
/// off-plane angle with limits.
fn drag_limb(top: &str, joint: &str, end: &str, offset: Vec3) -> ((f32, f32), (f32, f32), f32) {
    let dir = data_dir().expect("shared data");
    let mut scene = import::load(
        &dir.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    let proposed = limits::propose(&scene.rig);
    scene.rig.set_limits(proposed).unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let [top, joint, end] = [top, joint, end].map(|n| rig.require(n).unwrap());
    let (first, last) = (200, 260);
    let reach = {
        let w = clip.sample(rig, first as f32).world_positions(rig);
        w[top].distance(w[joint]) + w[joint].distance(w[end])
    };
    let targets: Vec<Vec3> = (first..=last)
        .map(|f| {
            let s = (f - first) as f32 / (last - first) as f32;
            let w = clip.sample(rig, f as f32).world_positions(rig);
            // Out and back: the end passes through the offset point
            // halfway through the interval.
            w[end] + offset * reach * (std::f32::consts::PI * s).sin()
        })
        .collect();
    let tree = ChainTree::single(
        rig,
        end,
        &ChainOptions {
            stop: ChainStop::At(top),
        },
    )
    .unwrap();
    let solve = |limits: bool| {
        let options = FabrikOptions {
            limits,
            ..Default::default()
        };
        let effector = EffectorTargets {
            controller: end,
            targets: targets.clone(),
        };
        let p =
            FabrikProblem::new(rig, clip, &[], tree.clone(), &[effector], first, &options).unwrap();
        assert_eq!(p.limited().len(), usize::from(limits) * 2, "hinge and cone");
        let out = p.run(&mut CpuRunner::Fast).unwrap();
        let edit = p.finish(rig, &out).unwrap();
        let solved = edit.to_clip(clip).unwrap();
        // The interval's ends are already at their targets and are left
        // as captured (the solve does not run there), limits or not: only
        // the frames in between count.
        assert!(
            edit.iterations[1..60].iter().all(|&n| n > 0) || !limits,
            "the limited solve runs at every moved frame"
        );
        let f = flexion(rig, &solved, joint, end, first + 1..=last - 1);
        let range = f.iter().fold((f32::MAX, f32::MIN), |(lo, hi), &(a, _)| {
            (lo.min(a), hi.max(a))
        });
        (range, f.iter().map(|&(_, off)| off).fold(0.0f32, f32::max))
    };
    let (free, _) = solve(false);
    let (limited, off_plane) = solve(true);
    (free, limited, off_plane)
}

#[test]
fn a_cmu_knee_and_elbow_never_bend_backwards() {
    if data_dir().is_none() {
        return;
    }
    // Forward is +Z for this capture's rest pose (left hand at +X, up +Y).
    // With the bend plane kept (the default), a limb bends backwards when
    // its end is dragged to the side its joint does not point to: the
    // ankle forward and up (a kick), the wrist raised out to the side.
    for (limb, top, joint, end, offset) in [
        (
            "knee",
            "LeftHip",
            "LeftKnee",
            "LeftAnkle",
            Vec3::new(0.0, 0.35, 0.75),
        ),
        (
            "elbow",
            "LeftShoulder",
            "LeftElbow",
            "LeftWrist",
            Vec3::new(0.3, 0.6, 0.0),
        ),
    ] {
        let (free, limited, off_plane) = drag_limb(top, joint, end, offset);
        eprintln!(
            "CMU {limb} dragged over 61 frames: flexion without limits \
             {:.1}°…{:.1}°, with limits {:.1}°…{:.1}° (hinge 0°…150°), worst off-plane {off_plane:.3}°",
            free.0, free.1, limited.0, limited.1
        );
        assert!(
            free.0 < -5.0,
            "{limb}: the drag bends it backwards without limits"
        );
        assert!(
            limited.0 >= -0.1 && limited.1 <= 150.1,
            "{limb}: limits hold"
        );
        assert!(off_plane <= 0.1, "{limb}: stays in the hinge's plane");
    }
}
