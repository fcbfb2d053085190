//! Trajectory edits of an FK end carry its chain (§5.5): the CMU left wrist
//! redrawn over 60 frames, FABRIK (kernel 2) at every frame on the CPU and
//! on Vulkan, rotations re-keyed by RDP.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import;
use croquis_engine::model::camera::framing_camera;
use croquis_engine::model::camera::CameraTrack;
use croquis_engine::model::clip::Clip;
use croquis_engine::model::rig::Rig;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::tools::chain::{ChainOptions, ChainStop};
use croquis_engine::tools::trajectory::edit as apply_edit;
use croquis_engine::tools::trajectory::follow::{FollowOptions, FollowPlan};
use croquis_engine::tools::trajectory::{EditOptions, EditRequest, EditResult, Space};
use croquis_engine::Ran;
use croquis_reference::kernel::CpuRunner;
use croquis_reference::kernels::fabrik::Fabrik;
use croquis_reference::layout::FabrikOut;
use croquis_tests::{assert_no_validation_messages, data_dir, gpu_engine};
use glam::{Vec2, Vec3};

const ARM: [&str; 4] = ["LeftShoulder", "LeftElbow", "LeftWrist", "lhand"];

/// The wrist's own trail, 25 px higher, as the stroke over frames 200..=260.
fn wrist_edit(rig: &Rig, clip: &Clip) -> EditResult {
    let (first, last) = (200, 260);
    let camera = CameraTrack::fixed(framing_camera(
        rig,
        clip,
        (first, last),
        Vec2::new(960.0, 540.0),
    ));
    let old = croquis_engine::tools::trajectory::space::controller_trail(
        rig,
        clip,
        &[],
        "LeftWrist",
        first,
        last,
        first,
        &camera,
        &Space::Global,
    )
    .unwrap();
    let stroke = old
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| StrokeSample {
            x: p.x,
            y: p.y - 25.0,
            t: k as f32 / 120.0,
            frame: None,
        })
        .collect();
    let request = EditRequest {
        controllers: vec!["LeftWrist".into()],
        first_frame: first,
        last_frame: last,
        current_frame: first,
        stroke,
        camera,
        space: Space::Global,
        options: EditOptions {
            rdp_tolerance: 0.0,
            ..Default::default()
        },
    };
    apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &request).unwrap()
}

fn options(rig: &Rig, rdp_percent: f32) -> FollowOptions {
    let shoulder = rig.require("LeftShoulder").unwrap();
    FollowOptions {
        chain: ChainOptions {
            stop: ChainStop::At(shoulder),
        },
        rdp_percent,
        ..Default::default()
    }
}

fn bone_lengths(rig: &Rig, clip: &Clip, frame: f32) -> Vec<f32> {
    let w = clip.sample(rig, frame).world_positions(rig);
    ARM.windows(2)
        .map(|p| w[rig.require(p[0]).unwrap()].distance(w[rig.require(p[1]).unwrap()]))
        .collect()
}

#[test]
fn the_arm_follows_the_redrawn_wrist_at_every_frame() {
    let Some(dir) = data_dir() else { return };
    let scene = import::load(
        &dir.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let edit = wrist_edit(rig, clip);
    let targets = &edit.controllers[0].targets;
    assert_eq!(targets.len(), 61, "61 frames edited");
    let wrist = rig.require("LeftWrist").unwrap();
    let reach: f32 = bone_lengths(rig, clip, 200.0)[..2].iter().sum();

    let plan = FollowPlan::new(rig, clip, &[], &edit, &options(rig, 0.0)).unwrap();
    let followed = plan
        .finish(&plan.run(&mut CpuRunner::Fast).unwrap())
        .unwrap();
    let tol = 1e-3 * reach;
    assert!(
        followed.max_end_error <= tol,
        "solver: wrist {} off its target (reach {reach})",
        followed.max_end_error
    );
    let mut worst_pos = 0.0f32;
    let mut worst_len = 0.0f32;
    for (k, target) in targets.iter().enumerate() {
        let f = (200 + k) as f32;
        let w = followed.clip.sample(rig, f).world_positions(rig);
        worst_pos = worst_pos.max(w[wrist].distance(*target));
        for (new, old) in bone_lengths(rig, &followed.clip, f)
            .iter()
            .zip(bone_lengths(rig, clip, f))
        {
            worst_len = worst_len.max((new - old).abs() / old.max(1e-6));
        }
    }
    eprintln!(
        "CMU wrist follow: reach {reach:.3}, max wrist error {worst_pos:.2e} ({:.2e} × reach), max bone length change {worst_len:.2e}, iterations ≤ {}",
        worst_pos / reach,
        followed.iterations.iter().max().unwrap()
    );
    assert!(
        worst_pos <= tol,
        "keyed clip: wrist {worst_pos} off its target at some frame"
    );
    assert!(worst_len <= 1e-5, "bone lengths kept: {worst_len}");
    let untouched = followed.clip.sample(rig, 150.0).world_positions(rig);
    let before = clip.sample(rig, 150.0).world_positions(rig);
    assert!(
        untouched[wrist].distance(before[wrist]) < 1e-6 * reach,
        "frames outside the interval keep their pose"
    );

    let reduced = FollowPlan::new(rig, clip, &[], &edit, &options(rig, 5.0)).unwrap();
    let thin = reduced
        .finish(&reduced.run(&mut CpuRunner::Fast).unwrap())
        .unwrap();
    let (all_keys, few_keys): (usize, usize) = (
        followed.keys.iter().map(|k| k.1).sum(),
        thin.keys.iter().map(|k| k.1).sum(),
    );
    eprintln!("rotation keys in the interval: {all_keys} at 0 %, {few_keys} at 5 %");
    assert!(
        few_keys < all_keys / 2,
        "RDP at 5 % thins the rotation keys: {few_keys} of {all_keys}"
    );
}

#[test]
fn vulkan_solves_the_follow_batch_like_the_cpu() {
    let Some(dir) = data_dir() else { return };
    let Some(engine) = gpu_engine() else { return };
    let scene = import::load(
        &dir.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let edit = wrist_edit(rig, clip);
    let plan = FollowPlan::new(rig, clip, &[], &edit, &options(rig, 0.0)).unwrap();
    let cpu = plan.run(&mut CpuRunner::Fast).unwrap();
    let p = &plan.problem;
    let mut session = engine.session::<Fabrik>(&p.links).unwrap();
    let mut gpu = vec![FabrikOut::default(); p.output_len()];
    session
        .run_on(Ran::Vulkan, &p.params, &p.items, &mut gpu)
        .unwrap();
    let reach = bone_lengths(rig, clip, 200.0)[..2].iter().sum::<f32>();
    let worst = cpu
        .iter()
        .zip(&gpu)
        .map(|(a, b)| Vec3::from(a.position).distance(Vec3::from(b.position)))
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 1e-4 * reach,
        "CPU vs Vulkan: {worst} (reach {reach})"
    );
    let a = plan.finish(&cpu).unwrap();
    let b = plan.finish(&gpu).unwrap();
    assert!(
        (a.max_end_error - b.max_end_error).abs() <= 1e-4 * reach,
        "same end error on both backends"
    );
    assert_no_validation_messages(&engine);
}
