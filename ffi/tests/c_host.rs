//! The C host `tests/c/scrub.c`, compiled with the system `cc` against
//! this crate's shared library: 1000 previews of a moving stroke, 10000
//! `pose_at` calls, commit, undo/redo, the bad calls, a second character
//! held by a contact (`croquis_commit_with_contacts`), and a line of
//! action posing the first while the second holds on
//! (`croquis_pose_by_stroke`). Its output must
//! equal the Rust API's for the same calls, and it must run clean under
//! `valgrind --leak-check=full --error-exitcode=1`.
//!
//! Without `cc` or valgrind the test says so loudly and returns, unless
//! `CROQUIS_REQUIRE_CHOST=1` (set by `.ci/run`), which makes that a
//! failure.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::batch::spec::{TrajectorySpec, VIEWPORT};
use croquis_engine::model::camera::framing_camera;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::session::Session;
use croquis_engine::tools::hold::Holds;
use croquis_engine::tools::sketch_pose::SketchOptions;
use croquis_engine::{BackendChoice, EngineOptions};
use croquis_tests::{data_dir, scratch_dir};
use glam::{Mat4, Vec2};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const EDIT: &str = r#"{"controllers": ["LeftWrist"], "first": 200, "last": 319}"#;
const PREVIEWS: i32 = 1000;
const POSES: usize = 10000;

/// Whether `tool` runs; a missing one is a failure under
/// `CROQUIS_REQUIRE_CHOST=1`.
fn have(tool: &str) -> bool {
    let runs = Command::new(tool).arg("--version").output().is_ok();
    if !runs {
        assert!(
            std::env::var("CROQUIS_REQUIRE_CHOST").as_deref() != Ok("1"),
            "CROQUIS_REQUIRE_CHOST=1 but `{tool}` does not run"
        );
        eprintln!("!!!!! SKIPPED: `{tool}` does not run; set CROQUIS_REQUIRE_CHOST=1 to make this a failure !!!!!");
    }
    runs
}

/// The folder cargo put this test build's `libcroquis.so` in: the test
/// binary's own (`target/<profile>/deps`).
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().to_path_buf();
    assert!(
        dir.join("libcroquis.so").is_file(),
        "no libcroquis.so in {}",
        dir.display()
    );
    dir
}

/// Pen move `p` of scrub.c, in the same float operations.
fn stroke(p: i32) -> Vec<StrokeSample> {
    (0..24)
        .map(|i| StrokeSample {
            x: 560.0 + 9.0 * i as f32 + (p % 40) as f32,
            y: 260.0 + 4.0 * i as f32 - 0.5 * (p % 30) as f32,
            t: 0.05 * i as f32,
            frame: None,
        })
        .collect()
}

/// What scrub.c writes, computed through the Rust API.
fn expected(clip: &Path, line: [f32; 4]) -> String {
    let mut session = Session::open(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..Default::default()
    })
    .unwrap();
    let ch = session.load_path(clip, 0).unwrap();
    let spec: TrajectorySpec = serde_json::from_str(EDIT).unwrap();
    let mut edit = session.trajectory_edit(ch, &spec, None).unwrap();
    edit.request.stroke = stroke(PREVIEWS - 1);
    session.preview_trajectory(ch, &edit).unwrap();
    let n = session.rig(ch).unwrap().len();
    let mut world = vec![Mat4::IDENTITY; n];
    let mut sum = 0.0f64;
    for k in 0..POSES {
        session.pose_at(ch, (k % 400) as f32, &mut world).unwrap();
        // Value by value, as scrub.c adds them.
        for v in world.iter().flat_map(|m| m.to_cols_array()) {
            sum += v as f64;
        }
    }
    let mut out = String::new();
    writeln!(out, "checksum {}", value(sum)).unwrap();
    let mut frames = |session: &mut Session, c: usize, label: &str, out: &mut String| {
        for frame in [200.0f32, 260.0, 319.0] {
            session.pose_at(c, frame, &mut world).unwrap();
            write!(out, "{label} {frame}").unwrap();
            for v in world.iter().flat_map(|m| m.to_cols_array()) {
                write!(out, " {}", value(v)).unwrap();
            }
            writeln!(out).unwrap();
        }
    };
    frames(&mut session, ch, "preview", &mut out);
    session.commit().unwrap();
    frames(&mut session, ch, "commit", &mut out);
    frames(&mut session, ch, "redo", &mut out);
    out.push_str("bad calls ok\n");
    // The contact part of scrub.c: b's right hand holds ch's left hand.
    let b = session.load_path(clip, 0).unwrap();
    let contacts = session
        .contacts_from_json(&format!(
            r#"[{{"character": {b}, "controller": "RightWrist", "to": {{"character": {ch}, "controller": "LeftWrist"}}, "frames": [200, 260]}}]"#
        ))
        .unwrap();
    // Set up again, as scrub.c does: on the committed clip.
    let mut edit = session.trajectory_edit(ch, &spec, None).unwrap();
    edit.request.stroke = stroke(PREVIEWS / 2);
    let done = session.commit_with_contacts(ch, &edit, &contacts).unwrap();
    let rig = session.rig(b).unwrap().clone();
    let mut pose = vec![Mat4::IDENTITY; rig.len()];
    session.pose_at(b, 200.0, &mut pose).unwrap();
    let at = |name: &str| pose[rig.require(name).unwrap()].w_axis.truncate();
    let arm = at("RightShoulder").distance(at("RightElbow"))
        + at("RightElbow").distance(at("RightWrist"));
    assert!(
        done.contact_error[0] <= 1e-4 * arm,
        "held within 1e-4 x arm: {} (arm {arm})",
        done.contact_error[0]
    );
    writeln!(
        out,
        "contacts moved {} {} {} error {}",
        done.moved.len(),
        done.moved[0],
        done.moved[1],
        value(done.contact_error[0])
    )
    .unwrap();
    frames(&mut session, b, "held", &mut out);
    // The pose part: the line of action from `line` (20 points, 30 px
    // right, as scrub.c builds it) poses ch while b's left hand holds ch's.
    let camera = framing_camera(
        session.rig(ch).unwrap(),
        session.clip(ch).unwrap(),
        (100, 100),
        VIEWPORT,
    );
    let points: Vec<Vec2> = (0..20)
        .map(|i| {
            let t = i as f32 / 19.0;
            Vec2::new(
                line[0] + (line[2] - line[0]) * t + 30.0,
                line[1] + (line[3] - line[1]) * t,
            )
        })
        .collect();
    let hands = session
        .contacts_from_json(&format!(
            r#"[{{"character": {b}, "controller": "LeftWrist", "to": {{"character": {ch}, "controller": "LeftWrist"}}, "frames": [90, 110]}}]"#
        ))
        .unwrap();
    let done = session
        .pose_line_with_contacts(
            ch,
            100.0,
            &camera,
            &points,
            &SketchOptions::default(),
            &Holds::default(),
            &hands,
        )
        .unwrap();
    assert!(done.out_of_reach.is_empty(), "b's hand reaches ch's");
    assert_eq!(
        done.moved,
        [ch, b],
        "the line poses ch, the contact moves b"
    );
    let error = done.contact_error[0].expect("on at frame 100");
    assert!(error <= 1e-4 * arm, "held within 1e-4 x arm: {error}");
    writeln!(out, "posed {}", done.moved.len()).unwrap();
    for c in [ch, b] {
        session.pose_at(c, 100.0, &mut world).unwrap();
        write!(out, "pose 100").unwrap();
        for v in world.iter().flat_map(|m| m.to_cols_array()) {
            write!(out, " {}", value(v)).unwrap();
        }
        writeln!(out).unwrap();
    }
    out
}

/// The head's and the right toe's pixels as the framing camera sees them
/// at frame 100: the ends of scrub.c's line of action.
fn line_ends(clip: &Path) -> [f32; 4] {
    let mut session = Session::new(croquis_engine::CpuRunner::Fast);
    let ch = session.load_path(clip, 0).unwrap();
    let (rig, anim) = (session.rig(ch).unwrap(), session.clip(ch).unwrap());
    let camera = framing_camera(rig, anim, (100, 100), VIEWPORT);
    let world = anim.sample(rig, 100.0).world_positions(rig);
    let px = |name: &str| {
        camera
            .world_to_screen(world[rig.require(name).unwrap()])
            .pixel
    };
    let (head, toe) = (px("Head_end"), px("RightToe_end"));
    [head[0], head[1], toe[0], toe[1]]
}

/// A value as both sides write it: scrub.c's `%.17g` / `%.9g` read back
/// give the exact double / float, printed here in Rust's shortest form.
fn value(v: impl std::fmt::LowerExp) -> String {
    format!("{v:e}")
}

/// Parses scrub.c's output into the same value format as [`expected`].
fn normalise(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let mut words = line.split(' ');
        let head = words.next().unwrap_or_default();
        match head {
            "checksum" => {
                let v: f64 = words.next().unwrap().parse().unwrap();
                writeln!(out, "checksum {}", value(v)).unwrap();
            }
            "contacts" => {
                let words: Vec<&str> = words.collect();
                let error: f32 = words[5].parse().unwrap();
                writeln!(
                    out,
                    "contacts {} error {}",
                    words[..4].join(" "),
                    value(error)
                )
                .unwrap();
            }
            "preview" | "commit" | "redo" | "held" | "pose" => {
                let frame: f32 = words.next().unwrap().parse().unwrap();
                write!(out, "{head} {frame}").unwrap();
                for w in words {
                    let v: f32 = w.parse().unwrap();
                    write!(out, " {}", value(v)).unwrap();
                }
                writeln!(out).unwrap();
            }
            _ => writeln!(out, "{line}").unwrap(),
        }
    }
    out
}

/// `program` with only `PATH` set: cargo's `LD_LIBRARY_PATH` would load
/// whichever `libcroquis.so` another build left in `target/`, and under
/// its environment valgrind ran twenty times slower on this machine.
fn clean(program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new(program);
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default());
    c
}

/// Fails on the first value where `got` differs from `want`.
fn assert_same(who: &str, got: &str, want: &str) {
    for (row, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        for (col, (a, b)) in g.split(' ').zip(w.split(' ')).enumerate() {
            assert!(
                a == b,
                "{who}: line {row} value {col} is {a}, the Rust API's {b}"
            );
        }
    }
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "{who}: line count"
    );
}

#[test]
fn the_c_host_matches_the_rust_api_and_runs_clean_under_valgrind() {
    let Some(data) = data_dir() else { return };
    if !have("cc") {
        return;
    }
    let clip = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let lib = library_dir();
    let dir = scratch_dir("c-host");
    let exe = dir.join("scrub");
    let built = Command::new("cc")
        .args([
            "-std=c11",
            "-O1",
            "-ffp-contract=off",
            "-Wall",
            "-Wextra",
            "-Werror",
        ])
        .arg("-I")
        .arg(root.join("ffi/include"))
        .arg(root.join("tests/c/scrub.c"))
        .arg("-L")
        .arg(&lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-lcroquis", "-lm", "-o"])
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        built.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let line = line_ends(&clip);
    let ends: Vec<String> = line.iter().map(|v| format!("{v:.9e}")).collect();
    let want = expected(&clip, line);

    let out = dir.join("plain.txt");
    let ran = clean(&exe)
        .arg(&clip)
        .arg(&out)
        .args(&ends)
        .output()
        .unwrap();
    assert!(
        ran.status.success(),
        "scrub failed:\n{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    let got = normalise(&std::fs::read_to_string(&out).unwrap());
    assert_same("the C host", &got, &want);
    eprintln!(
        "C host: {} lines equal to the Rust API's ({PREVIEWS} previews, {POSES} pose_at)",
        got.lines().count()
    );

    if !have("valgrind") {
        return;
    }
    let out = dir.join("valgrind.txt");
    let started = std::time::Instant::now();
    let checked = clean("valgrind")
        .args(["--leak-check=full", "--error-exitcode=1", "--quiet"])
        .arg(format!(
            "--suppressions={}",
            root.join("tests/c/valgrind.supp").display()
        ))
        .arg(&exe)
        .arg(&clip)
        .arg(&out)
        .args(&ends)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&checked.stderr);
    assert!(checked.status.success(), "valgrind found errors:\n{report}");
    let got = normalise(&std::fs::read_to_string(&out).unwrap());
    assert_same("the C host under valgrind", &got, &want);
    eprintln!(
        "valgrind: 0 errors, 0 leaks ({:.1} s)",
        started.elapsed().as_secs_f64()
    );
}
