//! FABRIK kernel: properties on ≥ 10⁵ seeded random chains (J = 2…32),
//! CPU seq / rayon / SIMD / Vulkan agreement, a CMU BVH arm and both arms
//! with a shared spine sub-base, and size routing.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import::bvh;
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::chain::{ChainOptions, ChainStop, ChainTree};
use croquis_engine::tools::fabrik::{EffectorTargets, FabrikOptions, FabrikProblem};
use croquis_engine::{
    BackendChoice, Engine, EngineOptions, Ran, CPU_DEVICE_MIN_WORKS, DEFAULT_GPU_MIN_WORKS,
};
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_reference::kernels::fabrik::{fabrik_simd, fabrik_simd_in, Fabrik, SimdBuild};
use croquis_reference::layout::{
    FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_FAST, FABRIK_ROOT, LINK_EFFECTOR,
    LINK_POLE,
};
use croquis_tests::{assert_no_validation_messages, data_dir, gpu_engine, routing_engine, Pcg32};
use glam::{Quat, Vec3};

/// One batch of random simple chains sharing a joint count.
struct Batch {
    params: FabrikParams,
    links: Vec<FabrikLink>,
    items: Vec<FabrikJoint>,
    /// Per chain: bone lengths (index 0 unused) and whether the target is
    /// reachable.
    lengths: Vec<Vec<f32>>,
    reachable: Vec<bool>,
}

fn simple_links(j: usize) -> Vec<FabrikLink> {
    (0..j)
        .map(|i| {
            FabrikLink::new(
                if i == 0 { FABRIK_ROOT } else { i as u32 - 1 },
                if i == j - 1 { LINK_EFFECTOR } else { 0 },
            )
        })
        .collect()
}

/// `n` random chains of `j` joints: bone lengths 0.1…1 (5 % zero), a
/// random walk of directions, the root within 1 of the origin; 70 % of
/// the targets inside the reachable annulus (with a 5 % margin), 30 %
/// beyond the reach.
fn random_batch(j: usize, n: usize, seed: u64, params: FabrikParams) -> Batch {
    let mut rng = Pcg32::new(seed);
    let mut items = Vec::with_capacity(n * j);
    let mut lengths = Vec::with_capacity(n);
    let mut reachable = Vec::with_capacity(n);
    for _ in 0..n {
        let root = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let mut lens = vec![0.0f32];
        let mut p = root;
        let mut dir = rng.unit_vector();
        let mut pts = vec![root];
        for _ in 1..j {
            let l = if rng.range(0.0, 1.0) < 0.05 {
                0.0
            } else {
                rng.range(0.1, 1.0)
            };
            dir = (dir + 0.8 * rng.unit_vector()).normalize_or(Vec3::Y);
            p += dir * l;
            pts.push(p);
            lens.push(l);
        }
        let reach: f32 = lens.iter().sum();
        let longest = lens.iter().copied().fold(0.0, f32::max);
        let inner = (2.0 * longest - reach).max(0.0);
        let (lo, hi) = (inner + 0.05 * reach, 0.95 * reach);
        // A one-bone chain (or one dominated by a bone) has no annulus to aim in.
        let ok = rng.range(0.0, 1.0) < 0.7 && lo < hi;
        let dist = if ok {
            rng.range(lo, hi)
        } else {
            rng.range(1.05, 2.0) * reach.max(0.1)
        };
        let target = root + rng.unit_vector() * dist;
        for q in pts {
            items.push(FabrikJoint {
                position: q.to_array(),
                target: target.to_array(),
            });
        }
        lengths.push(lens);
        reachable.push(ok);
    }
    Batch {
        params: FabrikParams {
            joints: j as u32,
            ..params
        },
        links: simple_links(j),
        items,
        lengths,
        reachable,
    }
}

/// 31 joint counts × 3226 chains = 100 006 chains.
const PER_J: usize = 3226;

fn all_batches(params: FabrikParams) -> Vec<Batch> {
    (2..=32)
        .map(|j| random_batch(j, PER_J, 1000 + j as u64, params))
        .collect()
}

fn pos(o: &FabrikOut) -> Vec3 {
    Vec3::from(o.position)
}

#[test]
fn properties_on_a_hundred_thousand_random_chains() {
    let params = FabrikParams {
        joints: 0,
        max_iterations: 1000,
        tolerance: 1e-4,
        flags: 0,
    };
    let (mut chains, mut worst_len, mut worst_abs_len, mut worst_miss) =
        (0usize, 0.0f32, 0.0f32, 0.0f32);
    let (mut worst_straight, mut max_iters, mut unconverged) = (0.0f32, 0u32, 0usize);
    for b in all_batches(params) {
        let j = b.params.joints as usize;
        let mut out = vec![FabrikOut::default(); b.items.len()];
        CpuRunner::Rayon
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut out)
            .unwrap();
        let mut again = vec![FabrikOut::default(); b.items.len()];
        CpuRunner::Rayon
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut again)
            .unwrap();
        assert!(out == again, "J={j}: rerun is not bit-identical");
        // Lanes converge at different iterations here: the SIMD driver's
        // masked passes must still match the per-item reference exactly.
        CpuRunner::Fast
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut again)
            .unwrap();
        assert!(out == again, "J={j}: SIMD differs from the per-item solver");
        for (c, (rows, inp)) in out.chunks_exact(j).zip(b.items.chunks_exact(j)).enumerate() {
            chains += 1;
            let lens = &b.lengths[c];
            let reach: f32 = lens.iter().sum();
            assert!(
                rows[0].position == inp[0].position,
                "J={j} chain {c}: root moved"
            );
            for i in 1..j {
                let got = (pos(&rows[i]) - pos(&rows[i - 1])).length();
                let want = (Vec3::from(inp[i].position) - Vec3::from(inp[i - 1].position)).length();
                let d = (got - want).abs();
                worst_abs_len = worst_abs_len.max(d / reach);
                if want > 0.0 {
                    worst_len = worst_len.max(d / want);
                }
                assert!(
                    d <= 1e-5 * want || (want == 0.0 && d <= 1e-6 * reach),
                    "J={j} chain {c} bone {i}: length {got} vs {want}"
                );
            }
            let target = Vec3::from(inp[0].target);
            let root = Vec3::from(inp[0].position);
            if b.reachable[c] {
                let miss = (pos(&rows[j - 1]) - target).length() / reach;
                worst_miss = worst_miss.max(miss);
                max_iters = max_iters.max(rows[0].iterations);
                if miss > 1e-4 {
                    unconverged += 1;
                }
                assert!(
                    miss <= 1e-4 * 1.001,
                    "J={j} chain {c}: reachable target missed by {miss} × reach after {} iterations",
                    rows[0].iterations
                );
            } else {
                assert_eq!(
                    rows[0].iterations, 0,
                    "J={j} chain {c}: straight case iterates"
                );
                let dir = (target - root).normalize();
                let mut along = 0.0;
                for i in 1..j {
                    along += lens[i];
                    let off = pos(&rows[i]) - root;
                    let err = (off - dir * along).length() / reach.max(1e-6);
                    worst_straight = worst_straight.max(err);
                    assert!(
                        err <= 1e-5,
                        "J={j} chain {c} joint {i}: off the straight line by {err} × reach"
                    );
                }
            }
        }
    }
    eprintln!(
        "fabrik properties over {chains} chains: bone length rel. err ≤ {worst_len:e} (abs ≤ {worst_abs_len:e} × reach), \
         reachable miss ≤ {worst_miss:e} × reach (max {max_iters} iterations, {unconverged} unconverged), \
         straight-line err ≤ {worst_straight:e} × reach"
    );
    assert!(chains >= 100_000, "at least 10⁵ chains");
}

/// Largest |a − b| over the chain's reach, per backend pair.
fn worst_vs(a: &[FabrikOut], b: &[FabrikOut], reach: &[f32], j: usize) -> (f32, usize) {
    let mut worst = 0.0f32;
    let mut iter_diff = 0;
    for ((ra, rb), &r) in a.chunks_exact(j).zip(b.chunks_exact(j)).zip(reach) {
        if ra[0].iterations != rb[0].iterations {
            iter_diff += 1;
        }
        for (x, y) in ra.iter().zip(rb) {
            worst = worst.max((pos(x) - pos(y)).length() / r.max(1e-6));
        }
    }
    (worst, iter_diff)
}

#[test]
fn seq_rayon_simd_and_vulkan_agree_after_the_same_iterations() {
    let Some(engine) = gpu_engine() else { return };
    // Tolerance 0: every reachable chain runs exactly 10 iterations.
    let params = FabrikParams {
        joints: 0,
        max_iterations: 10,
        tolerance: 0.0,
        flags: 0,
    };
    let mut worst = [0.0f32; 3];
    let mut chains = 0;
    for b in all_batches(params) {
        let j = b.params.joints as usize;
        let reach: Vec<f32> = b.lengths.iter().map(|l| l.iter().sum()).collect();
        let n = b.items.len();
        let mut seq = vec![FabrikOut::default(); n];
        CpuRunner::Seq
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut seq)
            .unwrap();
        let mut par = vec![FabrikOut::default(); n];
        CpuRunner::Rayon
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut par)
            .unwrap();
        assert!(seq == par, "J={j}: rayon differs from seq");
        let mut simd = vec![FabrikOut::default(); n];
        fabrik_simd(&b.params, &b.links, &b.items, &mut simd).unwrap();
        let mut simd_par = vec![FabrikOut::default(); n];
        CpuRunner::Fast
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut simd_par)
            .unwrap();
        assert!(simd == simd_par, "J={j}: SIMD rayon differs from SIMD");
        let mut session = engine.session::<Fabrik>(&b.links).unwrap();
        let mut gpu = vec![FabrikOut::default(); n];
        let report = session
            .run_on(Ran::Vulkan, &b.params, &b.items, &mut gpu)
            .unwrap();
        assert_eq!(report.ran, Ran::Vulkan, "forced onto the device");
        for (k, other) in [&par, &simd, &gpu].into_iter().enumerate() {
            let (w, iters) = worst_vs(&seq, other, &reach, j);
            assert_eq!(iters, 0, "J={j} backend {k}: iteration counts differ");
            assert!(w <= 1e-4, "J={j} backend {k}: {w} × reach apart");
            worst[k] = worst[k].max(w);
        }
        chains += b.reachable.len();
    }
    eprintln!(
        "fabrik agreement over {chains} chains, 10 iterations: max |Δ| / reach vs cpu-seq: rayon {:e}, simd {:e}, vulkan {:e}",
        worst[0], worst[1], worst[2]
    );
    assert_no_validation_messages(&engine);
}

/// Every SIMD build this CPU runs (AVX-512, AVX2, the baseline's SSE2)
/// solves the 100 006-chain set bit for bit as the scalar reference does,
/// in exact and in fast mode: the builds differ only in register width.
/// Twice: 10 iterations at tolerance 0 (most lanes of a block run them
/// all), and up to 200 at 1e-4 (lanes stop one by one, each written out
/// as it stops while its block goes on).
#[test]
fn every_simd_build_equals_the_scalar_reference_bit_for_bit() {
    let runs = [(10, 0.0), (200, 1e-4)].map(|(max_iterations, tolerance)| FabrikParams {
        joints: 0,
        max_iterations,
        tolerance,
        flags: 0,
    });
    let mut builds_run = Vec::new();
    for b in runs.into_iter().flat_map(all_batches) {
        let j = b.params.joints;
        for flags in [0, FABRIK_FAST] {
            let params = FabrikParams { flags, ..b.params };
            let mut seq = vec![FabrikOut::default(); b.items.len()];
            CpuRunner::Seq
                .run::<Fabrik>(&params, &b.links, &b.items, &mut seq)
                .unwrap();
            for build in [SimdBuild::Avx512, SimdBuild::Avx2, SimdBuild::Baseline] {
                if !build.supported() {
                    continue;
                }
                let mut simd = vec![FabrikOut::default(); b.items.len()];
                fabrik_simd_in(build, &params, &b.links, &b.items, &mut simd).unwrap();
                let first = seq.iter().zip(&simd).position(|(a, b)| a != b);
                assert!(
                    first.is_none(),
                    "J={j} flags={flags} {build:?}: row {first:?} differs from the scalar reference"
                );
                if !builds_run.contains(&build) {
                    builds_run.push(build);
                }
            }
        }
    }
    assert!(
        builds_run.contains(&SimdBuild::Baseline),
        "baseline build ran"
    );
    eprintln!("SIMD builds equal to the scalar reference: {builds_run:?}");
}

/// Fast mode (`FABRIK_FAST`) on the 100 006-chain set, 10 fixed
/// iterations: every backend within 1e-4 × reach of the exact solve; the
/// CPU drivers agree bit for bit with each other (the same `rsqrtps` per
/// lane, the same fused multiply-adds); bone lengths within 1e-4.
#[test]
fn fast_mode_stays_within_its_bound_of_exact_on_every_backend() {
    let Some(engine) = gpu_engine() else { return };
    let exact = FabrikParams {
        joints: 0,
        max_iterations: 10,
        tolerance: 0.0,
        flags: 0,
    };
    let mut worst = [0.0f32; 3];
    let mut worst_len = 0.0f32;
    for b in all_batches(exact) {
        let j = b.params.joints as usize;
        let reach: Vec<f32> = b.lengths.iter().map(|l| l.iter().sum()).collect();
        let n = b.items.len();
        let fast = FabrikParams {
            flags: FABRIK_FAST,
            ..b.params
        };
        let mut reference = vec![FabrikOut::default(); n];
        CpuRunner::Seq
            .run::<Fabrik>(&b.params, &b.links, &b.items, &mut reference)
            .unwrap();
        let mut seq = vec![FabrikOut::default(); n];
        CpuRunner::Seq
            .run::<Fabrik>(&fast, &b.links, &b.items, &mut seq)
            .unwrap();
        let mut simd = vec![FabrikOut::default(); n];
        CpuRunner::Fast
            .run::<Fabrik>(&fast, &b.links, &b.items, &mut simd)
            .unwrap();
        assert!(seq == simd, "J={j}: fast SIMD differs from fast seq");
        let mut session = engine.session::<Fabrik>(&b.links).unwrap();
        let mut gpu = vec![FabrikOut::default(); n];
        session
            .run_on(Ran::Vulkan, &fast, &b.items, &mut gpu)
            .unwrap();
        for (k, other) in [&seq, &simd, &gpu].into_iter().enumerate() {
            let (w, _) = worst_vs(&reference, other, &reach, j);
            assert!(w <= 1e-4, "J={j} fast backend {k}: {w} × reach from exact");
            worst[k] = worst[k].max(w);
        }
        for (c, (rows, inp)) in seq.chunks_exact(j).zip(b.items.chunks_exact(j)).enumerate() {
            for i in 1..j {
                let got = (pos(&rows[i]) - pos(&rows[i - 1])).length();
                let want = (Vec3::from(inp[i].position) - Vec3::from(inp[i - 1].position)).length();
                let d = (got - want).abs() / reach[c].max(1e-6);
                worst_len = worst_len.max(d);
            }
        }
    }
    assert!(
        worst_len <= 1e-4,
        "fast bone lengths off by {worst_len} × reach"
    );
    eprintln!(
        "fabrik fast mode, 10 iterations: max |Δ| / reach vs exact: seq {:e}, simd {:e}, vulkan {:e}; bone lengths ≤ {worst_len:e} × reach",
        worst[0], worst[1], worst[2]
    );
    assert_no_validation_messages(&engine);
}

#[test]
fn coincident_targets_and_degenerate_chains_stay_finite() {
    let params = FabrikParams {
        joints: 4,
        max_iterations: 64,
        tolerance: 1e-5,
        flags: 0,
    };
    let links = simple_links(4);
    let mut items = Vec::new();
    // Target on the root; target on joint 2; all bones zero; one long bone.
    let cases: [([f32; 4], [f32; 3]); 4] = [
        ([0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 0.0]),
        ([0.0, 1.0, 2.0, 3.0], [2.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.0, 3.0, 3.5, 4.0], [0.5, 0.0, 0.0]),
    ];
    for (xs, t) in cases {
        for x in xs {
            items.push(FabrikJoint {
                position: [x, 0.0, 0.0],
                target: t,
            });
        }
    }
    let mut out = vec![FabrikOut::default(); items.len()];
    CpuRunner::Seq
        .run::<Fabrik>(&params, &links, &items, &mut out)
        .unwrap();
    let mut simd = vec![FabrikOut::default(); items.len()];
    fabrik_simd(&params, &links, &items, &mut simd).unwrap();
    assert!(out == simd, "SIMD agrees on degenerate chains");
    for (c, (rows, inp)) in out.chunks_exact(4).zip(items.chunks_exact(4)).enumerate() {
        assert!(rows.iter().all(|o| pos(o).is_finite()), "case {c}: NaN");
        for i in 1..4 {
            let got = (pos(&rows[i]) - pos(&rows[i - 1])).length();
            let want = inp[i].position[0] - inp[i - 1].position[0];
            assert!(
                (got - want).abs() <= 1e-5,
                "case {c} bone {i}: {got} vs {want}"
            );
        }
    }
    // The folded chain reaches its own root (lengths 1, 1, 1 can).
    assert!(
        pos(&out[3]).length() <= 3e-5,
        "target on the root reached: {:?}",
        out[3]
    );
}

#[test]
fn pole_joints_keep_their_bend_plane() {
    let mut links = simple_links(3);
    links[1].flags = LINK_POLE;
    let params = FabrikParams {
        joints: 3,
        // Near the fold (target by the root) FABRIK converges slowly.
        max_iterations: 1000,
        tolerance: 1e-5,
        flags: 0,
    };
    let mut rng = Pcg32::new(5);
    for _ in 0..1000 {
        let root = Vec3::ZERO;
        let elbow = rng.unit_vector();
        let hand = elbow + rng.unit_vector();
        let target = rng.unit_vector() * rng.range(0.2, 1.8);
        let items = vec![
            FabrikJoint {
                position: root.to_array(),
                target: [0.0; 3],
            },
            FabrikJoint {
                position: elbow.to_array(),
                target: elbow.to_array(),
            },
            FabrikJoint {
                position: hand.to_array(),
                target: target.to_array(),
            },
        ];
        let mut out = vec![FabrikOut::default(); 3];
        CpuRunner::Seq
            .run::<Fabrik>(&params, &links, &items, &mut out)
            .unwrap();
        let (e, h) = (pos(&out[1]), pos(&out[2]));
        assert!(
            (h - target).length() <= 2e-5 * 2.0,
            "target {target} missed: {h} elbow {e} from {elbow}, {} iterations",
            out[0].iterations
        );
        // The solved elbow lies on the pole's side of the root–hand line.
        let axis = h.normalize();
        let perp = |v: Vec3| v - axis * v.dot(axis);
        let (pe, pp) = (perp(e), perp(elbow));
        if pp.length() > 1e-2 && pe.length() > 1e-2 {
            let cos = pe.normalize().dot(pp.normalize());
            assert!(
                cos > 1.0 - 1e-4,
                "elbow left its bend half-plane: cos {cos}"
            );
        }
    }
}

const FIRST: i32 = 200;
const FRAMES: usize = 60;

/// A target path for `end`: its own position swung up to 35° about the
/// chain base and pulled in to 90 % of its distance, over 60 frames.
fn swing(
    rig: &Rig,
    clip: &croquis_engine::model::clip::Clip,
    base: usize,
    end: usize,
    axis: Vec3,
) -> Vec<Vec3> {
    (0..FRAMES)
        .map(|f| {
            let world = clip
                .sample(rig, (FIRST + f as i32) as f32)
                .world_positions(rig);
            let s = f as f32 / (FRAMES - 1) as f32;
            let q = Quat::from_axis_angle(axis.normalize(), 0.6 * (std::f32::consts::PI * s).sin());
            world[base] + q * (world[end] - world[base]) * (1.0 - 0.1 * s)
        })
        .collect()
}

fn world_at(rig: &Rig, clip: &croquis_engine::model::clip::Clip, f: usize) -> Vec<Vec3> {
    clip.sample(rig, (FIRST + f as i32) as f32)
        .world_positions(rig)
}

/// Runs `problem` on the CPU and the device; checks they agree; returns
/// the CPU outputs.
fn run_both(engine: &Engine, problem: &FabrikProblem) -> Vec<FabrikOut> {
    let mut session = engine.session::<Fabrik>(&problem.links).unwrap();
    let mut cpu = vec![FabrikOut::default(); problem.output_len()];
    let mut gpu = cpu.clone();
    session
        .run_on(Ran::Cpu, &problem.params, &problem.items, &mut cpu)
        .unwrap();
    session
        .run_on(Ran::Vulkan, &problem.params, &problem.items, &mut gpu)
        .unwrap();
    let worst = cpu
        .iter()
        .zip(&gpu)
        .map(|(a, b)| (pos(a) - pos(b)).length())
        .fold(0.0f32, f32::max);
    let scale = problem
        .items
        .iter()
        .map(|r| Vec3::from(r.position).length())
        .fold(1.0, f32::max);
    assert!(worst <= 1e-4 * scale, "CPU and Vulkan differ by {worst}");
    cpu
}

#[test]
fn cmu_arm_follows_a_sixty_frame_hand_trajectory() {
    let Some(dir) = data_dir() else { return };
    let Some(engine) = gpu_engine() else { return };
    let scene = bvh::load(&dir.join("bvh/cmu_131_01_start_walk_stop.bvh")).unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let (collar, wrist) = (
        rig.require("LeftCollar").unwrap(),
        rig.require("LeftWrist").unwrap(),
    );
    let opts = ChainOptions {
        stop: ChainStop::At(collar),
    };
    let tree = ChainTree::single(rig, wrist, &opts).unwrap();
    assert_eq!(tree.len(), 4, "collar, shoulder, elbow, wrist");
    let targets = swing(rig, clip, collar, wrist, Vec3::new(0.0, 0.3, 1.0));
    let options = FabrikOptions::default();
    let problem = FabrikProblem::new(
        rig,
        clip,
        &[],
        tree.clone(),
        &[EffectorTargets {
            controller: wrist,
            targets: targets.clone(),
        }],
        FIRST,
        &options,
    )
    .unwrap();
    let outs = run_both(&engine, &problem);
    let edit = problem.finish(rig, &outs).unwrap();
    let new_clip = edit.to_clip(clip).unwrap();
    assert!(new_clip.tracks != clip.tracks, "the edit wrote keys");
    let layer = edit.to_layer("fabrik").unwrap();
    let arm = tree.controllers();
    let mut worst_hand = 0.0f32;
    let mut worst_len = 0.0f32;
    for (f, target) in targets.iter().enumerate() {
        let old = world_at(rig, clip, f);
        let new = world_at(rig, &new_clip, f);
        let layered = clip
            .sample_layered(rig, std::slice::from_ref(&layer), (FIRST + f as i32) as f32)
            .world_positions(rig);
        let reach: f32 = arm
            .windows(2)
            .map(|w| (old[w[1]] - old[w[0]]).length())
            .sum();
        for w in arm.windows(2) {
            let (a, b) = (
                (old[w[1]] - old[w[0]]).length(),
                (new[w[1]] - new[w[0]]).length(),
            );
            worst_len = worst_len.max((a - b).abs() / a);
            assert!(
                (a - b).abs() <= 1e-5 * a,
                "frame {f}: arm bone length {b} vs {a}"
            );
        }
        let miss = (new[wrist] - *target).length();
        worst_hand = worst_hand.max(miss / reach);
        assert!(
            miss <= 1.01 * options.tolerance * reach,
            "frame {f}: hand misses by {miss} (reach {reach})"
        );
        assert!(
            new[collar].abs_diff_eq(old[collar], 1e-4),
            "frame {f}: the chain base moved"
        );
        assert!(
            (layered[wrist] - new[wrist]).length() <= 1e-3,
            "frame {f}: the layer reproduces the clip"
        );
    }
    eprintln!(
        "CMU left arm, {FRAMES} frames: hand miss ≤ {worst_hand:e} × reach, bone length rel. err ≤ {worst_len:e}, iterations {:?}",
        edit.iterations.iter().max()
    );
    assert!(
        edit.iterations.iter().all(|&i| i < options.max_iterations),
        "every frame converged"
    );
    assert_no_validation_messages(&engine);
}

/// Summed bone lengths of the tree at one frame's world positions.
fn tree_reach(_rig: &Rig, tree: &ChainTree, world: &[Vec3]) -> f32 {
    let c = tree.controllers();
    c.iter()
        .zip(tree.parents())
        .filter_map(|(&k, p)| p.map(|p| (world[k] - world[c[p]]).length()))
        .sum()
}

#[test]
fn cmu_both_hands_share_a_spine_sub_base() {
    let Some(dir) = data_dir() else { return };
    let Some(engine) = gpu_engine() else { return };
    let scene = bvh::load(&dir.join("bvh/cmu_131_01_start_walk_stop.bvh")).unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let (lw, rw) = (
        rig.require("LeftWrist").unwrap(),
        rig.require("RightWrist").unwrap(),
    );
    let (ls, rs) = (
        rig.require("LeftShoulder").unwrap(),
        rig.require("RightShoulder").unwrap(),
    );
    let opts = ChainOptions {
        stop: ChainStop::Root,
    };
    let tree = ChainTree::new(rig, &[lw, rw], &opts).unwrap();
    let chest2 = tree
        .joint_of(rig.require("Chest2").unwrap())
        .expect("Chest2 is a joint");
    assert_eq!(
        tree.children(chest2).count(),
        2,
        "Chest2 is the sub-base of both arms"
    );
    let hips = rig.require("Hips").unwrap();
    let targets = [
        EffectorTargets {
            controller: lw,
            targets: swing(rig, clip, ls, lw, Vec3::new(0.0, 0.2, 1.0)),
        },
        EffectorTargets {
            controller: rw,
            targets: swing(rig, clip, rs, rw, Vec3::new(0.0, -0.2, 1.0)),
        },
    ];
    let options = FabrikOptions {
        max_iterations: 256,
        ..FabrikOptions::default()
    };
    let problem =
        FabrikProblem::new(rig, clip, &[], tree.clone(), &targets, FIRST, &options).unwrap();
    let outs = run_both(&engine, &problem);
    let edit = problem.finish(rig, &outs).unwrap();
    let new_clip = edit.to_clip(clip).unwrap();
    let mut worst = 0.0f32;
    for f in 0..FRAMES {
        let old = world_at(rig, clip, f);
        let new = world_at(rig, &new_clip, f);
        let reach = tree_reach(rig, &tree, &old);
        for t in &targets {
            let miss = (new[t.controller] - t.targets[f]).length();
            worst = worst.max(miss / reach);
            assert!(
                miss <= 1.01 * options.tolerance * reach,
                "frame {f}: {} misses by {miss}",
                rig.name(t.controller)
            );
        }
        assert!(
            new[hips].abs_diff_eq(old[hips], 1e-4),
            "frame {f}: the root moved"
        );
        for side in ["Left", "Right"] {
            let names =
                ["Shoulder", "Elbow", "Wrist"].map(|n| rig.require(&format!("{side}{n}")).unwrap());
            for w in names.windows(2) {
                let (a, b) = (
                    (old[w[1]] - old[w[0]]).length(),
                    (new[w[1]] - new[w[0]]).length(),
                );
                assert!(
                    (a - b).abs() <= 1e-5 * a,
                    "frame {f}: {side} arm bone {b} vs {a}"
                );
            }
        }
    }
    eprintln!(
        "CMU both hands via Chest2 sub-base: worst miss {worst:e} × reach, iterations ≤ {:?}",
        edit.iterations.iter().max()
    );

    // A second edit moving only the right hand keeps the left hand's
    // (already edited) trajectory: ends without targets are pinned.
    let second = [EffectorTargets {
        controller: rw,
        targets: swing(rig, &new_clip, rs, rw, Vec3::X),
    }];
    let problem =
        FabrikProblem::new(rig, &new_clip, &[], tree.clone(), &second, FIRST, &options).unwrap();
    let outs = run_both(&engine, &problem);
    let third = problem
        .finish(rig, &outs)
        .unwrap()
        .to_clip(&new_clip)
        .unwrap();
    for f in 0..FRAMES {
        let before = world_at(rig, &new_clip, f)[lw];
        let after = world_at(rig, &third, f)[lw];
        let reach: f32 = tree_reach(rig, &tree, &world_at(rig, &new_clip, f));
        assert!(
            (after - before).length() <= 1.01 * options.tolerance * reach,
            "frame {f}: the first trajectory was undone"
        );
    }
    assert_no_validation_messages(&engine);
}

#[test]
fn unchanged_targets_leave_the_rotations_alone() {
    let Some(dir) = data_dir() else { return };
    let scene = bvh::load(&dir.join("bvh/cmu_131_03_start_hop_stop.bvh")).unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let wrist = rig.require("RightWrist").unwrap();
    let tree = ChainTree::single(rig, wrist, &ChainOptions::default()).unwrap();
    let targets: Vec<Vec3> = (0..FRAMES).map(|f| world_at(rig, clip, f)[wrist]).collect();
    let edit = croquis_engine::tools::fabrik::solve(
        &mut CpuRunner::Fast,
        rig,
        clip,
        &[],
        tree,
        &[EffectorTargets {
            controller: wrist,
            targets,
        }],
        FIRST,
        &FabrikOptions::default(),
    )
    .unwrap();
    assert!(
        edit.iterations.iter().all(|&i| i == 0),
        "already within tolerance"
    );
    for (&c, rots) in edit.controllers.iter().zip(&edit.rotations) {
        for (f, q) in rots.iter().enumerate() {
            let old = clip.sample(rig, (FIRST + f as i32) as f32).local[c].rotation;
            assert!(
                q.dot(old).abs() > 1.0 - 1e-6,
                "frame {f}: {} turned (twist must be kept)",
                rig.name(c)
            );
        }
    }
}

/// The engine's default routing: a frame of 64 chains stays on the CPU;
/// a batch at the threshold goes to a GPU, but not to a CPU-type device
/// (lavapipe), which only gets batches under an explicit threshold.
#[test]
fn a_single_frame_of_64_chains_stays_on_the_cpu() {
    let Some(probe) = gpu_engine() else { return };
    drop(probe);
    let engine = routing_engine(None);
    let cpu_device = engine.device_info().expect("a device").is_cpu;
    let params = FabrikParams {
        joints: 0,
        max_iterations: 10,
        tolerance: 1e-4,
        flags: 0,
    };
    let small = random_batch(4, 64, 9, params);
    let mut session = engine.session::<Fabrik>(&small.links).unwrap();
    let mut out = vec![FabrikOut::default(); small.items.len()];
    let report = session.run(&small.params, &small.items, &mut out).unwrap();
    assert_eq!(
        report.ran,
        Ran::Cpu,
        "64 chains must not pay a GPU round trip"
    );
    let big = random_batch(4, DEFAULT_GPU_MIN_WORKS, 10, params);
    let mut out = vec![FabrikOut::default(); big.items.len()];
    let report = session.run(&big.params, &big.items, &mut out).unwrap();
    let (want, threshold) = match cpu_device {
        true => (Ran::Cpu, CPU_DEVICE_MIN_WORKS),
        false => (Ran::Vulkan, DEFAULT_GPU_MIN_WORKS),
    };
    assert_eq!(engine.gpu_min_works(), threshold);
    assert_eq!(
        report.ran,
        want,
        "a batch at the crossover, device {:?}",
        engine.device_info()
    );
    assert_no_validation_messages(&engine);
    let explicit = routing_engine(Some(DEFAULT_GPU_MIN_WORKS));
    let mut session = explicit.session::<Fabrik>(&big.links).unwrap();
    let report = session.run(&big.params, &big.items, &mut out).unwrap();
    assert_eq!(
        report.ran,
        Ran::Vulkan,
        "an explicit threshold routes to any device"
    );
    assert_no_validation_messages(&explicit);
}

/// The engine's CPU route (what every tool runs through) is the SIMD
/// driver, bit-identical to the per-item reference.
#[test]
fn the_engine_cpu_route_runs_the_simd_driver() {
    let params = FabrikParams {
        joints: 4,
        max_iterations: 10,
        tolerance: 0.0,
        flags: 0,
    };
    let b = random_batch(4, 10_000, 77, params);
    let mut engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..EngineOptions::default()
    })
    .unwrap();
    let mut via_engine = vec![FabrikOut::default(); b.items.len()];
    let ran = engine
        .run::<Fabrik>(&b.params, &b.links, &b.items, &mut via_engine)
        .unwrap();
    let steps = engine.take_steps();
    assert_eq!(ran, Ran::Cpu, "the CPU route");
    assert_eq!(steps[0].driver, Some("simd-rayon"), "{}", steps[0]);
    let mut seq = vec![FabrikOut::default(); b.items.len()];
    CpuRunner::Seq
        .run::<Fabrik>(&b.params, &b.links, &b.items, &mut seq)
        .unwrap();
    assert!(
        via_engine == seq,
        "SIMD through the engine equals the reference"
    );
}
