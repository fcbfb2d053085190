//! `croquis batch` end to end: a 200-job manifest over the shared clips,
//! faults, a killed and resumed run, shards, and manifest mistakes.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn croquis() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_croquis"));
    c.env("CROQUIS_VALIDATION", "1");
    c
}

fn batch(manifest: &Path, out: &Path, extra: &[&str]) -> Output {
    croquis()
        .args(["--backend", "cpu", "batch"])
        .arg(manifest)
        .arg("--out")
        .arg(out)
        .args(["--progress", "jsonl"])
        .args(extra)
        .output()
        .unwrap()
}

/// The JSON lines of a jsonl run, by job id.
fn lines(out: &Output) -> BTreeMap<String, serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|v| (v["job"].as_str().unwrap().to_owned(), v))
        .collect()
}

/// Every output file of a folder (not the ledgers), with its bytes.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("croquis-batch")
        })
        .map(|p| {
            (
                p.file_name().unwrap().to_str().unwrap().to_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect()
}

/// ≥ 200 jobs: every limb end of both CMU clips, CesiumMan and Fox,
/// redrawn with a few offsets and tolerances.
fn big_manifest(data: &Path) -> serde_json::Value {
    let cmu = ["LeftWrist", "RightWrist", "LeftAnkle", "RightAnkle", "Head"];
    let cesium = [
        "leg_joint_R_5",
        "leg_joint_L_5",
        "Skeleton_arm_joint_R__3_",
        "Skeleton_arm_joint_L__2_",
        "Skeleton_neck_joint_2",
    ];
    let fox = [
        "b_Head_05",
        "b_RightHand_08",
        "b_LeftHand_011",
        "b_Tail03_014",
        "b_LeftFoot02_018",
        "b_RightFoot02_022",
    ];
    // (id prefix, file, clip, ends, intervals, tolerances)
    type Source<'a> = (
        &'a str,
        &'a str,
        usize,
        &'a [&'a str],
        Vec<(i32, i32)>,
        &'a [f32],
    );
    let sources: Vec<Source<'_>> = vec![
        (
            "walk",
            "bvh/cmu_131_01_start_walk_stop.bvh",
            0,
            &cmu,
            vec![(200, 260), (400, 460)],
            &[5.0, 1.0],
        ),
        (
            "hop",
            "bvh/cmu_131_03_start_hop_stop.bvh",
            0,
            &cmu,
            vec![(100, 160), (500, 560)],
            &[5.0, 1.0],
        ),
        (
            "cesium",
            "gltf/CesiumMan.glb",
            0,
            &cesium,
            vec![(2, 20)],
            &[5.0, 1.0],
        ),
        (
            "foxwalk",
            "gltf/Fox.glb",
            1,
            &fox,
            vec![(2, 15)],
            &[5.0, 1.0],
        ),
        ("foxrun", "gltf/Fox.glb", 2, &fox, vec![(2, 12)], &[5.0]),
    ];
    let offsets = [[0.0, -40.0], [15.0, -25.0], [-20.0, 10.0]];
    let mut jobs = Vec::new();
    for (name, file, clip, ends, intervals, tolerances) in &sources {
        for end in *ends {
            for (first, last) in intervals {
                for (o, offset) in offsets.iter().enumerate() {
                    for tol in *tolerances {
                        jobs.push(json!({
                            "id": format!("{name}-{end}-{first}-o{o}-t{tol}"),
                            "input": data.join(file),
                            "clip": clip,
                            "edits": [{"kind": "trajectory", "controllers": [end], "first": first, "last": last,
                                       "offset": offset, "options": {"rdp_tolerance": tol}}],
                        }));
                    }
                }
            }
        }
    }
    json!({ "jobs": jobs })
}

fn write_manifest(dir: &Path, name: &str, manifest: &serde_json::Value) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(manifest).unwrap()).unwrap();
    path
}

fn scratch(name: &str) -> PathBuf {
    croquis_tests::scratch_dir(&format!("batch-{name}"))
}

/// 200+ jobs all succeed; every BVH output re-imports, every glTF output
/// passes the Khronos validator; a killed run resumed, and three shards,
/// give the same bytes as one uninterrupted run.
#[test]
fn two_hundred_jobs_kill_resume_and_shards() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("big");
    let manifest = write_manifest(&dir, "jobs.json", &big_manifest(&data));
    let n = big_manifest(&data)["jobs"].as_array().unwrap().len();
    assert!(n >= 200, "{n} jobs");

    let whole = dir.join("whole");
    let start = std::time::Instant::now();
    let out = batch(&manifest, &whole, &[]);
    let seconds = start.elapsed().as_secs_f64();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let done = lines(&out);
    assert_eq!(done.len(), n, "one line per job");
    assert!(done.values().all(|v| v["status"] == "done"), "all done");
    eprintln!(
        "batch: {n} jobs in {seconds:.2} s ({:.0} jobs/s), {}",
        n as f64 / seconds,
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .next()
            .unwrap_or("")
    );
    let files = outputs(&whole);
    assert_eq!(files.len(), n, "one output per job");
    let mut gltfs = Vec::new();
    for name in files.keys() {
        let path = whole.join(name);
        let scene = croquis_engine::import::load(&path, &Default::default()).unwrap();
        assert!(!scene.clips.is_empty(), "{name} has its clip");
        if name.ends_with(".glb") {
            gltfs.push(path.display().to_string());
        }
    }
    if let Some(js) = croquis_tests::js_dir() {
        let report = Command::new("node")
            .current_dir(&js)
            .arg("validate.mjs")
            .args(&gltfs)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&report.stdout);
        for line in text.lines() {
            let r: serde_json::Value = serde_json::from_str(line).unwrap();
            assert!(r["errors"] == 0 && r["warnings"] == 0, "{line}");
        }
        assert_eq!(text.lines().count(), gltfs.len(), "every glTF validated");
        eprintln!(
            "gltf-validator: {} batch outputs, 0 errors, 0 warnings",
            gltfs.len()
        );
    }

    // Killed with SIGKILL while it writes, then resumed.
    let killed = dir.join("killed");
    let mut child = croquis()
        .args(["--backend", "cpu", "batch"])
        .arg(&manifest)
        .arg("--out")
        .arg(&killed)
        .args(["--progress", "jsonl"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut reader = std::io::BufReader::new(child.stdout.take().unwrap());
    // 20 jobs written: the kill lands among the writes.
    for _ in 0..20 {
        let mut line = String::new();
        std::io::BufRead::read_line(&mut reader, &mut line).unwrap();
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = outputs(&killed);
    assert!(
        partial.len() < n,
        "killed midway ({} of {n} written)",
        partial.len()
    );
    for (name, bytes) in &partial {
        assert!(!name.ends_with(".tmp"), "a whole file or none");
        assert_eq!(
            Some(bytes),
            files.get(name),
            "{name} written whole before the kill"
        );
    }
    let out = batch(&manifest, &killed, &["--resume"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resumed = lines(&out);
    let skipped = resumed
        .values()
        .filter(|v| v["status"] == "skipped")
        .count();
    eprintln!(
        "killed after {} of {n} outputs; resume skipped {skipped} and redid {}",
        partial.len(),
        n - skipped
    );
    assert!(
        skipped >= partial.len().saturating_sub(1),
        "done jobs skipped"
    );
    assert!(
        outputs(&killed) == files,
        "resumed run = uninterrupted run, byte for byte"
    );

    // Three shards into one folder.
    let sharded = dir.join("sharded");
    for k in 1..=3 {
        let out = batch(&manifest, &sharded, &["--shard", &format!("{k}/3")]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "shard {k}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(
        outputs(&sharded) == files,
        "3 shards = one run, byte for byte"
    );
}

/// 5 broken jobs among 50: 45 outputs, 5 failures named with their
/// reasons, exit 2.
#[test]
fn broken_jobs_fail_alone() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("faults");
    let mut manifest = big_manifest(&data);
    let jobs = manifest["jobs"].as_array_mut().unwrap();
    jobs.truncate(50);
    std::fs::write(
        dir.join("flat.json"),
        r#"[{"x": 10, "y": 10, "t": 0}, {"x": 10, "y": 10, "t": 1}]"#,
    )
    .unwrap();
    jobs[3]["edits"][0]["controllers"] = json!(["NoSuchJoint"]);
    jobs[11]["input"] = json!(dir.join("missing.bvh"));
    jobs[19]["edits"][0]["first"] = json!(5000);
    jobs[19]["edits"][0]["last"] = json!(5010);
    jobs[27]["clip"] = json!(7);
    let e = jobs[38]["edits"][0].as_object_mut().unwrap();
    e.remove("offset");
    e.insert("stroke".into(), json!("flat.json"));
    let broken: Vec<String> = [3, 11, 19, 27, 38]
        .iter()
        .map(|&i| jobs[i]["id"].as_str().unwrap().to_owned())
        .collect();
    let manifest = write_manifest(&dir, "jobs.json", &manifest);
    let out = batch(&manifest, &dir.join("out"), &[]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "some jobs failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result = lines(&out);
    assert_eq!(outputs(&dir.join("out")).len(), 45, "45 outputs");
    for id in &broken {
        let line = &result[id];
        assert_eq!(line["status"], "failed", "{id}");
        eprintln!("failed {id}: {}", line["error"]);
    }
    let reasons: Vec<String> = broken
        .iter()
        .map(|id| result[id]["error"].as_str().unwrap().to_owned())
        .collect();
    assert!(reasons[0].contains("NoSuchJoint"), "{}", reasons[0]);
    assert!(reasons[1].contains("missing.bvh"), "{}", reasons[1]);
    assert!(reasons[2].contains("outside the clip"), "{}", reasons[2]);
    assert!(reasons[3].contains("clip 7"), "{}", reasons[3]);
    assert!(reasons[4].contains("zero length"), "{}", reasons[4]);
    let summary = String::from_utf8_lossy(&out.stderr);
    assert!(
        summary.contains("45 done, 0 skipped, 5 failed"),
        "{summary}"
    );
}

/// A manifest with mistakes is refused whole, before any work, every
/// mistake with its line and job (exit 1).
#[test]
fn manifest_mistakes_are_reported_together() {
    let dir = scratch("mistakes");
    let text = r#"
[defaults]
format = "bvh"

[[jobs]]
id = "a"
input = "walk.bvh"
[[jobs.edits]]
kind = "trajectory"
controllers = ["LeftWrist"]
first = 1
last = 9
offset = [0, -40]
colour = "red"

[[jobs]]
id = "a"
input = "walk.bvh"
[[jobs.edits]]
kind = "trajectory"
controllers = ["LeftWrist"]
first = 1
last = 9

[[jobs]]
id = "c"
input = "walk.bvh"
output = "../outside.bvh"
edits = [{ kind = "pose", frame = 3, stroke = [[0, 0], [10, 10]] }]
"#;
    let path = dir.join("jobs.toml");
    std::fs::write(&path, text).unwrap();
    let out = croquis()
        .args(["batch"])
        .arg(&path)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "invalid manifest");
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("{err}");
    assert!(err.contains("3 problem(s)"), "{err}");
    assert!(
        err.contains("line 6: job `a`") && err.contains("colour"),
        "unknown key: {err}"
    );
    assert!(
        err.contains("line 17: job `a`") && err.contains("offset"),
        "no stroke: {err}"
    );
    assert!(
        err.contains("job `c`") && err.contains("inside the output folder"),
        "outside: {err}"
    );
    assert!(!dir.join("out").exists(), "no work started");
    let syntax = dir.join("syntax.toml");
    std::fs::write(&syntax, "[[jobs]]\nid = \"x\"\ninput = \n").unwrap();
    let out = croquis()
        .args(["batch"])
        .arg(&syntax)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "syntax");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("line 3"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The farm template: `openjd check` accepts it and `openjd run` with
/// three shards gives the outputs of one unsharded run, byte for byte.
/// `CROQUIS_OPENJD` names the openjd executable (`scripts/setup.sh` puts
/// it in `.venv-openjd`); with `CROQUIS_REQUIRE_OPENJD=1` (`.ci/run`) a
/// missing one fails the test.
#[test]
fn openjd_runs_the_template_in_three_shards() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let openjd = std::env::var_os("CROQUIS_OPENJD")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            concat!(env!("CARGO_MANIFEST_DIR"), "/../.venv-openjd/bin/openjd").into()
        });
    if !openjd.is_file() {
        assert!(
            std::env::var("CROQUIS_REQUIRE_OPENJD").as_deref() != Ok("1"),
            "CROQUIS_REQUIRE_OPENJD=1 but {} is missing",
            openjd.display()
        );
        eprintln!(
            "!!!!! SKIPPED: {} missing; set CROQUIS_REQUIRE_OPENJD=1 to make this a failure !!!!!",
            openjd.display()
        );
        return;
    }
    let template = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../farm/openjd/croquis-batch.yaml"
    );
    let check = Command::new(&openjd)
        .args(["check", template])
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "openjd check: {}",
        String::from_utf8_lossy(&check.stdout)
    );
    let dir = scratch("openjd");
    let mut manifest = big_manifest(&data);
    manifest["jobs"].as_array_mut().unwrap().truncate(30);
    let manifest = write_manifest(&dir, "jobs.json", &manifest);
    let whole = dir.join("whole");
    assert_eq!(
        batch(&manifest, &whole, &[]).status.code(),
        Some(0),
        "one run"
    );
    let farm = dir.join("farm");
    let run = Command::new(&openjd)
        .args(["run", template, "--step", "Batch"])
        .arg("-p")
        .arg(format!("Manifest={}", manifest.display()))
        .arg("-p")
        .arg(format!("OutDir={}", farm.display()))
        .arg("-p")
        .arg(format!("Croquis={}", env!("CARGO_BIN_EXE_croquis")))
        .args(["-p", "Shards=3", "-p", "Backend=cpu"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "openjd run: {log}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for k in 1..=3 {
        assert!(
            farm.join(format!("croquis-batch.{k}-of-3.jsonl")).is_file(),
            "task {k} ran"
        );
    }
    let (a, b) = (outputs(&whole), outputs(&farm));
    assert_eq!(a.len(), 30, "30 outputs");
    assert!(a == b, "3 openjd tasks = one run, byte for byte");
    eprintln!(
        "openjd run: 3 tasks, {} outputs identical to the unsharded run",
        b.len()
    );
}

/// A pose edit after a trajectory edit, in one job: the output passes
/// through the drawn pose at its frame and keeps the trajectory edit.
#[test]
fn pose_edits_key_the_drawn_pose() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("pose");
    let stroke = [
        [600.0, 650.0],
        [620.0, 450.0],
        [680.0, 250.0],
        [760.0, 120.0],
    ];
    let manifest = json!({"jobs": [{
        "id": "walk-pose",
        "input": data.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        "edits": [
            {"kind": "trajectory", "controllers": ["LeftWrist"], "first": 200, "last": 260, "offset": [0, -40]},
            {"kind": "pose", "frame": 300, "stroke": stroke, "fit": true},
        ],
    }]});
    let path = write_manifest(&dir, "jobs.json", &manifest);
    let out = batch(&path, &dir.join("out"), &[]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let load = |p: &Path| croquis_engine::import::load(p, &Default::default()).unwrap();
    let before = load(&data.join("bvh/cmu_131_01_start_walk_stop.bvh"));
    let after = load(&dir.join("out/walk-pose.bvh"));
    let moved = |frame: f32| {
        let a = before.clips[0]
            .sample(&before.rig, frame)
            .world_positions(&before.rig);
        let b = after.clips[0]
            .sample(&after.rig, frame)
            .world_positions(&after.rig);
        a.iter()
            .zip(&b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0f32, f32::max)
    };
    assert!(moved(300.0) > 1.0, "posed at frame 300 ({})", moved(300.0));
    assert!(
        moved(230.0) > 1.0,
        "the trajectory edit kept ({})",
        moved(230.0)
    );
    assert!(
        moved(100.0) < 1e-3,
        "untouched far from both ({})",
        moved(100.0)
    );
}

/// A trajectory job with a contact: the left wrist redrawn over frames
/// 200–260 of the CMU walk while the right ankle is held where it was at
/// frame 200 (a planted foot). In the written BVH the ankle stays on its
/// point at every frame of the range (it walks away without the contact);
/// a contact outside the interval fails its job alone, with the frames.
#[test]
fn contacts_hold_a_planted_foot_in_a_batch_job() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("contacts");
    let input = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let load = |p: &Path| croquis_engine::import::load(p, &Default::default()).unwrap();
    let before = load(&input);
    let rig = &before.rig;
    let ankle = rig.require("RightAnkle").unwrap();
    let world = |scene: &croquis_engine::import::ImportedScene, frame: i32| {
        scene.clips[0]
            .sample(&scene.rig, frame as f32)
            .world_positions(&scene.rig)
    };
    let point = world(&before, 200)[ankle];
    // Shin and thigh: the two bones above the ankle.
    let leg: f32 = {
        let w = world(&before, 200);
        let knee = rig.parent(ankle).unwrap();
        let hip = rig.parent(knee).unwrap();
        w[ankle].distance(w[knee]) + w[knee].distance(w[hip])
    };
    let edit = |contact: serde_json::Value| {
        json!({"kind": "trajectory", "controllers": ["LeftWrist"], "first": 200, "last": 260,
               "offset": [0, -40], "contacts": [contact]})
    };
    // "planted" leaves the point out (where the ankle is at frame 200),
    // "on-point" names it.
    let manifest = json!({"jobs": [
        {"id": "planted", "input": input,
         "edits": [edit(json!({"controller": "RightAnkle", "frames": [200, 260]}))]},
        {"id": "on-point", "input": input,
         "edits": [edit(json!({"controller": "RightAnkle", "point": point.to_array(), "frames": [200, 260]}))]},
        {"id": "outside", "input": input,
         "edits": [edit(json!({"controller": "RightAnkle", "frames": [150, 260]}))]},
    ]});
    let path = write_manifest(&dir, "jobs.json", &manifest);
    let out = batch(&path, &dir.join("out"), &[]);
    let report = lines(&out);
    for id in ["planted", "on-point"] {
        assert_eq!(report[id]["status"], "done", "{id}: {report:?}");
    }
    let why = report["outside"]["error"].as_str().unwrap_or_default();
    assert!(
        why.contains("150"),
        "the outside contact names its frames: {why}"
    );

    let mut held = 0.0f32;
    let mut walked = 0.0f32;
    let after = load(&dir.join("out/planted.bvh"));
    for id in ["planted", "on-point"] {
        let out = load(&dir.join(format!("out/{id}.bvh")));
        for f in 200..=260 {
            held = held.max(world(&out, f)[ankle].distance(point));
            walked = walked.max(world(&before, f)[ankle].distance(point));
        }
    }
    let wrist = rig.require("LeftWrist").unwrap();
    let redrawn = world(&after, 230)[wrist].distance(world(&before, 230)[wrist]);
    eprintln!(
        "batch contacts: ankle within {:.2e} × leg of its point over 61 frames, both jobs \
         (it walks {:.2} × leg away without); wrist moved {redrawn:.2}",
        held / leg,
        walked / leg
    );
    assert!(walked > 0.05 * leg, "the foot moves without the contact");
    assert!(
        held <= 1e-4 * leg,
        "ankle {held} from its point (leg {leg})"
    );
    assert!(redrawn > 1.0, "the wrist was redrawn ({redrawn})");
}
