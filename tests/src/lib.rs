//! Shared support for the cross-crate tests: the GPU engine under
//! validation, seeded inputs, and mismatch reports.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::{BackendChoice, Engine, EngineOptions, Validation};

/// Opens the Vulkan engine with the validation layer on.
///
/// Returns `None` (after printing why) only when no device is present and
/// `CROQUIS_REQUIRE_GPU` is not `1`; with it set, a missing device panics,
/// so a GPU test can never skip silently on CI.
pub fn gpu_engine() -> Option<Engine> {
    gpu_engine_with(EngineOptions {
        backend: BackendChoice::Vulkan,
        ..Default::default()
    })
}

/// [`gpu_engine`] with other options (validation and the device filter are
/// always set here). With [`BackendChoice::Auto`] the engine routes by size.
pub fn gpu_engine_with(options: EngineOptions) -> Option<Engine> {
    let options = EngineOptions {
        validation: Validation::Required,
        device_filter: std::env::var("CROQUIS_DEVICE").ok(),
        gpu_min_works: options.gpu_min_works.or(Some(0)),
        ..options
    };
    let opened = Engine::new(&options).and_then(|e| match e.fallback_reason() {
        Some(why) => Err(croquis_engine::EngineError::Unavailable(why.to_string())),
        None => Ok(e),
    });
    match opened {
        Ok(e) => {
            let info = e.device_info().expect("a Vulkan engine has a device");
            eprintln!(
                "GPU test on `{}` ({}), validation layer on",
                info.name, info.device_type
            );
            Some(e)
        }
        Err(err) if std::env::var("CROQUIS_REQUIRE_GPU").as_deref() != Ok("1") => {
            eprintln!("SKIPPING GPU TEST: no Vulkan device ({err}); set CROQUIS_REQUIRE_GPU=1 to make this a failure");
            None
        }
        Err(err) => panic!("CROQUIS_REQUIRE_GPU=1 but no Vulkan device: {err}"),
    }
}

/// An [`BackendChoice::Auto`] engine under validation with the routing
/// threshold `gpu_min_works` (`None`: the engine's default for its
/// device); call [`gpu_engine`] first so a missing device is reported.
pub fn routing_engine(gpu_min_works: Option<usize>) -> Engine {
    Engine::new(&EngineOptions {
        backend: BackendChoice::Auto,
        validation: Validation::Required,
        device_filter: std::env::var("CROQUIS_DEVICE").ok(),
        gpu_min_works,
        ..EngineOptions::default()
    })
    .expect("the Auto engine opens")
}

/// Fails the test if the validation layer reported anything.
pub fn assert_no_validation_messages(engine: &Engine) {
    let messages = engine.take_validation_messages();
    assert!(
        messages.is_empty(),
        "{} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
}

/// PCG32 (O'Neill), seeded: reproducible inputs without a dependency.
pub struct Pcg32 {
    state: u64,
}

impl Pcg32 {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        let mut r = Self { state: 0 };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// Next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }

    /// A direction uniform on the sphere (rejection from the unit ball).
    pub fn unit_vector(&mut self) -> glam::Vec3 {
        loop {
            let v = glam::Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            if v.length() <= 1.0 {
                if let Some(u) = v.try_normalize() {
                    return u;
                }
            }
        }
    }
}

/// Compares two float sequences; on failure lists the first 10 mismatches
/// with index, absolute and relative difference. Returns the max abs diff.
pub fn assert_close(label: &str, a: &[f32], b: &[f32], abs_tol: f32, rel_tol: f32) -> f32 {
    assert_eq!(a.len(), b.len(), "{label}: lengths differ");
    let mut worst = 0.0f32;
    let mut bad = Vec::new();
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        let same_nan = x.is_nan() && y.is_nan();
        if !same_nan {
            worst = worst.max(d);
        }
        let within = d <= abs_tol + rel_tol * x.abs().max(y.abs());
        if !same_nan && !within {
            bad.push(format!(
                "  [{i}] {x} vs {y}: abs {d:e}, rel {:e}",
                d / x.abs().max(y.abs()).max(f32::MIN_POSITIVE)
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "{label}: {} mismatches (first 10):\n{}",
        bad.len(),
        bad[..bad.len().min(10)].join("\n")
    );
    worst
}

/// The shared real-data folder (`CROQUIS_TEST_DATA`, default
/// `../shared/data`). `None` (after a loud line on stderr) when it is
/// missing, unless `CROQUIS_REQUIRE_DATA=1`, which makes that a failure.
pub fn data_dir() -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("CROQUIS_TEST_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data").into());
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var("CROQUIS_REQUIRE_DATA").as_deref() != Ok("1"),
        "CROQUIS_REQUIRE_DATA=1 but {} is missing",
        dir.display()
    );
    eprintln!(
        "!!!!! SKIPPED: test data folder {} not found (set CROQUIS_TEST_DATA) !!!!!",
        dir.display()
    );
    None
}

/// The folder of the JavaScript checks (`tests/js`: the Khronos glTF
/// validator and three.js), when `node` and the npm packages are there
/// (`npm ci --prefix tests/js`, which `.ci/run` does).
///
/// Returns `None` after a loud notice when they are missing and
/// `CROQUIS_REQUIRE_NODE` is not `1`; with it set (`.ci/run`), a missing
/// node or package fails the test.
pub fn js_dir() -> Option<std::path::PathBuf> {
    let dir = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/js"));
    let node = std::process::Command::new("node").arg("--version").output();
    let missing = match node {
        Err(e) => Some(format!("node does not run: {e}")),
        Ok(_) => ["gltf-validator", "three"]
            .iter()
            .find(|p| !dir.join("node_modules").join(p).is_dir())
            .map(|p| format!("npm package {p} is missing (npm ci --prefix tests/js)")),
    };
    let Some(why) = missing else {
        return Some(dir);
    };
    assert!(
        std::env::var("CROQUIS_REQUIRE_NODE").as_deref() != Ok("1"),
        "CROQUIS_REQUIRE_NODE=1 but {why}"
    );
    eprintln!("!!!!! SKIPPED: {why}; set CROQUIS_REQUIRE_NODE=1 to make this a failure !!!!!");
    None
}

/// A fresh, empty scratch folder in the temporary directory.
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("croquis-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// The shared files the export tests edit: file (under the data folder),
/// clip index, controller, edit interval.
pub const EDITS: [(&str, usize, &str, i32, i32); 6] = [
    ("gltf/CesiumMan.glb", 0, "Skeleton_arm_joint_L__2_", 2, 20),
    ("gltf/Fox.glb", 1, "b_LeftForeArm_010", 2, 15),
    ("gltf/RiggedSimple.glb", 0, "Bone.001", 2, 20),
    ("gltf/SimpleSkin.gltf", 0, "node2", 2, 20),
    (
        "bvh/cmu_131_01_start_walk_stop.bvh",
        0,
        "LeftWrist",
        200,
        260,
    ),
    (
        "bvh/cmu_131_03_start_hop_stop.bvh",
        0,
        "LeftWrist",
        100,
        160,
    ),
];

/// A trajectory edit as an animator draws one: the controller's own trail
/// over `first..=last`, shifted and waved by a few percent of the frame,
/// with its chain following by FABRIK (CPU). Returns the edited clip.
pub fn drawn_edit(
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
    controller: &str,
    first: i32,
    last: i32,
) -> croquis_engine::model::clip::Clip {
    use croquis_engine::tools::trajectory::{edit_following, FollowOptions};
    let request = drawn_request(rig, clip, controller, first, last, 0.0);
    let mut runner = croquis_engine::CpuRunner::Fast;
    edit_following(
        &mut runner,
        rig,
        clip,
        &[],
        &request,
        &FollowOptions::default(),
    )
    .expect("edit")
    .follow
    .clip
}

/// The request of [`drawn_edit`], its wave shifted by `phase` (a pen that
/// moves between two previews).
pub fn drawn_request(
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
    controller: &str,
    first: i32,
    last: i32,
    phase: f32,
) -> croquis_engine::tools::trajectory::EditRequest {
    use croquis_engine::model::camera::{framing_camera, CameraTrack};
    use croquis_engine::model::stroke::StrokeSample;
    use croquis_engine::tools::trajectory::{
        space::controller_trail, EditOptions, EditRequest, Space,
    };
    let viewport = glam::Vec2::new(1280.0, 720.0);
    let camera = CameraTrack::fixed(framing_camera(rig, clip, (first, last), viewport));
    let trail = controller_trail(
        rig,
        clip,
        &[],
        controller,
        first,
        last,
        first,
        &camera,
        &Space::Global,
    )
    .expect("trail");
    let stroke = trail
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let s = k as f32 / 3.0 + phase;
            StrokeSample {
                x: p.x + 12.0 + 10.0 * s.sin(),
                y: p.y - 15.0 + 8.0 * s.cos(),
                t: k as f32 / clip.frame_rate(),
                frame: None,
            }
        })
        .collect();
    EditRequest {
        controllers: vec![controller.into()],
        first_frame: first,
        last_frame: last,
        current_frame: first,
        stroke,
        camera,
        space: Space::Global,
        options: EditOptions {
            rdp_tolerance: 1.0,
            ..EditOptions::default()
        },
    }
}

/// World positions of every controller at each whole frame of `frames`.
pub fn world_positions(
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
    frames: std::ops::RangeInclusive<i32>,
) -> Vec<Vec<glam::Vec3>> {
    frames
        .map(|f| clip.sample(rig, f as f32).world_positions(rig))
        .collect()
}

/// Diagonal of the box holding every controller over the clip's frames.
pub fn clip_diagonal(
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
) -> f32 {
    let (a, b) = clip.frame_range().unwrap_or((0.0, 0.0));
    let mut lo = glam::Vec3::splat(f32::INFINITY);
    let mut hi = glam::Vec3::splat(f32::NEG_INFINITY);
    for frame in world_positions(rig, clip, a.floor() as i32..=b.ceil() as i32) {
        for p in frame {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    (hi - lo).length()
}

/// `CesiumMan.glb` without its animations, as `cesium-rest.glb` in `dir`:
/// a rigged character as users find one, never animated.
pub fn unanimated_cesium(data: &std::path::Path, dir: &std::path::Path) -> std::path::PathBuf {
    let glb = std::fs::read(data.join("gltf/CesiumMan.glb")).expect("CesiumMan.glb");
    let json_len = u32::from_le_bytes(glb[12..16].try_into().expect("4 bytes")) as usize;
    let mut doc: serde_json::Value =
        serde_json::from_slice(&glb[20..20 + json_len]).expect("GLB JSON");
    if let Some(fields) = doc.as_object_mut() {
        fields.remove("animations");
    }
    let mut json = serde_json::to_vec(&doc).expect("JSON");
    json.resize(json.len().next_multiple_of(4), b' ');
    let bin = &glb[20 + json_len..];
    let mut out = glb[..8].to_vec();
    out.extend_from_slice(&((12 + 8 + json.len() + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(bin);
    let path = dir.join("cesium-rest.glb");
    std::fs::write(&path, out).expect("written");
    path
}
