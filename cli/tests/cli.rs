//! The `croquis` binary end to end: exit codes, files written, nothing
//! overwritten.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::PathBuf;
use std::process::Command;

fn croquis() -> Command {
    // Vulkan runs under the validation layer; any message fails the command.
    let mut c = Command::new(env!("CARGO_BIN_EXE_croquis"));
    c.env("CROQUIS_VALIDATION", "1");
    c
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("croquis-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn demo_writes_its_files_and_never_overwrites_them() {
    let dir = scratch("demo");
    let out = croquis()
        .args(["demo", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(dir.join("pose.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.contains("<svg"),
        "an SVG document"
    );
    assert!(svg.contains("HandL"), "controllers are labelled");
    for pic in [
        "select.svg",
        "surface.svg",
        "trajectory.svg",
        "arm_follow.svg",
        "loa_pose.svg",
        "pose_lines.svg",
        "ghost_loop.svg",
        "ghost_pose.svg",
        "scene_pose.svg",
    ] {
        let text = std::fs::read_to_string(dir.join(pic)).unwrap();
        assert!(
            text.contains("<svg") && (text.contains("<path") || text.contains("<polyline")),
            "{pic} draws something"
        );
    }
    let surface: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("surface.json")).unwrap()).unwrap();
    assert_eq!(
        surface["frames"].as_array().map(Vec::len),
        Some(49),
        "a line of action at every frame 0..=48"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("bodyline: "),
        "the selection is printed: {stdout}"
    );
    let again = croquis()
        .args(["demo", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        !again.status.success(),
        "a second run into the same folder must refuse"
    );
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("exists"),
        "and say why"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("pose.svg")).unwrap(),
        svg,
        "the first SVG is untouched"
    );
}

#[test]
fn rig_check_reports_a_located_error_and_exits_1() {
    let dir = scratch("rig");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\n  \"root\": {\n    \"name\": \"COG\",\n    \"children\": [ { \"name\": \"Hip\" ]\n  }\n}\n").unwrap();
    let out = croquis().args(["rig", "check"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "malformed rig exits 1");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 4"), "the error names the line: {err}");
}

#[test]
fn rig_check_accepts_the_demo_rig() {
    let dir = scratch("rigok");
    let out = croquis()
        .args(["demo", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "demo ran");
    let out = croquis()
        .args(["rig", "check"])
        .arg(dir.join("rig.json"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the demo rig round-trips: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn kernel_compare_passes_on_a_projection_batch() {
    let dir = scratch("kernel");
    let batch = dir.join("batch.json");
    let cam = croquis_engine::demo::camera().to_gpu();
    let items: Vec<_> = (0..500)
        .map(|i| {
            let t = i as f32 * 0.01;
            serde_json::json!({ "position": [t.sin(), 1.0 + t.cos(), 0.2 * t], "camera": 0 })
        })
        .collect();
    let json = serde_json::json!({ "params": { "camera_count": 1, "pad": [0, 0, 0] }, "table": [cam], "items": items });
    std::fs::write(&batch, json.to_string()).unwrap();
    let out = croquis()
        .args(["kernel", "project", "--compare", "--input"])
        .arg(&batch)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let gpu_required = std::env::var("CROQUIS_REQUIRE_GPU").as_deref() == Ok("1");
    if gpu_required {
        assert!(
            out.status.success(),
            "compare passes on every backend: {text}"
        );
        assert!(
            text.contains("\"vulkan\""),
            "the Vulkan backend was compared: {text}"
        );
    }
    assert!(text.contains("\"cpu\""), "rayon was compared: {text}");
    let written = dir.join("out.json");
    let run = croquis()
        .args(["kernel", "project", "--input"])
        .arg(&batch)
        .arg("--output")
        .arg(&written)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "plain run: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let outputs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&written).unwrap()).unwrap();
    assert_eq!(
        outputs["outputs"].as_array().map(Vec::len),
        Some(500),
        "one output per item"
    );
}

#[test]
fn kernel_rejects_malformed_batches_with_the_position() {
    let dir = scratch("badbatch");
    let batch = dir.join("batch.json");
    std::fs::write(&batch, "{ \"params\": { \"camera_count\": 1, \"pad\": [0,0,0] }, \"table\": [], \"items\": [ {\"position\": [1, 2], \"camera\": 0} ] }").unwrap();
    let out = croquis()
        .args(["kernel", "project", "--input"])
        .arg(&batch)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "malformed batch exits 1");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("column"),
        "the error is located"
    );
    let unknown = croquis()
        .args(["kernel", "nope", "--input"])
        .arg(&batch)
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&unknown.stderr).contains("possible values: project, fabrik"),
        "unknown kernels are answered with the known ones"
    );
}

#[test]
fn pose_with_a_line_of_action_writes_its_picture_and_rejects_bad_strokes() {
    let dir = scratch("pose");
    let svg = dir.join("pose.svg");
    let out = croquis()
        .args(["pose", "--fit", "--svg"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pose: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("FootL -> "),
        "the bodyline is printed"
    );
    assert!(
        std::fs::read_to_string(&svg).unwrap().contains("<svg"),
        "an SVG"
    );
    let bad = croquis()
        .args(["pose", "--stroke", "10,10", "--svg"])
        .arg(dir.join("b.svg"))
        .output()
        .unwrap();
    assert_eq!(
        bad.status.code(),
        Some(1),
        "a one-point line of action is refused"
    );
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("single sample"),
        "and says why: {}",
        String::from_utf8_lossy(&bad.stderr)
    );
    let nan = croquis()
        .args(["pose", "--stroke", "10,10 x,3", "--svg"])
        .arg(dir.join("c.svg"))
        .output()
        .unwrap();
    assert_eq!(nan.status.code(), Some(1), "a malformed point is refused");
}

/// Distance from `p` to the polyline `line`.
fn to_polyline(p: glam::Vec2, line: &[glam::Vec2]) -> f32 {
    line.windows(2)
        .map(|s| {
            let (a, b) = (s[0], s[1]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared().max(1e-12)).clamp(0.0, 1.0);
            p.distance(a + (b - a) * t)
        })
        .fold(f32::INFINITY, f32::min)
}

/// §5.5 from the command line, on both CMU clips: the left wrist redrawn
/// 40 px higher over 60 frames carries the arm along by FABRIK. Every arm
/// bone keeps its length, the wrist lands on the stroke, and the three
/// backends write the same keys byte for byte.
#[test]
fn trajectory_on_a_cmu_wrist_carries_the_arm_on_every_backend() {
    use croquis_engine::import::bvh;
    use croquis_engine::model::camera::Camera;
    use glam::Vec2;
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    // A device is required under CROQUIS_REQUIRE_GPU=1; elsewhere its
    // absence is reported loudly by `gpu_engine` and the leg is left out.
    let backends: &[&str] = if croquis_tests::gpu_engine().is_some() {
        &["cpu-seq", "cpu", "vulkan"]
    } else {
        &["cpu-seq", "cpu"]
    };
    const ARM: [&str; 5] = [
        "LeftCollar",
        "LeftShoulder",
        "LeftElbow",
        "LeftWrist",
        "lhand",
    ];
    for (file, first) in [
        ("cmu_131_01_start_walk_stop.bvh", 200),
        ("cmu_131_03_start_hop_stop.bvh", 100),
    ] {
        let input = data.join("bvh").join(file);
        let last = first + 59;
        let edit = |backend: &str, extra: &[&str], dir: &std::path::Path| {
            croquis()
                .args(["--backend", backend, "trajectory"])
                .arg(&input)
                .args([
                    "--controller",
                    "LeftWrist",
                    "--offset",
                    "0,-40",
                    "--tolerance",
                    "0",
                ])
                .args(["--first", &first.to_string(), "--last", &last.to_string()])
                .args(extra)
                .arg("--out")
                .arg(dir)
                .output()
                .unwrap()
        };
        let mut outputs = Vec::new();
        for backend in backends {
            let dir = scratch(&format!("traj-{backend}-{first}"));
            let out = edit(backend, &[], &dir);
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{file} on {backend}: {}{stdout}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(
                !String::from_utf8_lossy(&out.stderr).contains("out of the chain's reach"),
                "40 px is within the arm's reach"
            );
            let want = if *backend == "vulkan" {
                "on vulkan"
            } else {
                "on cpu"
            };
            assert!(
                stdout.contains("kernel unproject") && stdout.contains("kernel fabrik"),
                "both kernel steps are reported: {stdout}"
            );
            assert!(
                stdout
                    .lines()
                    .filter(|l| l.contains("kernel"))
                    .all(|l| l.contains(want)),
                "every step ran {want}: {stdout}"
            );
            let stem = file.trim_end_matches(".bvh");
            let bvh_text =
                std::fs::read_to_string(dir.join(format!("{stem}_trajectory.bvh"))).unwrap();
            let camera: Camera = serde_json::from_str(
                &std::fs::read_to_string(dir.join(format!("{stem}_trajectory_camera.json")))
                    .unwrap(),
            )
            .unwrap();
            outputs.push((backend, bvh_text, camera));
        }
        let (_, text, camera) = &outputs[0];
        for (backend, other, _) in &outputs[1..] {
            assert!(other == text, "{file}: {backend} keys differ from cpu-seq");
        }
        let before = bvh::load(&input).unwrap();
        let after = bvh::parse(text, "edited").unwrap();
        let (rig, old, new) = (&before.rig, &before.clips[0], &after.clips[0]);
        let arm: Vec<usize> = ARM.iter().map(|n| rig.require(n).unwrap()).collect();
        let wrist = rig.require("LeftWrist").unwrap();
        let (mut worst_len, mut worst_px) = (0.0f32, 0.0f32);
        let stroke: Vec<Vec2> = (first..=last)
            .map(|f| {
                let w = old.sample(rig, f as f32).world_positions(rig)[wrist];
                Vec2::from(camera.world_to_screen(w).pixel) + Vec2::new(0.0, -40.0)
            })
            .collect();
        for f in first..=last {
            let a = old.sample(rig, f as f32).world_positions(rig);
            let b = new.sample(&after.rig, f as f32).world_positions(&after.rig);
            for bone in arm.windows(2) {
                let (la, lb) = (
                    a[bone[0]].distance(a[bone[1]]),
                    b[bone[0]].distance(b[bone[1]]),
                );
                worst_len = worst_len.max((la - lb).abs() / la);
            }
            let px = Vec2::from(camera.world_to_screen(b[wrist]).pixel);
            worst_px = worst_px.max(to_polyline(px, &stroke));
        }
        eprintln!(
            "{file}: frames {first}..={last} on {backends:?}: identical keys, arm bone length change ≤ {worst_len:.2e} relative, wrist ≤ {worst_px:.3} px from the stroke"
        );
        assert!(worst_len <= 1e-5, "{file}: bone lengths kept: {worst_len}");
        assert!(
            worst_px <= 0.5,
            "{file}: wrist on the stroke: {worst_px} px"
        );
        // --fast-ik: the same edit in FABRIK's fast mode, within its bound.
        let dir = scratch(&format!("traj-fast-{first}"));
        let out = edit("cpu", &["--fast-ik"], &dir);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stem = file.trim_end_matches(".bvh");
        let fast_text =
            std::fs::read_to_string(dir.join(format!("{stem}_trajectory.bvh"))).unwrap();
        let fast = bvh::parse(&fast_text, "fast").unwrap();
        let mut worst_fast = 0.0f32;
        for f in first..=last {
            let a = new.sample(&after.rig, f as f32).world_positions(&after.rig);
            let b = fast.clips[0]
                .sample(&fast.rig, f as f32)
                .world_positions(&fast.rig);
            let px = |w: glam::Vec3| Vec2::from(camera.world_to_screen(w).pixel);
            worst_fast = worst_fast.max(px(a[wrist]).distance(px(b[wrist])));
        }
        eprintln!("{file}: --fast-ik wrist ≤ {worst_fast:.4} px from the exact edit");
        assert!(
            worst_fast <= 0.05,
            "{file}: fast mode {worst_fast} px from exact"
        );
    }
}

/// Frame numbers near the i32 limits are refused before any per-frame work
/// (no hang, no huge allocation), negative values parse as values, and the
/// error names the clip's range.
#[test]
fn huge_or_negative_frames_are_refused_at_once() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let input = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let dir = scratch("huge-frames");
    let start = std::time::Instant::now();
    for (first, last) in [
        ("-2000000000", "2000000000"),
        ("-5", "20"),
        ("10", "2147483647"),
    ] {
        let out = croquis()
            .args(["--backend", "cpu", "trajectory"])
            .arg(&input)
            .args(["--controller", "LeftWrist", "--offset", "0,-40"])
            .args(["--first", first, "--last", last, "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{first}..{last} refused");
        assert!(
            err.contains("outside the clip's frames"),
            "{first}..{last}: {err}"
        );
    }
    assert!(
        start.elapsed().as_secs() < 10,
        "refused at once, not after a per-frame loop: {:?}",
        start.elapsed()
    );
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "nothing written"
    );
}

/// Output to a closed pipe ends the command quietly (exit 0), output to a
/// full disk ends it with the I/O error (exit 1); neither panics.
#[test]
fn closed_pipes_and_full_disks_end_cleanly() {
    use std::process::Stdio;
    let mut child = croquis()
        .args(["--backend", "cpu", "info"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "closed pipe: {:?} {err}", out.status);
    assert!(!err.contains("panicked"), "no panic: {err}");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = croquis()
        .args(["--backend", "cpu", "info"])
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "full disk: {err}");
    assert!(
        err.contains("writing to stdout") && !err.contains("panicked"),
        "a typed I/O error: {err}"
    );
}

/// A `CROQUIS_*` variable with a value it cannot take is an error naming
/// the variable and what it takes, not silently the default.
#[test]
fn invalid_environment_values_are_errors() {
    for (var, value, expected) in [
        ("CROQUIS_BACKEND", "bogus", "auto, cpu-seq"),
        ("CROQUIS_VALIDATION", "yes", "0 or 1"),
        ("CROQUIS_GPU_MIN_WORKS", "lots", "whole number"),
        ("CROQUIS_SIMD", "sse9", "avx2 or baseline"),
    ] {
        let out = croquis().arg("info").env(var, value).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{var}={value}: {err}");
        assert!(
            err.contains(var) && err.contains(expected),
            "{var}={value}: {err}"
        );
    }
}

/// A typo in a JSON key is refused with the valid names, not ignored.
#[test]
fn unknown_json_keys_are_refused() {
    let dir = scratch("unknown-keys");
    let batch = dir.join("batch.json");
    std::fs::write(
        &batch,
        r#"{"params": {"camera_count": 0, "pad": [0,0,0]}, "table": [], "items": [], "extra": 1}"#,
    )
    .unwrap();
    let out = croquis()
        .args(["kernel", "project", "--input"])
        .arg(&batch)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "refused");
    assert!(
        err.contains("unknown field `extra`") && err.contains("params"),
        "names the key and the valid ones: {err}"
    );
    let keys = dir.join("keys.json");
    std::fs::write(
        &keys,
        r#"{"keys": [{"frame": 0, "curv": {"polyline": [[0,0],[1,1]]}}]}"#,
    )
    .unwrap();
    let out = croquis().arg("surface").arg(&keys).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "refused");
    assert!(
        err.contains("unknown field `curv`") && err.contains("curve"),
        "{err}"
    );
}

/// A command with several outputs checks them all before writing any: one
/// existing file (the demo's last) stops it with nothing else written, and
/// no temporary file is left behind.
#[test]
fn an_existing_output_stops_the_command_before_it_writes() {
    let dir = scratch("partial");
    std::fs::write(dir.join("select.svg"), "mine").unwrap();
    let out = croquis()
        .args(["--backend", "cpu", "demo", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "refused");
    assert!(err.contains("select.svg exists"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["select.svg"], "nothing else written");
    assert_eq!(
        std::fs::read_to_string(dir.join("select.svg")).unwrap(),
        "mine",
        "the user's file is untouched"
    );
}

/// Sizes derived from input are bounded before anything is allocated: keys
/// 10⁹ frames apart, a 1e-30 step or 2³²−1 points per line are refused
/// with the limit's name, at once.
#[test]
fn surface_sizes_from_input_are_bounded() {
    let dir = scratch("surface-bounds");
    let keys = dir.join("keys.json");
    let key =
        |f: u64| format!(r#"{{"frame": {f}, "curve": {{"polyline": [[0,0],[10,5],[20,0]]}}}}"#);
    std::fs::write(
        &keys,
        format!(r#"{{"keys": [{}, {}]}}"#, key(0), key(1_000_000_000)),
    )
    .unwrap();
    let start = std::time::Instant::now();
    for extra in [
        &[][..],
        &["--step", "1e-30"][..],
        &["--u-samples", "4294967295"][..],
        &["--method", "angle-length"][..],
    ] {
        let out = croquis()
            .arg("surface")
            .arg(&keys)
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?} refused");
        assert!(err.contains("--max-points"), "{extra:?}: {err}");
    }
    assert!(
        start.elapsed().as_secs() < 10,
        "at once: {:?}",
        start.elapsed()
    );
}

/// `croquis trajectory` writes the edit in the input's format (glb in, glb
/// out), or as `--format` asks; `--as-new-animation` keeps the original
/// beside it; a `--layer` edit is baked for glTF and says so; the written
/// file is a valid input of the next edit.
#[test]
fn trajectory_writes_the_inputs_format() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let fox = data.join("gltf/Fox.glb");
    let edit = |dir: &PathBuf, input: &std::path::Path, extra: &[&str]| {
        let out = croquis()
            .args(["--backend", "cpu", "trajectory"])
            .arg(input)
            .args([
                "--clip",
                "1",
                "--controller",
                "b_LeftForeArm_010",
                "--offset",
                "6,-8",
            ])
            .args(["--first", "2", "--last", "15", "--out"])
            .arg(dir)
            .args(extra)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{extra:?}: {}{stdout}",
            String::from_utf8_lossy(&out.stderr)
        );
        stdout
    };
    let load = |p: PathBuf| {
        croquis_engine::import::load(&p, &croquis_engine::import::ImportOptions::default()).unwrap()
    };
    let dir = scratch("export-default");
    edit(&dir, &fox, &[]);
    let written = dir.join("Fox_trajectory.glb");
    assert_eq!(
        load(written.clone()).clips.len(),
        3,
        "same three animations"
    );
    // The output is an input: edit it again, as glTF + .bin.
    let again = scratch("export-again");
    edit(&again, &written, &["--format", "gltf"]);
    assert!(
        again.join("Fox_trajectory_trajectory.gltf").is_file(),
        "gltf"
    );
    assert!(
        again.join("Fox_trajectory_trajectory.bin").is_file(),
        "its bin"
    );
    let beside = scratch("export-beside");
    edit(&beside, &fox, &["--as-new-animation", "Walk edited"]);
    let scene = load(beside.join("Fox_trajectory.glb"));
    assert_eq!(scene.clips.len(), 4, "original kept");
    assert_eq!(scene.clips[3].name, "Walk edited", "named");
    let layer = scratch("export-layer");
    let stdout = edit(&layer, &fox, &["--layer", "--format", "bvh"]);
    assert!(stdout.contains("baked 1 additive layer"), "{stdout}");
    assert!(
        load(layer.join("Fox_trajectory.bvh")).clips.len() == 1,
        "bvh"
    );
    let json = scratch("export-json");
    edit(&json, &fox, &["--format", "json"]);
    let text = std::fs::read_to_string(json.join("Fox_trajectory.json")).unwrap();
    assert!(text.contains("croquis-trajectory-clip"), "lossless JSON");
}

/// `croquis pose --format` writes the walk with the pose keyed at
/// `--frame` next to its picture; its glTF reads back with the pose there.
#[test]
fn pose_writes_the_keyed_clip() {
    let dir = scratch("pose-format");
    let svg = dir.join("pose.svg");
    let out = croquis()
        .args([
            "--backend",
            "cpu",
            "pose",
            "--frame",
            "6",
            "--format",
            "glb",
            "--svg",
        ])
        .arg(&svg)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("keyed"), "{stdout}");
    let scene = croquis_engine::import::load(
        &dir.join("pose.glb"),
        &croquis_engine::import::ImportOptions::default(),
    )
    .unwrap();
    let (rig, walk) = croquis_engine::demo::character();
    assert_eq!(scene.rig.names(), rig.names(), "the demo rig");
    let before = walk.sample(&rig, 6.0).world_positions(&rig);
    let after = scene.clips[0]
        .sample(&scene.rig, 6.0)
        .world_positions(&scene.rig);
    let moved = before
        .iter()
        .zip(&after)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(moved > 0.01, "the pose is keyed at frame 6 (moved {moved})");
    let again = croquis()
        .args(["pose", "--format", "glb", "--svg"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(!again.status.success(), "never overwritten");
}

/// Silent wrong results: keep-keys on a controller with no key in the
/// interval would ignore the stroke and succeed; it is an error that says
/// what to do, and with --add-keys the edit goes through.
#[test]
fn keep_keys_without_a_key_is_an_error() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let input = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let run = |dir: &str, extra: &[&str]| {
        croquis()
            .args(["--backend", "cpu", "trajectory"])
            .arg(&input)
            .args([
                "--controller",
                "LeftWrist",
                "--offset",
                "0,-40",
                "--no-follow",
                "--keep-keys",
            ])
            .args(["--first", "200", "--last", "260", "--out"])
            .arg(scratch(dir))
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run("keep-keys", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "refused");
    assert!(
        err.contains("no translation key") && err.contains("--add-keys"),
        "{err}"
    );
    let out = run("keep-keys-add", &["--add-keys"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `croquis inspect` describes a file before any tool runs; a misspelt
/// controller is answered with the nearest names; a JSON edit is an input
/// again (to `inspect` and to the next `trajectory`).
#[test]
fn inspect_describes_files_and_edits_chain_through_json() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let bvh = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let run = |args: &[&std::ffi::OsStr]| {
        let out = croquis().args(args).output().unwrap();
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        (out.status.success(), text(&out.stdout), text(&out.stderr))
    };
    let (ok, text, err) = run(&["inspect".as_ref(), bvh.as_os_str()]);
    assert!(ok, "{err}");
    assert!(text.contains("38 controllers, 1 animation(s)"), "{text}");
    assert!(text.contains("frames 0..993 (994 frames) at 120"), "{text}");
    assert!(
        text.contains("\n              RightWrist  [R994]"),
        "the tree, with keys: {text}"
    );
    let (ok, json, err) = run(&["inspect".as_ref(), bvh.as_os_str(), "--json".as_ref()]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["controllers"].as_array().map(Vec::len), Some(38));
    assert_eq!(
        v["controllers"][0]["keys"]["translation"], 994,
        "the root moves"
    );
    let camera: croquis_engine::model::camera::Camera =
        serde_json::from_value(v["camera"].clone()).expect("a camera file");
    assert!(camera.check().is_ok(), "usable as --camera");
    let (ok, _, err) = run(&[
        "inspect".as_ref(),
        bvh.as_os_str(),
        "--clip".as_ref(),
        "1".as_ref(),
    ]);
    assert!(!ok && err.contains("has 1 animation(s) (0 to 0)"), "{err}");

    let dir = scratch("inspect-chain");
    let edit = |input: &std::path::Path, controller: &str, format: &str| {
        croquis()
            .args(["--backend", "cpu", "trajectory"])
            .arg(input)
            .args(["--controller", controller, "--offset", "0,-20"])
            .args([
                "--first", "200", "--last", "260", "--format", format, "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap()
    };
    let typo = edit(&bvh, "RightWirst", "json");
    let err = String::from_utf8_lossy(&typo.stderr);
    assert!(
        !typo.status.success() && err.contains("did you mean `RightWrist`"),
        "{err}"
    );
    let first = edit(&bvh, "RightWrist", "json");
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let written = dir.join("cmu_131_01_start_walk_stop_trajectory.json");
    let (ok, text, err) = run(&["inspect".as_ref(), written.as_os_str()]);
    assert!(ok && text.contains("38 controllers"), "{err}{text}");
    let again = edit(&written, "LeftWrist", "bvh");
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let chained = dir.join("cmu_131_01_start_walk_stop_trajectory_trajectory.bvh");
    let scene = croquis_engine::import::load(&chained, &Default::default()).unwrap();
    assert_eq!(scene.rig.len(), 38, "both edits in one BVH");
}

/// `croquis pose FILE` poses a user's clip: the stroke (a JSON file of
/// pixels in the camera `inspect --json` prints) keys the pose at
/// `--frame` only, written in the input's format.
#[test]
fn pose_on_a_users_bvh_keys_that_frame_only() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let bvh = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let scene = croquis_engine::import::load(&bvh, &Default::default()).unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let inspect = croquis()
        .arg("inspect")
        .arg(&bvh)
        .arg("--json")
        .output()
        .unwrap();
    let description: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    let camera: croquis_engine::model::camera::Camera =
        serde_json::from_value(description["camera"].clone()).unwrap();
    let world = clip.sample(rig, 100.0).world_positions(rig);
    let px = |name: &str| {
        camera
            .world_to_screen(world[rig.require(name).unwrap()])
            .pixel
    };
    let (a, b) = (px("Head_end"), px("RightToe_end"));
    let stroke: Vec<[f32; 2]> = (0..20)
        .map(|i| {
            let t = i as f32 / 19.0;
            [
                a[0] + (b[0] - a[0]) * t + 4.0 * (1.0 - (2.0 * t - 1.0).powi(2)),
                a[1] + (b[1] - a[1]) * t,
            ]
        })
        .collect();
    let dir = scratch("pose-user");
    let stroke_path = dir.join("loa.json");
    std::fs::write(&stroke_path, serde_json::to_string(&stroke).unwrap()).unwrap();
    let out = croquis()
        .args(["--backend", "cpu", "pose"])
        .arg(&bvh)
        .args(["--frame", "100", "--stroke-file"])
        .arg(&stroke_path)
        .arg("--svg")
        .arg(dir.join("pose.svg"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("Head") && stdout.contains("RightToe"),
        "{stdout}"
    );
    let posed = croquis_engine::import::load(&dir.join("pose.bvh"), &Default::default()).unwrap();
    let moved = |f: f32| {
        let (p, q) = (
            clip.sample(rig, f).world_positions(rig),
            posed.clips[0]
                .sample(&posed.rig, f)
                .world_positions(&posed.rig),
        );
        p.iter()
            .zip(&q)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f32::max)
    };
    assert!(moved(100.0) > 0.5, "posed at frame 100: {}", moved(100.0));
    for f in [90.0, 99.0, 101.0, 110.0] {
        assert!(moved(f) < 1e-3, "frame {f} moved by {}", moved(f));
    }
    let missing = croquis()
        .args(["pose"])
        .arg(&bvh)
        .arg("--svg")
        .arg(dir.join("again.svg"))
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&missing.stderr).contains("--stroke-file"),
        "a file needs a stroke"
    );
}

#[test]
fn shell_completions_name_every_subcommand() {
    for shell in ["bash", "zsh", "fish"] {
        let out = croquis().args(["completions", shell]).output().unwrap();
        let script = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{shell}");
        for sub in [
            "inspect",
            "trajectory",
            "pose",
            "select",
            "surface",
            "batch",
            "kernel",
        ] {
            assert!(script.contains(sub), "{shell} completes {sub}");
        }
    }
}

/// `items_file`: a batch's rows as raw Pod bytes in, raw output rows out
/// (`--output O.bin`), the same values as the JSON route.
#[test]
fn kernel_batches_take_and_give_raw_pod_rows() {
    let dir = scratch("kernel-raw");
    let cam = croquis_engine::demo::camera().to_gpu();
    let mut raw = Vec::new();
    let mut items = Vec::new();
    for i in 0..500 {
        let t = i as f32 * 0.01;
        let p = [t.sin(), 1.0 + t.cos(), 0.2 * t];
        p.iter()
            .for_each(|v| raw.extend_from_slice(&v.to_le_bytes()));
        raw.extend_from_slice(&0u32.to_le_bytes());
        items.push(serde_json::json!({ "position": p, "camera": 0 }));
    }
    std::fs::write(dir.join("items.bin"), &raw).unwrap();
    let params = serde_json::json!({ "camera_count": 1, "pad": [0, 0, 0] });
    let write = |name: &str, v: serde_json::Value| {
        let path = dir.join(name);
        std::fs::write(&path, v.to_string()).unwrap();
        path
    };
    let binary = write(
        "raw.json",
        serde_json::json!({ "params": params, "table": [cam], "items_file": "items.bin" }),
    );
    let text = write(
        "text.json",
        serde_json::json!({ "params": params, "table": [cam], "items": items }),
    );
    let kernel = |input: &std::path::Path, output: &std::path::Path| {
        croquis()
            .args(["--backend", "cpu", "kernel", "project", "--input"])
            .arg(input)
            .arg("--output")
            .arg(output)
            .output()
            .unwrap()
    };
    let out = kernel(&binary, &dir.join("out.bin"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = std::fs::read(dir.join("out.bin")).unwrap();
    assert_eq!(rows.len(), 500 * 16, "one 16-byte ScreenPoint per item");
    assert!(kernel(&text, &dir.join("out.json")).status.success());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out.json")).unwrap()).unwrap();
    for (i, row) in rows.chunks_exact(16).enumerate() {
        let x = f32::from_le_bytes(row[0..4].try_into().unwrap());
        let want = json["outputs"][i]["pixel"][0].as_f64().unwrap() as f32;
        assert_eq!(x, want, "row {i}: raw and JSON outputs agree");
    }
    std::fs::write(dir.join("items.bin"), &raw[..raw.len() - 3]).unwrap();
    let short = kernel(&binary, &dir.join("short.bin"));
    let err = String::from_utf8_lossy(&short.stderr);
    assert!(
        !short.status.success() && err.contains("not a whole number of 16-byte rows"),
        "{err}"
    );
    let both = write(
        "both.json",
        serde_json::json!({ "params": params, "table": [cam], "items": [], "items_file": "items.bin" }),
    );
    let err = kernel(&both, &dir.join("both.bin")).stderr;
    assert!(String::from_utf8_lossy(&err).contains("exactly one of `items` and `items_file`"));
}

/// A scene JSON of demo characters `d0, d1, …` placed at `places` along X,
/// written into `dir`; returns its path.
fn demo_scene_file(dir: &std::path::Path, places: &[f32]) -> PathBuf {
    let scene = serde_json::json!({"characters": places.iter().enumerate().map(|(k, x)| serde_json::json!(
        {"name": format!("d{k}"), "source": "demo", "translation": [x, 0, 0]})).collect::<Vec<_>>()});
    let path = dir.join("scene.json");
    std::fs::write(&path, scene.to_string()).unwrap();
    path
}

/// Where the demo camera draws controller `name` of `rig` (animated by
/// `clip`, at frame 0) placed at `x` along X.
fn placed_pixel(
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
    x: f32,
    name: &str,
) -> glam::Vec2 {
    let mut placed = rig.clone();
    placed.set_root_parent(glam::Mat4::from_translation(glam::Vec3::new(x, 0.0, 0.0)));
    let w = clip.sample(&placed, 0.0).world_positions(&placed);
    let camera = croquis_engine::demo::camera();
    glam::Vec2::from(
        camera
            .world_to_screen(w[placed.require(name).unwrap()])
            .pixel,
    )
}

/// `pose --scene`: one line poses three demo characters, in sync (each on
/// the line moved to its own foot) and shared (each on its piece); every
/// posed character's clip is written and reads back posed at the scene's
/// frame, its animated channels unchanged past their next key.
#[test]
fn one_line_poses_a_scene_in_sync_and_shared() {
    use croquis_engine::demo;
    let dir = scratch("scene-pose");
    let places = [-1.2f32, 0.0, 1.2];
    let scene_path = demo_scene_file(&dir, &places);
    let (rig, clip) = demo::character();
    let px = |k: usize, name: &str| placed_pixel(&rig, &clip, places[k], name);
    let (a, b) = (px(1, "FootL"), px(1, "Head"));
    let bow = (b - a).perp() * 0.12;
    let sync: Vec<[f32; 2]> = (0..=20)
        .map(|i| {
            let t = i as f32 / 20.0;
            (a.lerp(b, t) + bow * 4.0 * t * (1.0 - t)).to_array()
        })
        .collect();
    let stroke = dir.join("sync.json");
    std::fs::write(&stroke, serde_json::to_string(&sync).unwrap()).unwrap();
    let out = croquis()
        .args(["--backend", "cpu", "pose", "--scene"])
        .arg(&scene_path)
        .args(["--mode", "sync", "--stroke-file"])
        .arg(&stroke)
        .arg("--svg")
        .arg(dir.join("sync.svg"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 0..3 {
        assert!(text.contains(&format!("d{k}: bodyline FootL")), "{text}");
        let posed =
            croquis_engine::import::load(&dir.join(format!("sync_d{k}.json")), &Default::default())
                .unwrap();
        let moved = |f: f32| {
            let (p, q) = (
                clip.sample(&rig, f).world_positions(&rig),
                posed.clips[0]
                    .sample(&posed.rig, f)
                    .world_positions(&posed.rig),
            );
            p.iter()
                .zip(&q)
                .map(|(u, v)| u.distance(*v))
                .fold(0.0, f32::max)
        };
        assert!(moved(0.0) > 0.01, "d{k} posed at frame 0");
        // An animated channel keyed at 0 keeps its keys from frame 4 on.
        let hip = rig.require("HipL").unwrap();
        let (was, now) = (
            clip.sample(&rig, 24.0),
            posed.clips[0].sample(&posed.rig, 24.0),
        );
        assert!(
            was.local[hip]
                .rotation
                .abs_diff_eq(now.local[hip].rotation, 1e-6),
            "d{k} frame 24"
        );
    }
    let mut shared = Vec::new();
    for k in 0..3 {
        let (a, b) = (px(k, "FootL"), px(k, "HandR"));
        shared.extend((0..=8).map(|i| a.lerp(b, i as f32 / 8.0).to_array()));
    }
    std::fs::write(&stroke, serde_json::to_string(&shared).unwrap()).unwrap();
    let out = croquis()
        .args(["--backend", "cpu", "pose", "--scene"])
        .arg(&scene_path)
        .args(["--mode", "shared", "--stroke-file"])
        .arg(&stroke)
        .arg("--svg")
        .arg(dir.join("shared.svg"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 0..3 {
        assert!(
            text.contains(&format!("d{k}: bodyline ")),
            "each character its piece: {text}"
        );
        assert!(dir.join(format!("shared_d{k}.json")).exists());
    }
}

/// `pose --scene` with the scene's `contacts` (§3.3 at one frame): d1's
/// left hand holds d0's right hand; a line bends both spines in sync and
/// d1's hand follows d0's to within 1e-4 × arm in the written clips. Off
/// at the scene's frame, the same contact leaves the hands apart.
#[test]
fn a_scene_pose_holds_the_scene_contacts() {
    use croquis_engine::demo;
    let dir = scratch("scene-pose-contacts");
    let (rig, clip) = demo::character();
    let world = clip.sample(&rig, 0.0).world_positions(&rig);
    let at = |name: &str| world[rig.require(name).unwrap()];
    // d1 stands so that its left hand is on d0's right hand.
    let shift = at("HandR") - at("HandL");
    let arm = at("ShoulderL").distance(at("ElbowL")) + at("ElbowL").distance(at("HandL"));
    let scene = |frames: [i32; 2]| {
        serde_json::json!({
            "characters": [
                {"name": "d0", "source": "demo"},
                {"name": "d1", "source": "demo", "translation": shift.to_array()}
            ],
            "contacts": [{"character": "d1", "controller": "HandL",
                          "to": {"character": "d0", "controller": "HandR"}, "frames": frames}]
        })
        .to_string()
    };
    let camera = demo::camera();
    let px = |name: &str| glam::Vec2::from(camera.world_to_screen(at(name)).pixel);
    let (a, b) = (px("FootL"), px("Head"));
    let line: Vec<[f32; 2]> = (0..=20)
        .map(|i| {
            let t = i as f32 / 20.0;
            (a.lerp(b, t) - (b - a).perp() * 0.5 * t * (1.0 - t)).to_array()
        })
        .collect();
    let stroke = dir.join("line.json");
    std::fs::write(&stroke, serde_json::to_string(&line).unwrap()).unwrap();
    let hands_apart = |label: &str, frames: [i32; 2]| {
        let path = dir.join(format!("{label}.json"));
        std::fs::write(&path, scene(frames)).unwrap();
        let out = croquis()
            .args(["--backend", "cpu", "pose", "--scene"])
            .arg(&path)
            .args(["--mode", "sync", "--stroke-file"])
            .arg(&stroke)
            .arg("--svg")
            .arg(dir.join("out").join(format!("{label}.svg")))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "{}{text}",
            String::from_utf8_lossy(&out.stderr)
        );
        let load = |name: &str| {
            let file = dir.join("out").join(format!("{label}_{name}.json"));
            croquis_engine::import::load(&file, &Default::default()).unwrap()
        };
        let (d0, d1) = (load("d0"), load("d1"));
        let hand = |s: &croquis_engine::import::ImportedScene, name: &str, shift: glam::Vec3| {
            s.clips[0].sample(&s.rig, 0.0).world_positions(&s.rig)[s.rig.require(name).unwrap()]
                + shift
        };
        let apart = hand(&d0, "HandR", glam::Vec3::ZERO).distance(hand(&d1, "HandL", shift));
        (text, apart)
    };
    let (text, held) = hands_apart("held", [0, 10]);
    eprintln!("{text}\nheld: hands {:.2e} × arm apart", held / arm);
    assert!(
        text.contains("contact 0: d1 HandL holds d0 HandR over frames 0..=10 (follow): "),
        "{text}"
    );
    assert!(held <= 1e-4 * arm, "held hands {held} apart (arm {arm})");
    let (text, free) = hands_apart("free", [5, 10]);
    eprintln!("free: hands {:.3} × arm apart", free / arm);
    assert!(text.contains("off at frame 0"), "{text}");
    assert!(
        free >= 0.02 * arm,
        "without the contact the hands part: {free}"
    );
}

/// `pose --ik`, `--pin` and several lines (§2.4.2, §8): the planted foot
/// and the pinned hand stay, a second line keeps what the first posed,
/// and pins on the posed bodyline or unknown limbs are refused.
#[test]
fn pose_lines_keep_pins_and_planted_feet() {
    use croquis_engine::demo;
    let dir = scratch("pose-holds");
    let (rig, clip) = demo::character();
    let camera = demo::camera();
    let world = clip.sample(&rig, 6.0).world_positions(&rig);
    let px = |name: &str| {
        glam::Vec2::from(
            camera
                .world_to_screen(world[rig.require(name).unwrap()])
                .pixel,
        )
    };
    let bowed = |a: glam::Vec2, b: glam::Vec2, bow: f32| -> Vec<[f32; 2]> {
        (0..=20)
            .map(|i| {
                let t = i as f32 / 20.0;
                (a.lerp(b, t) + (b - a).perp() * bow * 4.0 * t * (1.0 - t)).to_array()
            })
            .collect()
    };
    let spine = dir.join("spine.json");
    std::fs::write(
        &spine,
        serde_json::to_string(&bowed(px("FootL"), px("Head"), 0.15)).unwrap(),
    )
    .unwrap();
    let arm = dir.join("arm.json");
    std::fs::write(
        &arm,
        serde_json::to_string(&bowed(px("HandL"), px("Head"), -0.2)).unwrap(),
    )
    .unwrap();
    let run = |args: &[&str], svg: &str| {
        croquis()
            .args([
                "--backend",
                "cpu",
                "pose",
                "--frame",
                "6",
                "--in-place",
                "--format",
                "json",
            ])
            .args(args)
            .arg("--svg")
            .arg(dir.join(svg))
            .output()
            .unwrap()
    };
    let s = |p: &std::path::Path| p.to_str().unwrap().to_owned();
    let out = run(
        &[
            "--stroke-file",
            &s(&spine),
            "--stroke-file",
            &s(&arm),
            "--ik",
            "LegR",
            "--pin",
            "HandR",
        ],
        "lines.svg",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("held FootR (LegR IK)") && stdout.contains("held HandR (pin)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("posed only"),
        "the second line keeps the spine: {stdout}"
    );
    let svg = std::fs::read_to_string(dir.join("lines.svg")).unwrap();
    assert!(
        svg.contains("held (pin, IK constraint)"),
        "the picture marks what was held"
    );
    let posed = croquis_engine::import::load(&dir.join("lines.json"), &Default::default()).unwrap();
    let after = posed.clips[0]
        .sample(&posed.rig, 6.0)
        .world_positions(&posed.rig);
    for name in ["FootR", "HandR"] {
        let (c, d) = (rig.require(name).unwrap(), posed.rig.require(name).unwrap());
        let moved = after[d].distance(world[c]);
        assert!(moved < 1e-4, "{name} moved {moved}");
    }
    let hand = posed.rig.require("HandL").unwrap();
    assert!(
        after[hand].distance(world[rig.require("HandL").unwrap()]) > 0.02,
        "the arm was posed"
    );

    // --on-line: the arm lies on a line 30% longer than it, within 1 px.
    let (a, b) = (px("ShoulderL"), px("HandL"));
    let arm_line: Vec<glam::Vec2> = bowed(a, a + (b - a) * 1.3, 0.12)
        .into_iter()
        .map(glam::Vec2::from)
        .collect();
    let arm_only = dir.join("arm_only.json");
    let arrays: Vec<[f32; 2]> = arm_line.iter().map(|p| p.to_array()).collect();
    std::fs::write(&arm_only, serde_json::to_string(&arrays).unwrap()).unwrap();
    let out = croquis()
        .args([
            "--backend",
            "cpu",
            "pose",
            "--frame",
            "6",
            "--format",
            "json",
            "--on-line",
        ])
        .args([
            "--bodyline",
            "ShoulderL..HandL",
            "--stroke-file",
            &s(&arm_only),
            "--svg",
        ])
        .arg(dir.join("on_line.svg"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let posed =
        croquis_engine::import::load(&dir.join("on_line.json"), &Default::default()).unwrap();
    let after = posed.clips[0]
        .sample(&posed.rig, 6.0)
        .world_positions(&posed.rig);
    for name in ["ShoulderL", "ElbowL", "HandL"] {
        let p = glam::Vec2::from(
            camera
                .world_to_screen(after[posed.rig.require(name).unwrap()])
                .pixel,
        );
        let off = to_polyline(p, &arm_line);
        assert!(off < 1.0, "{name} {off} px off the line");
    }

    let refused = run(&["--stroke-file", &s(&spine), "--pin", "KneeL"], "knee.svg");
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("`KneeL` is pinned but on the bodyline"),
        "{err}"
    );
    let refused = run(&["--stroke-file", &s(&spine), "--ik", "Tail"], "tail.svg");
    assert!(String::from_utf8_lossy(&refused.stderr).contains("limb `Tail`"));
    assert!(
        !dir.join("knee.svg").exists() && !dir.join("tail.svg").exists(),
        "nothing written"
    );
}

/// `croquis ghosts`: loop mode holds the keyframes and walks the character
/// across them (§8), with a flipbook page per frame; bad input refused.
#[test]
fn ghosts_loop_mode_is_pictured_with_a_flipbook() {
    let dir = scratch("ghosts");
    let out = croquis()
        .args([
            "ghosts",
            "--ghost-mode",
            "loop",
            "--ghosts",
            "12,24,36",
            "--at",
            "14,40",
            "--svg",
        ])
        .arg(dir.join("loop.svg"))
        .arg("--flipbook")
        .arg(dir.join("pages"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("14 -> frame 14 at [8.0, 0.0] px"),
        "{stdout}"
    );
    assert!(
        stdout.contains("40 -> frame 16 at [16.0, 0.0] px"),
        "wrapped: {stdout}"
    );
    assert_eq!(
        std::fs::read_dir(dir.join("pages")).unwrap().count(),
        24,
        "frames 12..35"
    );
    let svg = std::fs::read_to_string(dir.join("loop.svg")).unwrap();
    assert!(svg.contains("loop mode: keyframes held"));
    let again = croquis()
        .args(["ghosts", "--svg"])
        .arg(dir.join("loop.svg"))
        .output()
        .unwrap();
    assert!(!again.status.success(), "never overwritten");
    let nan = croquis()
        .args(["ghosts", "--ghosts", "1,NaN", "--svg"])
        .arg(dir.join("nan.svg"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&nan.stderr).contains("not a frame"));
    let huge = croquis()
        .args(["ghosts", "--ghosts", "0,1e30", "--svg"])
        .arg(dir.join("huge.svg"))
        .arg("--flipbook")
        .arg(dir.join("huge"))
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&huge.stderr).contains("at most 1000"),
        "bounded"
    );
    let bvh = dir.join("x.bvh");
    std::fs::write(&bvh, "HIERARCHY").unwrap();
    let bare = croquis()
        .arg("ghosts")
        .arg(&bvh)
        .arg("--svg")
        .arg(dir.join("b.svg"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bare.stderr).contains("--ghosts 20,40,60"));
}

/// `pose --scene --mode shared` with one stroke per character (§3.2.1's
/// multi-stroke pieces) and `--on-line`: each character's arm lies on its
/// own stroke within 1 px, and each posed clip is written.
#[test]
fn shared_pose_takes_one_stroke_per_character() {
    use croquis_engine::demo;
    let dir = scratch("scene-strokes");
    let places = [-2.5f32, 0.0, 2.5];
    let scene_path = demo_scene_file(&dir, &places);
    let (rig, clip) = demo::character();
    let camera = demo::camera();
    let mut args: Vec<String> = Vec::new();
    let mut lines = Vec::new();
    for (k, x) in places.iter().enumerate() {
        let px = |n: &str| placed_pixel(&rig, &clip, *x, n);
        let (a, b) = (px("ShoulderL"), px("HandL"));
        let line: Vec<glam::Vec2> = (0..=16)
            .map(|i| {
                let t = i as f32 / 16.0;
                a.lerp(b, t) + (b - a).perp() * 0.12 * 4.0 * t * (1.0 - t)
            })
            .collect();
        let path = dir.join(format!("s{k}.json"));
        let arrays: Vec<[f32; 2]> = line.iter().map(|p| p.to_array()).collect();
        std::fs::write(&path, serde_json::to_string(&arrays).unwrap()).unwrap();
        args.extend([
            "--stroke-file".to_string(),
            path.to_str().unwrap().to_string(),
        ]);
        lines.push(line);
    }
    let out = croquis()
        .args(["--backend", "cpu", "pose", "--scene"])
        .arg(&scene_path)
        .args(["--mode", "shared", "--all", "--on-line"])
        .args(&args)
        .arg("--svg")
        .arg(dir.join("shared.svg"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (k, x) in places.iter().enumerate() {
        let posed = croquis_engine::import::load(
            &dir.join(format!("shared_d{k}.json")),
            &Default::default(),
        )
        .unwrap();
        let mut placed = posed.rig.clone();
        placed.set_root_parent(glam::Mat4::from_translation(glam::Vec3::new(*x, 0.0, 0.0)));
        let w = posed.clips[0].sample(&placed, 0.0).world_positions(&placed);
        for name in ["ShoulderL", "ElbowL", "HandL"] {
            let p = glam::Vec2::from(
                camera
                    .world_to_screen(w[placed.require(name).unwrap()])
                    .pixel,
            );
            let off = to_polyline(p, &lines[k]);
            assert!(off < 1.0, "d{k} {name}: {off} px off its stroke");
        }
    }
}

#[test]
fn a_scene_edit_holds_hands_and_refuses_bad_contacts() {
    use croquis_engine::import;
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("contacts");
    let bvh = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    // B stands so that its left wrist is on A's right wrist at frame 200.
    let walk = import::load(&bvh, &Default::default()).unwrap();
    let (rig, clip) = (&walk.rig, &walk.clips[0]);
    let at = |name: &str, frame: f32| {
        clip.sample(rig, frame).world_positions(rig)[rig.require(name).unwrap()]
    };
    let shift = at("RightWrist", 200.0) - at("LeftWrist", 200.0);
    let scene = |contacts: serde_json::Value| {
        serde_json::json!({
            "characters": [
                {"name": "a", "source": bvh},
                {"name": "b", "source": bvh, "translation": shift.to_array()}
            ],
            "contacts": contacts,
        })
        .to_string()
    };
    let hold = serde_json::json!([{
        "character": "b", "controller": "LeftWrist",
        "to": {"character": "a", "controller": "RightWrist"},
        "frames": [200, 240], "mode": "follow"
    }]);
    let path = dir.join("hands.json");
    std::fs::write(&path, scene(hold)).unwrap();
    let out_dir = dir.join("out");
    let edit = |scene: &std::path::Path, out: &std::path::Path| {
        croquis()
            .args(["--backend", "cpu", "trajectory", "--scene"])
            .arg(scene)
            .args(["--character", "a", "--controller", "RightWrist"])
            .args([
                "--first", "200", "--last", "259", "--offset", "15,-30", "--out",
            ])
            .arg(out)
            .output()
            .unwrap()
    };
    let out = edit(&path, &out_dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "scene edit: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find(|l| l.starts_with("contact 0: b LeftWrist holds a RightWrist"))
        .unwrap_or_else(|| panic!("no contact line in {stdout}"));
    let away: f32 = line.rsplit(" ").nth(1).unwrap().parse().unwrap();
    // Both written clips read back: B's hand is on A's at frame 230.
    let a = import::load(&out_dir.join("a_trajectory.bvh"), &Default::default()).unwrap();
    let b = import::load(&out_dir.join("b_trajectory.bvh"), &Default::default()).unwrap();
    let hand = |s: &import::ImportedScene, name: &str, offset: glam::Vec3| {
        s.clips[0].sample(&s.rig, 230.0).world_positions(&s.rig)[s.rig.require(name).unwrap()]
            + offset
    };
    let gap = hand(&a, "RightWrist", glam::Vec3::ZERO).distance(hand(&b, "LeftWrist", shift));
    let moved = hand(&a, "RightWrist", glam::Vec3::ZERO).distance(at("RightWrist", 230.0));
    eprintln!("scene edit: contact error {away:e}, hands {gap:e} apart at frame 230 in the written BVH files");
    // BVH stores 6 decimals: the read-back gap is within that rounding.
    assert!(away < 1e-3 && gap < 2e-3, "held: {away}, {gap}");
    assert!(moved > 0.1, "A's hand moved ({moved})");
    for f in ["hands_trajectory.svg", "hands_trajectory_camera.json"] {
        assert!(out_dir.join(f).exists(), "{f} written");
    }
    // Again into the same folder: nothing is overwritten.
    let again = edit(&path, &out_dir);
    assert!(!again.status.success(), "existing outputs refuse the edit");

    let bad = [
        (
            serde_json::json!([{"character": "b", "controller": "LeftWrist",
                "to": {"character": "a", "controller": "RightWrist"}, "frames": [200, 240], "grip": 1}]),
            "unknown field",
        ),
        (
            serde_json::json!([{"character": "c", "controller": "LeftWrist",
                "to": {"point": [0, 0, 0]}, "frames": [200, 240]}]),
            "not in the scene",
        ),
        (
            serde_json::json!([{"character": "b", "controller": "LeftWrist",
                "to": {"point": [0, 0, 0], "character": "a"}, "frames": [200, 240]}]),
            "either",
        ),
        (
            serde_json::json!([{"character": "b", "controller": "LeftWrist",
                "to": {"point": [0, 0, 0]}, "frames": [200, 300]}]),
            "inside the edit interval",
        ),
    ];
    for (i, (contacts, expected)) in bad.into_iter().enumerate() {
        let path = dir.join(format!("bad{i}.json"));
        std::fs::write(&path, scene(contacts)).unwrap();
        let out = edit(&path, &dir.join(format!("bad{i}")));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "bad contact {i}: {stderr}");
        assert!(stderr.contains(expected), "bad contact {i}: {stderr}");
        assert!(
            !dir.join(format!("bad{i}")).exists(),
            "nothing written for {i}"
        );
    }
}
