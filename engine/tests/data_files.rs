//! Real data (shared/data) and the report's annex B, checked against
//! derivations written independently of the importers and of `Pose`.
//!
//! The data folder comes from `CROQUIS_TEST_DATA` (default: the workspace's
//! `../shared/data`). When it is missing the tests print a loud line and
//! pass, unless `CROQUIS_REQUIRE_DATA=1`, where they fail.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use croquis_engine::import::{self, ImportOptions};
use croquis_engine::model::error::ModelError;
use croquis_engine::model::pose::Pose;
use croquis_engine::model::rig::Rig;
use glam::{Mat4, Quat, Vec3};
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("CROQUIS_TEST_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data"))
        });
    if dir.is_dir() {
        return Some(dir);
    }
    let required = std::env::var("CROQUIS_REQUIRE_DATA").is_ok_and(|v| v == "1");
    assert!(
        !required,
        "CROQUIS_REQUIRE_DATA=1 but the data folder {} is missing",
        dir.display()
    );
    // Straight to stderr, past the test harness's capture, so a skip is seen.
    let line = format!(
        "!!!!! SKIPPED: test data folder {} not found (set CROQUIS_TEST_DATA) !!!!!\n",
        dir.display()
    );
    let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
    None
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Max distance between two position sets, relative to the bounding-box
/// diagonal of `expected`.
fn max_relative_error(got: &[Vec3], expected: &[Vec3]) -> (f32, f32) {
    assert_eq!(got.len(), expected.len(), "position counts differ");
    let lo = expected
        .iter()
        .copied()
        .fold(Vec3::splat(f32::INFINITY), Vec3::min);
    let hi = expected
        .iter()
        .copied()
        .fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
    let diag = (hi - lo).length().max(f32::MIN_POSITIVE);
    let err = got
        .iter()
        .zip(expected)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    (err / diag, diag)
}

// ---------------------------------------------------------------- glTF

/// Local TRS per node at time `t` (seconds), from the file directly: rest
/// TRS, overridden by the animation's LINEAR channels when given.
fn gltf_locals(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    anim: Option<&gltf::Animation<'_>>,
    t: f32,
) -> Vec<Mat4> {
    let mut trs: Vec<(Vec3, Quat, Vec3)> = doc
        .nodes()
        .map(|n| {
            let (t, r, s) = n.transform().decomposed();
            (Vec3::from(t), Quat::from_array(r), Vec3::from(s))
        })
        .collect();
    let Some(anim) = anim else {
        return doc
            .nodes()
            .map(|n| Mat4::from_cols_array_2d(&n.transform().matrix()))
            .collect();
    };
    for ch in anim.channels() {
        assert_eq!(
            ch.sampler().interpolation(),
            gltf::animation::Interpolation::Linear,
            "test derivation handles LINEAR only"
        );
        let r = ch.reader(|b| Some(&buffers[b.index()].0[..]));
        let times: Vec<f32> = r.read_inputs().expect("inputs").collect();
        // Segment and fraction at t, clamped.
        let k = times.iter().rposition(|&x| x <= t).unwrap_or(0);
        let (k1, s) = if k + 1 < times.len() && t > times[k] {
            (k + 1, (t - times[k]) / (times[k + 1] - times[k]))
        } else {
            (k, 0.0)
        };
        let k = if t < times[0] { 0 } else { k };
        let node = ch.target().node().index();
        use gltf::animation::util::ReadOutputs as O;
        match r.read_outputs().expect("outputs") {
            O::Translations(it) => {
                let v: Vec<Vec3> = it.map(Vec3::from).collect();
                trs[node].0 = v[k].lerp(v[k1], s);
            }
            O::Rotations(it) => {
                let v: Vec<Quat> = it.into_f32().map(Quat::from_array).collect();
                trs[node].1 = v[k].slerp(v[k1], s);
            }
            O::Scales(it) => {
                let v: Vec<Vec3> = it.map(Vec3::from).collect();
                trs[node].2 = v[k].lerp(v[k1], s);
            }
            O::MorphTargetWeights(_) => {}
        }
    }
    trs.iter()
        .map(|&(t, r, s)| Mat4::from_scale_rotation_translation(s, r, t))
        .collect()
}

/// Global matrix per node, walking the scene trees from their roots.
fn gltf_globals(doc: &gltf::Document, locals: &[Mat4]) -> Vec<Mat4> {
    let mut global = vec![Mat4::IDENTITY; locals.len()];
    let mut has_parent = vec![false; locals.len()];
    for n in doc.nodes() {
        for c in n.children() {
            has_parent[c.index()] = true;
        }
    }
    let mut stack: Vec<(gltf::Node<'_>, Mat4)> = doc
        .nodes()
        .filter(|n| !has_parent[n.index()])
        .map(|n| (n, Mat4::IDENTITY))
        .collect();
    while let Some((node, parent)) = stack.pop() {
        let g = parent * locals[node.index()];
        global[node.index()] = g;
        stack.extend(node.children().map(|c| (c, g)));
    }
    global
}

fn joint_controller(rig: &Rig, node: &gltf::Node<'_>) -> usize {
    let base = node
        .name()
        .map_or_else(|| format!("node{}", node.index()), str::to_owned);
    rig.index_of(&base)
        .or_else(|| rig.index_of(&format!("{base}#{}", node.index())))
        .expect("every joint is a controller")
}

fn check_gltf(path: &Path) -> f32 {
    let scene = import::load(path, &ImportOptions::default()).expect("import");
    let (doc, buffers, _images) = gltf::import(path).expect("gltf crate reads it");
    let skin = doc.skins().next().expect("a skin");
    let joints: Vec<gltf::Node<'_>> = skin.joints().collect();
    let ctrl: Vec<usize> = joints
        .iter()
        .map(|j| joint_controller(&scene.rig, j))
        .collect();
    let mut worst = 0.0f32;
    let again = Rig::from_json(&scene.rig.to_json()).expect("rig JSON parses");
    assert_eq!(again, scene.rig, "{}: rig JSON round trip", path.display());

    // Rest pose: node matrices composed straight from the file.
    let globals = gltf_globals(&doc, &gltf_locals(&doc, &buffers, None, 0.0));
    let want: Vec<Vec3> = joints
        .iter()
        .map(|j| globals[j.index()].w_axis.truncate())
        .collect();
    let all = Pose::rest(&scene.rig).world_positions(&scene.rig);
    let got: Vec<Vec3> = ctrl.iter().map(|&c| all[c]).collect();
    let (err, diag) = max_relative_error(&got, &want);
    println!(
        "{}: {} joints, rest FK max error {err:.2e} × diag ({diag:.3})",
        path.display(),
        joints.len()
    );
    assert!(err < 1e-5, "{}: rest FK error {err}", path.display());
    worst = worst.max(err);

    // Animations: keys and between keys.
    let fps = ImportOptions::default().frame_rate;
    assert_eq!(
        scene.clips.len(),
        doc.animations().count(),
        "one clip per animation"
    );
    for (anim, clip) in doc.animations().zip(&scene.clips) {
        let (f0, f1) = clip.frame_range().expect("keys");
        let mut anim_worst = 0.0f32;
        for k in 0..=12 {
            let frame = f0 + (f1 - f0) * k as f32 / 12.0 + if k % 2 == 1 { 0.37 } else { 0.0 };
            let frame = frame.min(f1);
            let globals =
                gltf_globals(&doc, &gltf_locals(&doc, &buffers, Some(&anim), frame / fps));
            let want: Vec<Vec3> = joints
                .iter()
                .map(|j| globals[j.index()].w_axis.truncate())
                .collect();
            let all = clip.sample(&scene.rig, frame).world_positions(&scene.rig);
            let got: Vec<Vec3> = ctrl.iter().map(|&c| all[c]).collect();
            let (err, _) = max_relative_error(&got, &want);
            assert!(
                err < 1e-5,
                "{} `{}` frame {frame}: error {err}",
                path.display(),
                clip.name
            );
            anim_worst = anim_worst.max(err);
        }
        println!(
            "  animation `{}`: frames {f0}..{f1}, max error {anim_worst:.2e}",
            clip.name
        );
        worst = worst.max(anim_worst);
    }
    worst
}

#[test]
fn gltf_files_match_node_tree() {
    let Some(dir) = data_dir() else { return };
    for name in [
        "Fox.glb",
        "CesiumMan.glb",
        "RiggedSimple.glb",
        "SimpleSkin.gltf",
    ] {
        let path = dir.join("gltf").join(name);
        let worst = check_gltf(&path);
        println!("{name}: max FK error {worst:.2e} of the joints' bounding-box diagonal");
    }
}

// ----------------------------------------------------------------- BVH

struct TestJoint {
    parent: Option<usize>,
    offset: Vec3,
    channels: Vec<String>,
    name: String,
}

/// A deliberately plain BVH reader: whitespace tokens, a stack of joints.
fn simple_bvh(text: &str) -> (Vec<TestJoint>, Vec<Vec<f32>>) {
    let tokens: Vec<&str> = text.split_whitespace().collect();
    let mut joints: Vec<TestJoint> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut i = 0;
    while tokens[i] != "MOTION" {
        match tokens[i] {
            "ROOT" | "JOINT" => {
                joints.push(TestJoint {
                    parent: stack.last().copied(),
                    offset: Vec3::ZERO,
                    channels: vec![],
                    name: tokens[i + 1].to_owned(),
                });
                i += 2;
            }
            "End" => {
                let p = *stack.last().expect("end site in a joint");
                let name = format!("{}_end", joints[p].name);
                joints.push(TestJoint {
                    parent: Some(p),
                    offset: Vec3::ZERO,
                    channels: vec![],
                    name,
                });
                i += 2;
            }
            "{" => {
                stack.push(joints.len() - 1);
                i += 1;
            }
            "}" => {
                stack.pop();
                i += 1;
            }
            "OFFSET" => {
                let v: Vec<f32> = tokens[i + 1..i + 4]
                    .iter()
                    .map(|t| t.parse().expect("float"))
                    .collect();
                joints[*stack.last().expect("open")].offset = Vec3::new(v[0], v[1], v[2]);
                i += 4;
            }
            "CHANNELS" => {
                let n: usize = tokens[i + 1].parse().expect("count");
                let j = *stack.last().expect("open");
                joints[j].channels = tokens[i + 2..i + 2 + n]
                    .iter()
                    .map(|s| s.to_string())
                    .collect();
                i += 2 + n;
            }
            _ => i += 1,
        }
    }
    // MOTION Frames: n Frame Time: dt values...
    let frames: usize = tokens[i + 2].parse().expect("frames");
    let per: usize = joints.iter().map(|j| j.channels.len()).sum();
    let values: Vec<f32> = tokens[i + 6..]
        .iter()
        .map(|t| t.parse().expect("value"))
        .collect();
    assert_eq!(values.len(), frames * per, "value count");
    (joints, values.chunks(per).map(<[f32]>::to_vec).collect())
}

fn simple_bvh_positions(joints: &[TestJoint], row: &[f32]) -> Vec<Vec3> {
    let mut world: Vec<Mat4> = Vec::new();
    let mut col = 0;
    for j in joints {
        let mut pos = j.offset;
        let mut rot = Mat4::IDENTITY;
        for ch in &j.channels {
            let v = row[col];
            col += 1;
            match ch.as_str() {
                "Xposition" => pos.x += v,
                "Yposition" => pos.y += v,
                "Zposition" => pos.z += v,
                "Xrotation" => rot *= Mat4::from_rotation_x(v.to_radians()),
                "Yrotation" => rot *= Mat4::from_rotation_y(v.to_radians()),
                "Zrotation" => rot *= Mat4::from_rotation_z(v.to_radians()),
                other => panic!("channel {other}"),
            }
        }
        let local = Mat4::from_translation(pos) * rot;
        let g = j.parent.map_or(local, |p| world[p] * local);
        world.push(g);
    }
    world.iter().map(|m| m.w_axis.truncate()).collect()
}

#[test]
fn bvh_files_match_offset_accumulation() {
    let Some(dir) = data_dir() else { return };
    for name in [
        "cmu_131_01_start_walk_stop.bvh",
        "cmu_131_03_start_hop_stop.bvh",
    ] {
        let path = dir.join("bvh").join(name);
        let scene = import::load(&path, &ImportOptions::default()).expect("import");
        let text = std::fs::read_to_string(&path).expect("read");
        let (joints, rows) = simple_bvh(&text);
        let clip = &scene.clips[0];
        assert_eq!(scene.rig.len(), joints.len(), "joints + end sites");
        assert!(
            (clip.frame_rate() - 120.0).abs() < 0.01,
            "120 fps, got {}",
            clip.frame_rate()
        );
        let order: Vec<usize> = joints
            .iter()
            .map(|j| scene.rig.index_of(&j.name).expect("joint"))
            .collect();
        let pick = |all: Vec<Vec3>| -> Vec<Vec3> { order.iter().map(|&c| all[c]).collect() };

        let zeros = vec![0.0; rows[0].len()];
        let (rest_err, diag) = max_relative_error(
            &pick(Pose::rest(&scene.rig).world_positions(&scene.rig)),
            &simple_bvh_positions(&joints, &zeros),
        );
        assert!(rest_err < 1e-5, "{name}: rest error {rest_err}");
        let mut worst = rest_err;
        let last = rows.len() - 1;
        for f in [0, 1, last / 3, last / 2, last] {
            let got = pick(
                clip.sample(&scene.rig, f as f32)
                    .world_positions(&scene.rig),
            );
            let (err, _) = max_relative_error(&got, &simple_bvh_positions(&joints, &rows[f]));
            assert!(err < 1e-5, "{name} frame {f}: error {err}");
            worst = worst.max(err);
        }
        println!(
            "{name}: {} controllers, {} frames, rest error {rest_err:.2e}, max FK error {worst:.2e} × diag ({diag:.2})",
            scene.rig.len(),
            rows.len()
        );
    }
}

// ------------------------------------------------------------- annex B

/// The fenced code blocks of annex B, concatenated.
fn annex_b_json(report: &str) -> String {
    let mut lines = report.lines().skip_while(|l| !l.starts_with("## B "));
    let _heading = lines.next();
    let mut inside = false;
    let mut out = Vec::new();
    for line in lines {
        if line.starts_with("## ") && !inside {
            break;
        }
        if line.trim_start().starts_with("```") {
            inside = !inside;
            continue;
        }
        if inside {
            out.push(line);
        }
    }
    out.join("\n")
}

#[test]
fn annex_b_example_is_rejected_with_location() {
    let Some(dir) = data_dir() else { return };
    let report = dir.join("../reference/collodi2-report-fr.md");
    let text = std::fs::read_to_string(&report).expect("report readable");
    let json = annex_b_json(&text);
    assert!(
        json.contains("\"fabrik_effectors\""),
        "extracted the annex B blocks"
    );
    match Rig::from_json(&json) {
        Err(ModelError::Json {
            line,
            column,
            message,
        }) => {
            let bad = json.lines().nth(line - 1).expect("line exists");
            println!("annex B rejected at line {line}, column {column}: {message}: `{bad}`");
            // The first error: an object `{` where a key was expected, after
            // KneeL's `children` array (objects in place of arrays).
            assert_eq!((line, column), (23, 1), "location of the first error");
            assert_eq!(bad.trim(), "{", "points at the stray object");
        }
        other => panic!("expected a located JSON error, got {other:?}"),
    }
}

#[test]
fn corrected_annex_b_is_accepted() {
    let rig = Rig::from_json_file(&fixture("annex_b_rig.json")).expect("corrected annex B");
    let want = [
        "COG",
        "HipL",
        "KneeL",
        "FootL",
        "HipR",
        "KneeR",
        "FootR",
        "Pelvis",
        "Spine",
        "chest_arms_sep",
        "ShoulderL",
        "ElbowL",
        "HandL",
        "ShoulderR",
        "ElbowR",
        "HandR",
        "Neck",
        "Head",
    ];
    assert_eq!(rig.names(), want, "controllers in parents-first order");
    let sep = rig.index_of("chest_arms_sep").expect("separator");
    assert!(rig.is_separator(sep), "separator flag");
    assert_eq!(rig.fabrik_effectors().len(), 4, "four limbs");
    let arm = &rig.fabrik_effectors()["ArmL"];
    assert_eq!(arm.fk_controller, "HandL", "fk");
    assert_eq!(
        arm.ik_controller.as_deref(),
        Some("HandL_IK"),
        "ik outside the hierarchy"
    );
    let (hl, hr) = (
        rig.index_of("HandL").expect("HandL"),
        rig.index_of("HandR").expect("HandR"),
    );
    let path: Vec<&str> = rig
        .path(hl, hr)
        .expect("connected")
        .iter()
        .map(|&i| rig.name(i))
        .collect();
    assert_eq!(
        path,
        [
            "HandL",
            "ElbowL",
            "ShoulderL",
            "chest_arms_sep",
            "ShoulderR",
            "ElbowR",
            "HandR"
        ],
        "path"
    );
    let head = rig.index_of("Head").expect("Head");
    let y = Pose::rest(&rig).world_positions(&rig)[head].y;
    assert!((y - 1.7).abs() < 1e-5, "head at 1.7 m, got {y}");
    assert!(
        rig.flags(rig.index_of("Neck").expect("Neck")).stretch,
        "flag read"
    );
}

#[test]
fn malformed_rigs_give_typed_errors() {
    let cycle = Rig::from_json_file(&fixture("cycle_flat.json"));
    assert!(
        matches!(&cycle, Err(ModelError::Cycle { name }) if name == "Spine" || name == "Chest"),
        "cycle: {cycle:?}"
    );
    let dup = Rig::from_json_file(&fixture("duplicate_controller.json"));
    assert!(
        matches!(&dup, Err(ModelError::DuplicateController { name }) if name == "HipL"),
        "duplicate: {dup:?}"
    );
    let eff = Rig::from_json_file(&fixture("unknown_effector.json"));
    assert!(
        matches!(&eff, Err(ModelError::UnknownEffectorController { limb, controller })
            if limb == "LegL" && controller == "FootL"),
        "unknown effector: {eff:?}"
    );
    let missing = Rig::from_json_file(&fixture("no_such_file.json"));
    assert!(
        matches!(missing, Err(ModelError::Io { .. })),
        "io error with path"
    );
}
