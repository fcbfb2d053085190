//! What a contact costs (issue 15): two CMU 131_01 characters holding
//! hands, A's right wrist redrawn over 240 frames (200..=439) with its arm
//! following; B's left hand held to it over every frame. `alone`: the same
//! edit without the contact (`edit_following`); `held`: with it
//! (`edit_with_contacts`, B's arm solved as a second batch onto A's keyed
//! hand). Engine CPU route, one CPU thread, and Vulkan, in one run:
//! `cargo bench -p croquis-benches --bench contacts`. Frames per second
//! from the throughput.

#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use criterion::{BenchmarkId, Criterion};
use croquis_benches::engine_on;
use croquis_engine::import;
use croquis_engine::model::clip::Clip;
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::contact::{
    edit_with_contacts, Character, Contact, ContactMode, ContactTo,
};
use croquis_engine::tools::trajectory::{edit_following, FollowOptions};
use croquis_engine::BackendChoice;
use croquis_tests::{data_dir, drawn_request};
use glam::Mat4;

const FIRST: i32 = 200;
const LAST: i32 = 439;

/// A and B, B placed with its left wrist on A's right wrist at `FIRST`.
fn pair(rig: &Rig, clip: &Clip) -> Rig {
    let at = |name: &str| {
        clip.sample(rig, FIRST as f32).world_positions(rig)[rig.require(name).unwrap()]
    };
    let mut b = rig.clone();
    let shift = at("RightWrist") - at("LeftWrist");
    b.set_root_parent(Mat4::from_translation(shift) * b.root_parent());
    b
}

fn contacts(c: &mut Criterion) {
    let Some(data) = data_dir() else { return };
    let scene = import::load(
        &data.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    let (a, clip) = (&scene.rig, &scene.clips[0]);
    let b = pair(a, clip);
    let request = drawn_request(a, clip, "RightWrist", FIRST, LAST, 0.0);
    let follow = FollowOptions::default();
    let characters = [Character { rig: a, clip }, Character { rig: &b, clip }];
    let held = [Contact {
        character: 1,
        controller: b.require("LeftWrist").unwrap(),
        to: ContactTo::Controller {
            character: 0,
            controller: a.require("RightWrist").unwrap(),
        },
        first: FIRST,
        last: LAST,
        mode: ContactMode::Follow,
    }];
    let mut group = c.benchmark_group("contacts/cmu-240");
    group.sample_size(20);
    group.throughput(criterion::Throughput::Elements((LAST - FIRST + 1) as u64));
    for (name, choice) in [
        ("cpu", BackendChoice::Cpu),
        ("cpu-seq", BackendChoice::CpuSeq),
        ("vulkan", BackendChoice::Vulkan),
    ] {
        let Some(mut engine) = engine_on(choice) else {
            continue;
        };
        group.bench_function(BenchmarkId::new(name, "alone"), |bench| {
            bench.iter(|| edit_following(&mut engine, a, clip, &[], &request, &follow).unwrap())
        });
        group.bench_function(BenchmarkId::new(name, "held"), |bench| {
            bench.iter(|| {
                edit_with_contacts(&mut engine, &characters, 0, &request, &follow, &held).unwrap()
            })
        });
    }
    group.finish();
}

criterion::criterion_group!(group, contacts);
criterion::criterion_main!(group);
