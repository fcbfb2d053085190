//! Projection kernel: CPU sequential, CPU rayon and Vulkan on ≥ 10⁶ seeded
//! points seen by 12 cameras (a fixed set plus an animated track).

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::model::camera::{Camera, Projection};
use croquis_engine::Ran;
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_reference::kernels::project::Project;
use croquis_reference::layout::{CameraGpu, ProjectItem, ProjectParams, ScreenPoint};
use croquis_tests::{assert_close, assert_no_validation_messages, gpu_engine, Pcg32};
use glam::{Vec2, Vec3};

/// Stated tolerance: 1e-4 px between backends.
const PX_TOL: f32 = 1e-4;

fn cameras() -> Vec<CameraGpu> {
    let vp = Vec2::new(1280.0, 720.0);
    let mut cams: Vec<CameraGpu> = (0..8)
        .map(|i| {
            let a = i as f32 * 0.8;
            Camera::look_at(
                Vec3::new(4.0 * a.cos(), 1.5, 4.0 * a.sin()),
                Vec3::new(0.0, 1.0, 0.0),
                0.7,
                vp,
            )
            .to_gpu()
        })
        .collect();
    let mut ortho = Camera::look_at(Vec3::new(0.0, 1.0, 6.0), Vec3::new(0.0, 1.0, 0.0), 0.7, vp);
    ortho.projection = Projection::Orthographic {
        height: 3.0,
        near: 0.01,
        far: 100.0,
    };
    cams.push(ortho.to_gpu());
    // An animated camera: a dolly over 4 frames.
    cams.extend((0..4).map(|f| {
        Camera::look_at(
            Vec3::new(-2.0 + f as f32, 1.2, 5.0),
            Vec3::new(0.0, 0.9, 0.0),
            0.9,
            vp,
        )
        .to_gpu()
    }));
    cams
}

fn points(n: usize, cams: u32, seed: u64) -> Vec<ProjectItem> {
    let mut rng = Pcg32::new(seed);
    (0..n)
        .map(|_| ProjectItem {
            position: [
                rng.range(-1.5, 1.5),
                rng.range(-0.2, 2.2),
                rng.range(-1.5, 1.5),
            ],
            camera: rng.next_u32() % cams,
        })
        .collect()
}

fn flat(out: &[ScreenPoint]) -> (Vec<f32>, Vec<u32>) {
    (
        out.iter()
            .flat_map(|s| [s.pixel[0], s.pixel[1], s.depth])
            .collect(),
        out.iter().map(|s| s.flags).collect(),
    )
}

#[test]
fn rayon_equals_sequential_bit_for_bit() {
    let cams = cameras();
    let items = points(200_000, cams.len() as u32, 7);
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut a = vec![ScreenPoint::default(); items.len()];
    let mut b = a.clone();
    CpuRunner::Seq
        .run::<Project>(&params, &cams, &items, &mut a)
        .unwrap();
    CpuRunner::Rayon
        .run::<Project>(&params, &cams, &items, &mut b)
        .unwrap();
    assert!(
        a == b,
        "the rayon driver must reproduce the sequential one exactly"
    );
}

#[test]
fn vulkan_matches_cpu_on_a_million_points() {
    let Some(engine) = gpu_engine() else { return };
    let cams = cameras();
    let items = points(1_000_000, cams.len() as u32, 42);
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut session = engine.session::<Project>(&cams).unwrap();
    let mut cpu = vec![ScreenPoint::default(); items.len()];
    let mut gpu = cpu.clone();
    session.run_on(Ran::Cpu, &params, &items, &mut cpu).unwrap();
    let report = session
        .run_on(Ran::Vulkan, &params, &items, &mut gpu)
        .unwrap();
    let (c, cf) = flat(&cpu);
    let (g, gf) = flat(&gpu);
    assert_eq!(cf, gf, "behind-camera flags agree");
    let worst = assert_close("project px", &c, &g, PX_TOL, 0.0);
    eprintln!(
        "projection: max |cpu - vulkan| = {worst:e} px over {} points, {report:?}",
        items.len()
    );
    assert_no_validation_messages(&engine);
}

#[test]
fn batches_over_the_range_limit_split_into_aligned_dispatches() {
    let options = croquis_engine::EngineOptions {
        max_dispatch_bytes: Some(64 * 1024),
        ..Default::default()
    };
    let Some(engine) = croquis_tests::gpu_engine_with(options) else {
        return;
    };
    let cams = cameras();
    let items = points(100_003, cams.len() as u32, 11);
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut session = engine.session::<Project>(&cams).unwrap();
    let mut cpu = vec![ScreenPoint::default(); items.len()];
    let mut gpu = cpu.clone();
    session
        .run_on(Ran::CpuSeq, &params, &items, &mut cpu)
        .unwrap();
    let report = session
        .run_on(Ran::Vulkan, &params, &items, &mut gpu)
        .unwrap();
    let dispatches = report.gpu.map_or(0, |g| g.dispatches);
    assert!(
        dispatches >= 25,
        "a 1.6 MB batch under a 64 KiB cap needs ≥ 25 dispatches, got {dispatches}"
    );
    assert!(cpu == gpu, "split dispatches reproduce the CPU exactly");
    assert_no_validation_messages(&engine);
}

#[test]
fn a_table_over_the_range_limit_is_a_typed_error() {
    let options = croquis_engine::EngineOptions {
        max_dispatch_bytes: Some(1024),
        ..Default::default()
    };
    let Some(engine) = croquis_tests::gpu_engine_with(options) else {
        return;
    };
    let cams = cameras();
    let err = engine.session::<Project>(&cams).err();
    assert!(
        matches!(
            err,
            Some(croquis_engine::EngineError::TooLarge {
                what: "resident table",
                ..
            })
        ),
        "13 cameras (2288 bytes) over a 1 KiB range: {err:?}"
    );
    assert_no_validation_messages(&engine);
}

#[test]
fn small_batches_stay_on_the_cpu_when_routed() {
    let options = croquis_engine::EngineOptions {
        gpu_min_works: Some(4096),
        ..Default::default()
    };
    let Some(engine) = croquis_tests::gpu_engine_with(options) else {
        return;
    };
    let cams = cameras();
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut session = engine.session::<Project>(&cams).unwrap();
    let mut routed = |n: usize| {
        let items = points(n, cams.len() as u32, 5);
        let mut out = vec![ScreenPoint::default(); n];
        session.run(&params, &items, &mut out).unwrap().ran
    };
    assert_eq!(
        routed(64),
        Ran::Cpu,
        "one frame of 64 controllers must not pay a GPU round trip"
    );
    assert_eq!(
        routed(100_000),
        Ran::Vulkan,
        "a large batch goes to the device"
    );
    assert_no_validation_messages(&engine);
}

#[test]
fn bad_camera_index_is_flagged_on_both_backends() {
    let Some(engine) = gpu_engine() else { return };
    let cams = cameras();
    let items = vec![ProjectItem {
        position: [0.0; 3],
        camera: 999,
    }];
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut session = engine.session::<Project>(&cams).unwrap();
    for ran in [Ran::CpuSeq, Ran::Vulkan] {
        let mut out = vec![ScreenPoint::default()];
        session.run_on(ran, &params, &items, &mut out).unwrap();
        assert_eq!(
            out[0].flags,
            croquis_reference::layout::SCREEN_BAD_CAMERA,
            "{ran:?}"
        );
    }
    assert_no_validation_messages(&engine);
}

#[test]
fn projected_points_lie_on_their_pixel_rays() {
    // Independent of either backend: the ray through the projected pixel
    // passes through the world point.
    let cams = cameras();
    let items = points(10_000, cams.len() as u32, 3);
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut out = vec![ScreenPoint::default(); items.len()];
    CpuRunner::Seq
        .run::<Project>(&params, &cams, &items, &mut out)
        .unwrap();
    for (item, s) in items.iter().zip(&out) {
        let cam = &cams[item.camera as usize];
        let ray = croquis_engine::model::camera::screen_ray(cam, Vec2::from(s.pixel));
        let p = Vec3::from(item.position);
        let dist = (p - ray.origin).cross(ray.dir).length();
        assert!(dist < 1e-3, "point {p} is {dist} m off its pixel ray");
    }
}

/// The engine as a [`Runner`]: every route gives the reference's bytes, the
/// device keeps a kernel's table resident (uploaded again only when it
/// changes), and each run is logged with where it went.
#[test]
fn the_engine_runner_routes_logs_and_keeps_tables_resident() {
    use croquis_engine::{BackendChoice, Engine, EngineOptions};
    let cams = cameras();
    let items = points(20_000, cams.len() as u32, 9);
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut want = vec![ScreenPoint::default(); items.len()];
    CpuRunner::Seq
        .run::<Project>(&params, &cams, &items, &mut want)
        .unwrap();
    for (choice, ran) in [
        (BackendChoice::CpuSeq, Ran::CpuSeq),
        (BackendChoice::CpuRayon, Ran::CpuRayon),
        (BackendChoice::Cpu, Ran::Cpu),
    ] {
        let mut engine = Engine::new(&EngineOptions {
            backend: choice,
            ..EngineOptions::default()
        })
        .unwrap();
        let mut out = vec![ScreenPoint::default(); items.len()];
        assert_eq!(
            engine
                .run::<Project>(&params, &cams, &items, &mut out)
                .unwrap(),
            ran,
            "{choice:?}"
        );
        assert!(out == want, "{choice:?} reproduces the reference");
        let steps = engine.take_steps();
        assert_eq!(steps.len(), 1, "one step logged");
        assert_eq!(
            (steps[0].kernel, steps[0].works),
            ("project", items.len()),
            "logged"
        );
        assert_eq!(engine.table_uploads(), 0, "the CPU uploads nothing");
    }
    let Some(mut engine) = gpu_engine() else {
        return;
    };
    let mut out = vec![ScreenPoint::default(); items.len()];
    for _ in 0..3 {
        let ran = engine
            .run::<Project>(&params, &cams, &items, &mut out)
            .unwrap();
        assert_eq!(ran, Ran::Vulkan, "forced to the device");
        assert!(out == want, "Vulkan reproduces the reference");
    }
    assert_eq!(engine.table_uploads(), 1, "same table: uploaded once");
    let moved: Vec<_> = cams.iter().rev().copied().collect();
    let mut want_moved = vec![ScreenPoint::default(); items.len()];
    CpuRunner::Seq
        .run::<Project>(&params, &moved, &items, &mut want_moved)
        .unwrap();
    engine
        .run::<Project>(&params, &moved, &items, &mut out)
        .unwrap();
    assert_eq!(
        engine.table_uploads(),
        2,
        "a changed table is uploaded again"
    );
    assert!(out == want_moved, "the new table is the one used");
    let steps = engine.take_steps();
    assert!(
        steps.len() == 4
            && steps
                .iter()
                .all(|s| s.ran == Ran::Vulkan && s.driver.is_none()),
        "{steps:?}"
    );
    eprintln!(
        "engine runner: 4 device runs, 2 table uploads; {}",
        steps[0]
    );
    assert_no_validation_messages(&engine);
}

/// A device filter that matches nothing is a typed error (and, with
/// `auto`, a CPU fallback), never a crash in the error path's teardown.
#[test]
fn a_device_filter_matching_nothing_is_a_typed_error() {
    use croquis_engine::{BackendChoice, Engine, EngineError, EngineOptions, Validation};
    for _ in 0..3 {
        let options = EngineOptions {
            backend: BackendChoice::Vulkan,
            validation: Validation::Off,
            device_filter: Some("no device is called this".into()),
            ..EngineOptions::default()
        };
        match Engine::new(&options) {
            Err(EngineError::NoDevice(why)) => eprintln!("no match: {why}"),
            Err(EngineError::Loader(why)) => eprintln!("no Vulkan loader here: {why}"),
            Err(other) => panic!("unexpected error: {other}"),
            Ok(_) => panic!("a filter that matches nothing opened a device"),
        }
        let auto = Engine::new(&EngineOptions {
            backend: BackendChoice::Auto,
            ..options
        })
        .unwrap();
        assert!(auto.device_info().is_none(), "auto falls back to the CPU");
    }
}
