//! Host-session latency (issue 11), one criterion run:
//! `cargo bench -p croquis-benches --bench session`.
//!
//! - `pose_at`: every controller's world matrix at one frame (CMU rig, 31
//!   controllers; CesiumMan, 19), from the clip and inside a preview;
//! - `preview`: a wrist redrawn over 120 frames (CMU 131_01, 200..=319)
//!   and 1000 frames (CMU 131_03, 100..=1099), the arm following by
//!   FABRIK; CesiumMan's arm over its whole clip. Each on the engine's CPU
//!   route (`cpu`: each kernel's fastest driver), one thread (`cpu-seq`)
//!   and Vulkan (every kernel on the device);
//! - `commit`: key reduction of a previewed 120-frame edit;
//! - `from-scratch`: the one-shot library call `edit_following` for the
//!   same 120-frame edit (what a host had before the session);
//! - `follow-240`: the real workload in frames solved per second — a CMU
//!   wrist redrawn over 240 frames with its arm following (the limb's
//!   chain, `ChainStop::Branch`), and both wrists with the shared spine
//!   (`ChainStop::Root`), default tolerance and early stop, and the arm
//!   with the proposed joint limits (with and without restarts); as a
//!   session preview (a host) and as the one-shot call (a batch job).
//!
//! Needs the shared data (`CROQUIS_TEST_DATA` or `../shared/data`).

#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use criterion::{BenchmarkId, Criterion};
use croquis_benches::engine_on;
use croquis_engine::import::{self, ImportedScene};
use croquis_engine::session::{Session, TrajectoryEdit};
use croquis_engine::tools::trajectory::{edit_following, FollowOptions};
use croquis_engine::BackendChoice;
use croquis_reference::kernel::Runner;
use croquis_tests::{data_dir, drawn_request};
use glam::Mat4;
use std::path::Path;
use std::time::{Duration, Instant};

/// A wrist edit: file, clip, controller, interval.
struct Case {
    name: &'static str,
    file: &'static str,
    controller: &'static str,
    first: i32,
    last: i32,
}

const CASES: [Case; 3] = [
    Case {
        name: "cmu-120",
        file: "bvh/cmu_131_01_start_walk_stop.bvh",
        controller: "LeftWrist",
        first: 200,
        last: 319,
    },
    Case {
        name: "cmu-1000",
        file: "bvh/cmu_131_03_start_hop_stop.bvh",
        controller: "LeftWrist",
        first: 100,
        last: 1099,
    },
    Case {
        name: "cesium-arm",
        file: "gltf/CesiumMan.glb",
        controller: "Skeleton_arm_joint_L__2_",
        first: 2,
        last: 20,
    },
];

fn load(data: &Path, file: &str) -> ImportedScene {
    import::load(&data.join(file), &Default::default()).unwrap()
}

fn edit(scene: &ImportedScene, case: &Case, phase: f32) -> TrajectoryEdit {
    TrajectoryEdit {
        request: drawn_request(
            &scene.rig,
            &scene.clips[0],
            case.controller,
            case.first,
            case.last,
            phase,
        ),
        follow: Some(FollowOptions::default()),
    }
}

/// The backends a session is benched on: the engine's CPU route, one CPU
/// thread, and Vulkan when a device opens.
fn sessions() -> Vec<(&'static str, Session)> {
    [
        ("cpu", BackendChoice::Cpu),
        ("cpu-seq", BackendChoice::CpuSeq),
        ("vulkan", BackendChoice::Vulkan),
    ]
    .into_iter()
    .filter_map(|(name, b)| engine_on(b).map(|e| (name, Session::new(e))))
    .collect()
}

fn pose_at(c: &mut Criterion, data: &Path) {
    let mut group = c.benchmark_group("session/pose_at");
    for (name, file, frame) in [
        ("cmu", "bvh/cmu_131_01_start_walk_stop.bvh", 250.5),
        ("cesium", "gltf/CesiumMan.glb", 10.5),
    ] {
        let mut session = Session::new(engine_on(BackendChoice::Cpu).unwrap());
        let ch = session.load_path(&data.join(file), 0).unwrap();
        let mut world = vec![Mat4::IDENTITY; session.rig(ch).unwrap().len()];
        group.bench_function(name, |b| {
            b.iter(|| session.pose_at(ch, frame, &mut world).unwrap())
        });
    }
    // Inside a preview: the frame's chain rotated onto the solve.
    let case = &CASES[0];
    let scene = load(data, case.file);
    let mut session = Session::new(engine_on(BackendChoice::Cpu).unwrap());
    let ch = session.add(scene.clone(), 0).unwrap();
    session
        .preview_trajectory(ch, &edit(&scene, case, 0.0))
        .unwrap();
    let mut world = vec![Mat4::IDENTITY; scene.rig.len()];
    group.bench_function("cmu-in-preview", |b| {
        b.iter(|| session.pose_at(ch, 250.0, &mut world).unwrap())
    });
    group.finish();
}

fn preview(c: &mut Criterion, data: &Path) {
    let mut group = c.benchmark_group("session/preview");
    group.sample_size(20);
    for case in &CASES {
        let scene = load(data, case.file);
        // Two pen positions, alternated: each preview has a new stroke.
        let edits = [edit(&scene, case, 0.0), edit(&scene, case, 0.5)];
        for (backend, mut session) in sessions() {
            let ch = session.add(scene.clone(), 0).unwrap();
            session.preview_trajectory(ch, &edits[0]).unwrap();
            let mut k = 0;
            group.bench_function(BenchmarkId::new(backend, case.name), |b| {
                b.iter(|| {
                    k ^= 1;
                    session.preview_trajectory(ch, &edits[k]).unwrap()
                })
            });
            assert_eq!(session.setups(), 1, "the bench re-set up its edit");
        }
    }
    group.finish();
}

fn commit_and_scratch(c: &mut Criterion, data: &Path) {
    let case = &CASES[0];
    let scene = load(data, case.file);
    let e = edit(&scene, case, 0.0);
    let mut group = c.benchmark_group("session/commit");
    group.sample_size(20);
    let mut session = Session::new(engine_on(BackendChoice::Cpu).unwrap());
    let ch = session.add(scene.clone(), 0).unwrap();
    group.bench_function(case.name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                session.preview_trajectory(ch, &e).unwrap();
                let start = Instant::now();
                session.commit().unwrap();
                total += start.elapsed();
                session.undo(ch).unwrap();
            }
            total
        })
    });
    group.finish();

    let mut group = c.benchmark_group("session/from-scratch");
    group.sample_size(20);
    for (backend, choice) in [
        ("cpu", BackendChoice::Cpu),
        ("vulkan", BackendChoice::Vulkan),
    ] {
        let Some(mut engine) = engine_on(choice) else {
            continue;
        };
        group.bench_function(BenchmarkId::new(backend, case.name), |b| {
            b.iter(|| one_shot(&mut engine, &scene, &e))
        });
    }
    group.finish();
}

fn one_shot<R: Runner>(runner: &mut R, scene: &ImportedScene, e: &TrajectoryEdit) {
    let follow = e.follow.as_ref().unwrap();
    edit_following(runner, &scene.rig, &scene.clips[0], &[], &e.request, follow).unwrap();
}

fn follow_240(c: &mut Criterion, data: &Path) {
    use croquis_engine::tools::chain::{ChainOptions, ChainStop};
    let case = Case {
        name: "cmu-240",
        file: "bvh/cmu_131_01_start_walk_stop.bvh",
        controller: "LeftWrist",
        first: 200,
        last: 439,
    };
    let scene = load(data, case.file);
    let frames = (case.last - case.first + 1) as u64;
    let mut arm = edit(&scene, &case, 0.0);
    arm.follow = Some(FollowOptions {
        chain: ChainOptions {
            stop: ChainStop::Branch,
        },
        ..FollowOptions::default()
    });
    let mut arms = edit(&scene, &case, 0.0);
    arms.request.controllers.push("RightWrist".into());
    arms.follow = Some(FollowOptions {
        chain: ChainOptions {
            stop: ChainStop::Root,
        },
        ..FollowOptions::default()
    });
    let mut arm_fast = arm.clone();
    if let Some(f) = arm_fast.follow.as_mut() {
        f.fabrik.fast = true;
    }
    // The same arm with the proposed joint limits (docs/limits.md), with
    // and without restarts of stalled frames.
    let mut limited = scene.clone();
    limited
        .rig
        .set_limits(croquis_engine::tools::limits::propose(&limited.rig))
        .unwrap();
    let mut arm_no_restarts = arm.clone();
    if let Some(f) = arm_no_restarts.follow.as_mut() {
        f.fabrik.restarts = 0;
    }
    let mut group = c.benchmark_group("session/follow-240");
    group.sample_size(20);
    group.throughput(criterion::Throughput::Elements(frames));
    for (what, e, scene) in [
        ("arm", &arm, &scene),
        ("both-arms", &arms, &scene),
        ("arm-fast", &arm_fast, &scene),
        ("arm-limits", &arm, &limited),
        ("arm-limits-no-restarts", &arm_no_restarts, &limited),
    ] {
        for (backend, mut session) in sessions() {
            let ch = session.add(scene.clone(), 0).unwrap();
            group.bench_function(BenchmarkId::new(format!("preview-{backend}"), what), |b| {
                b.iter(|| session.preview_trajectory(ch, e).unwrap())
            });
        }
        for (backend, choice) in [
            ("cpu", BackendChoice::Cpu),
            ("vulkan", BackendChoice::Vulkan),
        ] {
            let Some(mut engine) = engine_on(choice) else {
                continue;
            };
            group.bench_function(BenchmarkId::new(format!("one-shot-{backend}"), what), |b| {
                b.iter(|| one_shot(&mut engine, scene, e))
            });
        }
    }
    group.finish();
}

fn all(c: &mut Criterion) {
    let Some(data) = data_dir() else { return };
    pose_at(c, &data);
    preview(c, &data);
    commit_and_scratch(c, &data);
    follow_240(c, &data);
}

criterion::criterion_group!(group, all);
criterion::criterion_main!(group);
