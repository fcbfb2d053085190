//! A newcomer's path through the CLI on files the project did not make
//! (CesiumMan.glb, a CMU BVH): `inspect` → `select` → `pose` →
//! `trajectory` → `surface`, each command opening the previous one's
//! output, with a bodyline handed from `select` to the others, a rig JSON
//! laid over the file, and PNG pictures.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn croquis(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_croquis"))
        .env("CROQUIS_VALIDATION", "1")
        .args(["--backend", "cpu"])
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("croquis-user-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Pixels of controllers at `frame`, from `inspect --frame --json`.
fn pixels(file: &Path, frame: f32) -> serde_json::Map<String, Value> {
    let text = ok(&croquis(&[
        "inspect",
        s(file),
        "--json",
        "--frame",
        &frame.to_string(),
    ]));
    let description: Value = serde_json::from_str(&text).unwrap();
    description["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["name"].as_str().unwrap().to_string(), c["pixel"].clone()))
        .collect()
}

/// `count` points from `a` to `b`, bowed sideways by `bow` pixels.
fn stroke(a: &Value, b: &Value, bow: f32, count: usize) -> String {
    let (a, b) = (
        [a[0].as_f64().unwrap() as f32, a[1].as_f64().unwrap() as f32],
        [b[0].as_f64().unwrap() as f32, b[1].as_f64().unwrap() as f32],
    );
    let points: Vec<[f32; 2]> = (0..count)
        .map(|i| {
            let t = i as f32 / (count - 1) as f32;
            let side = bow * 4.0 * t * (1.0 - t);
            [a[0] + (b[0] - a[0]) * t + side, a[1] + (b[1] - a[1]) * t]
        })
        .collect();
    serde_json::to_string(&points).unwrap()
}

/// A PNG's width and height from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is a PNG",
        path.display()
    );
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Largest world-position change between two files' clips at `frame`.
fn moved(a: &Path, b: &Path, frame: f32) -> f32 {
    let load = |p: &Path| croquis_engine::import::load(p, &Default::default()).unwrap();
    let (a, b) = (load(a), load(b));
    let pa = a.clips[0].sample(&a.rig, frame).world_positions(&a.rig);
    let pb = b.clips[0].sample(&b.rig, frame).world_positions(&b.rig);
    pa.iter()
        .zip(&pb)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max)
}

#[test]
fn cesium_man_from_inspect_to_surface() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let glb = data.join("gltf/CesiumMan.glb");
    let dir = scratch("cesium");
    let px = pixels(&glb, 10.0);
    let (foot, neck) = ("leg_joint_L_5", "Skeleton_neck_joint_2");
    let select_stroke = dir.join("select.json");
    std::fs::write(&select_stroke, stroke(&px[foot], &px[neck], 8.0, 12)).unwrap();
    let line = dir.join("line.json");
    let text = ok(&croquis(&[
        "select",
        s(&glb),
        "--frame",
        "10",
        "--stroke-file",
        s(&select_stroke),
        "--svg",
        s(&dir.join("select.svg")),
        "--png",
        "--save-bodyline",
        s(&line),
    ]));
    assert!(
        text.contains(&format!("--bodyline {foot}..{neck}")),
        "{text}"
    );
    let (w, h) = png_size(&dir.join("select.png"));
    assert!(w >= 500 && h >= 300, "{w}×{h}");

    let loa = dir.join("loa.json");
    std::fs::write(&loa, stroke(&px[foot], &px[neck], 60.0, 24)).unwrap();
    let text = ok(&croquis(&[
        "pose",
        s(&glb),
        "--frame",
        "10",
        "--bodyline",
        s(&line),
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("pose.svg")),
        "--png",
    ]));
    assert!(
        text.contains(&format!("{foot} ->")),
        "the handed bodyline: {text}"
    );
    let posed = dir.join("pose.glb");
    assert!(moved(&glb, &posed, 10.0) > 0.01, "posed at frame 10");
    assert!(moved(&glb, &posed, 30.0) < 1e-4, "other keys kept");

    let traj = dir.join("traj");
    ok(&croquis(&[
        "trajectory",
        s(&posed),
        "--bodyline",
        "torso_joint_3..Skeleton_arm_joint_L__2_",
        "--first",
        "5",
        "--last",
        "30",
        "--offset",
        "30,-60",
        "--out",
        s(&traj),
        "--png",
    ]));
    let edited = traj.join("pose_trajectory.glb");
    assert!(moved(&posed, &edited, 20.0) > 0.01, "the arm moved");
    assert!(
        moved(&posed, &edited, 40.0) < 1e-4,
        "outside the interval kept"
    );
    png_size(&traj.join("pose_trajectory.png"));

    let surf = dir.join("surf");
    let text = ok(&croquis(&[
        "surface",
        s(&edited),
        "--bodyline",
        s(&line),
        "--keys",
        "1,12,24,36,48",
        "--out",
        s(&surf),
        "--png",
    ]));
    let within: f32 = text
        .split("within ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect(&text);
    let before: f32 = text
        .split("was ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect(&text);
    assert!(
        within < before,
        "posing brings the bodyline onto its lines: {text}"
    );
    let result = surf.join("pose_trajectory_surface.glb");
    assert!(
        moved(&edited, &result, 18.0) > 1e-3,
        "re-animated between keys"
    );
    png_size(&surf.join("pose_trajectory_surface.png"));
}

#[test]
fn cmu_bvh_chained_through_croquis_json_with_a_rig_overlay() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let bvh = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let dir = scratch("cmu");
    // The file's skeleton as a rig JSON, edited: the left leg becomes a
    // limb with an IK handle.
    let rig = dir.join("rig.json");
    ok(&croquis(&["rig", "export", s(&bvh), "--out", s(&rig)]));
    let mut json: Value = serde_json::from_str(&std::fs::read_to_string(&rig).unwrap()).unwrap();
    fn mark(node: &mut Value) {
        if let Some(name) = node["name"].as_str() {
            if ["LeftHip", "LeftKnee", "LeftAnkle"].contains(&name) {
                node["limb"] = "leg_L".into();
            }
        }
        if let Some(children) = node["children"].as_array_mut() {
            children.iter_mut().for_each(mark);
        }
    }
    mark(&mut json["root"]);
    json["fabrik_effectors"] = serde_json::json!({"leg_L": {"fk_controller": "LeftAnkle", "ik_controller": "LeftFoot_IK"}});
    std::fs::write(&rig, json.to_string()).unwrap();
    let text = ok(&croquis(&["inspect", s(&bvh), "--rig", s(&rig)]));
    assert!(
        text.contains("limb leg_L") && text.contains("FABRIK effectors"),
        "{text}"
    );

    let px = pixels(&bvh, 100.0);
    let loa = dir.join("loa.json");
    std::fs::write(&loa, stroke(&px["LeftToe_end"], &px["Head_end"], 40.0, 20)).unwrap();
    let text = ok(&croquis(&[
        "pose",
        s(&bvh),
        "--rig",
        s(&rig),
        "--frame",
        "100",
        "--bodyline",
        "LeftToe_end..Head_end",
        "--stroke-file",
        s(&loa),
        "--format",
        "json",
        "--svg",
        s(&dir.join("pose.svg")),
    ]));
    assert!(
        text.contains("IK handles: LeftFoot_IK"),
        "the overlay's effector: {text}"
    );
    let posed = dir.join("pose.json");
    let traj = dir.join("traj");
    ok(&croquis(&[
        "trajectory",
        s(&posed),
        "--controller",
        "LeftWrist",
        "--first",
        "90",
        "--last",
        "130",
        "--offset",
        "0,-40",
        "--out",
        s(&traj),
    ]));
    assert!(moved(&posed, &traj.join("pose_trajectory.json"), 110.0) > 0.5);

    let unknown = croquis(&[
        "pose",
        s(&bvh),
        "--frame",
        "100",
        "--bodyline",
        "LeftToes..Head_end",
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("x.svg")),
    ]);
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        !unknown.status.success() && err.contains("did you mean `LeftToe`"),
        "{err}"
    );
    let two_chains = croquis(&[
        "trajectory",
        s(&bvh),
        "--bodyline",
        "LeftWrist..RightWrist",
        "--first",
        "90",
        "--last",
        "130",
        "--offset",
        "0,-40",
        "--out",
        s(&dir.join("t2")),
    ]);
    let err = String::from_utf8_lossy(&two_chains.stderr);
    assert!(err.contains("meet at"), "{err}");
    let bad_rig = dir.join("bad.json");
    std::fs::write(
        &bad_rig,
        r#"{"root": {"name": "Hips", "children": [{"name": "LeftAnkle"}]}}"#,
    )
    .unwrap();
    let mismatch = croquis(&["inspect", s(&bvh), "--rig", s(&bad_rig)]);
    let err = String::from_utf8_lossy(&mismatch.stderr);
    assert!(err.contains("`LeftAnkle` does not match the file"), "{err}");
}

/// `pose FILE --ghosts`: a line drawn on a ghost (drawn 4 px per frame to
/// the right of where the camera sees it) poses that ghost's frame; the
/// current frame and the other ghost keep their poses, and `--ghost` past
/// the last one is a typed error.
#[test]
fn a_line_drawn_on_a_ghost_poses_its_frame() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let bvh = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let dir = scratch("ghost");
    let px = pixels(&bvh, 140.0);
    let shift =
        |p: &Value| serde_json::json!([p[0].as_f64().unwrap() + 160.0, p[1].as_f64().unwrap()]);
    let loa = dir.join("loa.json");
    std::fs::write(
        &loa,
        stroke(
            &shift(&px["LeftToe_end"]),
            &shift(&px["Head_end"]),
            30.0,
            20,
        ),
    )
    .unwrap();
    let text = ok(&croquis(&[
        "pose",
        s(&bvh),
        "--frame",
        "100",
        "--ghosts",
        "140,180",
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("ghost.svg")),
        "--png",
    ]));
    assert!(text.contains("posed ghost 1 (frame 140)"), "{text}");
    let posed = dir.join("ghost.bvh");
    assert!(
        moved(&bvh, &posed, 140.0) > 0.01,
        "the ghost's frame is posed"
    );
    for f in [100.0, 180.0] {
        assert!(moved(&bvh, &posed, f) < 1e-4, "frame {f} kept");
    }
    let past = croquis(&[
        "pose",
        s(&bvh),
        "--frame",
        "100",
        "--ghosts",
        "140,180",
        "--ghost",
        "3",
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("past.svg")),
    ]);
    let err = String::from_utf8_lossy(&past.stderr);
    assert!(err.contains("ghost 3: there are 2 ghost(s)"), "{err}");
}

/// A rigged character with no animation is a character at rest: `inspect`
/// says so, `select` and `pose` work at frame 0, and the posed file gains
/// an animation that reads back with the pose and no warning.
#[test]
fn an_unanimated_rig_is_posed_from_its_rest_pose() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    let dir = scratch("rest");
    let rest = croquis_tests::unanimated_cesium(&data, &dir);
    let out = croquis(&["inspect", s(&rest)]);
    let text = ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no animation: rest pose"), "{err}");
    assert!(text.contains("animation 0 `rest`: frames 0..0"), "{text}");
    let px = pixels(&rest, 0.0);
    let (foot, neck) = ("leg_joint_L_5", "Skeleton_neck_joint_2");
    let loa = dir.join("loa.json");
    std::fs::write(&loa, stroke(&px[foot], &px[neck], 60.0, 24)).unwrap();
    let line = dir.join("line.json");
    ok(&croquis(&[
        "select",
        s(&rest),
        "--frame",
        "0",
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("select.svg")),
        "--save-bodyline",
        s(&line),
    ]));
    ok(&croquis(&[
        "pose",
        s(&rest),
        "--frame",
        "0",
        "--bodyline",
        s(&line),
        "--stroke-file",
        s(&loa),
        "--svg",
        s(&dir.join("posed.svg")),
    ]));
    let posed = dir.join("posed.glb");
    let out = croquis(&["inspect", s(&posed)]);
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("warning"),
        "the posed file has its animation"
    );
    assert!(ok(&out).contains("1 animation(s)"));
    assert!(moved(&rest, &posed, 0.0) > 0.01, "posed at frame 0");
}

/// A Z-up BVH (`tests/data/zup_figure.bvh`): `inspect` says it looks Z up;
/// with `--up z` the default camera sees it standing, a trajectory edit
/// works, and the written BVH keeps the file's own axes: the same
/// hierarchy and, on every frame outside the edit, the same motion line.
#[test]
fn a_z_up_bvh_is_read_standing_and_written_in_its_own_axes() {
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/zup_figure.bvh");
    let dir = scratch("zup");
    let text = ok(&croquis(&["inspect", s(&input)]));
    assert!(text.contains("looks Z-up: pass --up z"), "{text}");
    let upright = ok(&croquis(&["inspect", s(&input), "--up", "z"]));
    assert!(!upright.contains("looks Z-up"), "{upright}");
    let extent = |up: &str| {
        let text = ok(&croquis(&[
            "inspect",
            s(&input),
            "--json",
            "--frame",
            "0",
            "--up",
            up,
        ]));
        let description: Value = serde_json::from_str(&text).unwrap();
        let pixel = |name: &str| {
            let c = description["controllers"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["name"] == name)
                .unwrap();
            [
                c["pixel"][0].as_f64().unwrap(),
                c["pixel"][1].as_f64().unwrap(),
            ]
        };
        let (head, foot) = (pixel("Head"), pixel("LeftFoot"));
        (foot[1] - head[1], (foot[0] - head[0]).abs())
    };
    let (down, across) = extent("z");
    assert!(
        down > 3.0 * across,
        "standing with --up z: head {down:.0} px above the foot, {across:.0} across"
    );
    let (down, _) = extent("y");
    assert!(down < 10.0, "lying down without it ({down:.0} px)");

    let out = dir.join("out");
    ok(&croquis(&[
        "trajectory",
        s(&input),
        "--up",
        "z",
        "--controller",
        "LeftHand",
        "--offset",
        "25,0",
        "--first",
        "20",
        "--last",
        "39",
        "--out",
        s(&out),
    ]));
    let written = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "bvh"))
        .expect("a BVH written");
    let (a, b) = (
        std::fs::read_to_string(&input).unwrap(),
        std::fs::read_to_string(&written).unwrap(),
    );
    let split = |t: &str| {
        let (head, motion) = t.split_once("MOTION").unwrap();
        (
            head.to_owned(),
            motion
                .lines()
                .skip(3)
                .map(str::to_owned)
                .collect::<Vec<_>>(),
        )
    };
    let ((head_a, lines_a), (head_b, lines_b)) = (split(&a), split(&b));
    let tokens = |t: &str| -> Vec<String> {
        t.split_whitespace()
            .map(|w| w.parse::<f64>().map_or(w.to_owned(), |v| format!("{v}")))
            .collect()
    };
    assert_eq!(
        tokens(&head_a),
        tokens(&head_b),
        "the same hierarchy, offsets (the same numbers) and channels"
    );
    assert_eq!(lines_a.len(), lines_b.len());
    for (f, (x, y)) in lines_a.iter().zip(&lines_b).enumerate() {
        if !(20..=39).contains(&f) {
            assert_eq!(x, y, "frame {f} unchanged bit for bit");
        }
    }
    assert!(
        (20..=39).any(|f| lines_a[f] != lines_b[f]),
        "the edit changed its frames"
    );
}

/// Imperfect files kept in `tests/data`: a BVH with one motion line past
/// its `Frames:` header (CRLF, tabs, no final newline, a named End Site)
/// is read as declared with one warning naming the extra line; a glTF
/// never animated is read at rest.
#[test]
fn imperfect_files_are_read_with_a_warning() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    let bvh = data.join("extra_frame.bvh");
    let motion = std::fs::read_to_string(&bvh)
        .unwrap()
        .lines()
        .position(|l| l.trim() == "MOTION")
        .unwrap()
        + 1;
    let out = croquis(&["inspect", s(&bvh), "--up", "z"]);
    let text = ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    let warning = format!(
        "BVH line {}: 1 motion frame(s) past the 59 that `Frames:` declares, ignored",
        motion + 62
    );
    assert!(err.contains(&warning), "{err}");
    assert!(text.contains("frames 0..58 (59 frames)"), "{text}");
    assert!(text.contains("Head_end"), "the named End Site: {text}");

    let out = croquis(&["inspect", s(&data.join("simple_skin_rest.gltf"))]);
    let text = ok(&out);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no animation: rest pose"),
        "a warning, not a failure"
    );
    assert!(text.contains("animation 0 `rest`: frames 0..0"), "{text}");
}
