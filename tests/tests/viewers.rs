//! Independent readers of our glTF exports, in node: the Khronos glTF
//! validator (0 errors, 0 warnings) and three.js (`GLTFLoader` +
//! `AnimationMixer`), whose joint world positions must match Croquis's own
//! evaluation at every frame of the edited interval. Missing node or npm
//! packages fail these tests when `CROQUIS_REQUIRE_NODE=1` (`.ci/run`).

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::export::{self, AnimationSlot, ExportOptions, Format};
use croquis_engine::import::{self, ImportOptions, ImportedScene, Source};
use croquis_engine::model::clip::Clip;
use croquis_tests::{
    clip_diagonal, data_dir, drawn_edit, js_dir, scratch_dir, world_positions, EDITS,
};
use glam::{Quat, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;

fn write(scene: &ImportedScene, clip: &Clip, index: usize, format: Format, path: &Path) {
    let options = ExportOptions {
        format,
        source_clip: index,
        slot: AnimationSlot::Replace,
    };
    export::write(scene, clip, &[], &options, path).unwrap();
}

fn node_json(js: &Path, args: &[String]) -> Vec<serde_json::Value> {
    let out = Command::new("node")
        .current_dir(js)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "node {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Every glTF written from the four shared glTF files, edited (.glb and
/// .gltf + .bin) and unedited, passes the Khronos validator with no error
/// and no warning.
#[test]
fn khronos_validator_accepts_every_export() {
    let (Some(data), Some(js)) = (data_dir(), js_dir()) else {
        return;
    };
    let dir = scratch_dir("viewers-validator");
    let mut files: Vec<PathBuf> = Vec::new();
    for (file, clip, controller, first, last) in EDITS.iter().filter(|e| !e.0.ends_with(".bvh")) {
        let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
        let stem = Path::new(file).file_stem().unwrap().to_str().unwrap();
        let edited = drawn_edit(&scene.rig, &scene.clips[*clip], controller, *first, *last);
        for (name, c, format) in [
            (format!("{stem}-edited.glb"), &edited, Format::Glb),
            (format!("{stem}-edited.gltf"), &edited, Format::Gltf),
            (
                format!("{stem}-unedited.glb"),
                &scene.clips[*clip],
                Format::Glb,
            ),
        ] {
            let path = dir.join(name);
            write(&scene, c, *clip, format, &path);
            files.push(path);
        }
    }
    // A BVH clip written as glTF (a document built from its rig).
    let cmu = import::load(&data.join(EDITS[4].0), &ImportOptions::default()).unwrap();
    let path = dir.join("cmu-from-bvh.glb");
    write(&cmu, &cmu.clips[0], 0, Format::Glb, &path);
    files.push(path);

    let mut args = vec!["validate.mjs".to_string()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    let reports = node_json(&js, &args);
    assert_eq!(reports.len(), files.len(), "one report per file");
    for r in &reports {
        let (errors, warnings) = (
            r["errors"].as_u64().unwrap(),
            r["warnings"].as_u64().unwrap(),
        );
        eprintln!(
            "gltf-validator {}: {errors} errors, {warnings} warnings, {} infos, {} hints",
            r["file"], r["infos"], r["hints"]
        );
        assert!(
            errors == 0 && warnings == 0,
            "{}: {:#}",
            r["file"],
            r["messages"]
        );
    }
}

/// three.js's world positions of the rig's nodes at each frame.
fn three_positions(
    js: &Path,
    path: &Path,
    animation: usize,
    fps: f32,
    frames: (i32, i32),
    nodes: &[usize],
) -> Vec<Vec<Vec3>> {
    let list: Vec<String> = nodes.iter().map(usize::to_string).collect();
    let args = vec![
        "sample.mjs".to_string(),
        path.display().to_string(),
        animation.to_string(),
        fps.to_string(),
        frames.0.to_string(),
        frames.1.to_string(),
        list.join(","),
    ];
    let out = node_json(js, &args);
    out[0]["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|frame| {
            frame
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    let v: Vec<f32> = p
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap() as f32)
                        .collect();
                    Vec3::new(v[0], v[1], v[2])
                })
                .collect()
        })
        .collect()
}

/// Largest distance between three.js's and Croquis's joint positions,
/// relative to the diagonal.
fn player_error(three: &[Vec<Vec3>], ours: &[Vec<Vec3>], diag: f32) -> f32 {
    let mut worst = 0.0f32;
    for (a, b) in three.iter().zip(ours) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max(x.distance(*y) / diag);
        }
    }
    worst
}

/// three.js plays each edited export as Croquis evaluates it: every
/// joint's world position at every frame of the edited interval within
/// 1e-4 of the rig's diagonal. A key shifted after the fact is caught.
#[test]
fn three_js_plays_the_edit_as_croquis_does() {
    const TOLERANCE: f32 = 1e-4;
    let (Some(data), Some(js)) = (data_dir(), js_dir()) else {
        return;
    };
    let dir = scratch_dir("viewers-three");
    for (file, clip, controller, first, last) in EDITS.iter().filter(|e| !e.0.ends_with(".bvh")) {
        let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
        let Source::Gltf(source) = &scene.source else {
            panic!("glTF source")
        };
        let nodes = source.controller_nodes().to_vec();
        let edited = drawn_edit(&scene.rig, &scene.clips[*clip], controller, *first, *last);
        let diag = clip_diagonal(&scene.rig, &edited);
        let stem = Path::new(file).file_stem().unwrap().to_str().unwrap();
        let path = dir.join(format!("{stem}.glb"));
        write(&scene, &edited, *clip, Format::Glb, &path);
        let fps = edited.frame_rate();
        let ours = world_positions(&scene.rig, &edited, *first..=*last);
        let three = three_positions(&js, &path, *clip, fps, (*first, *last), &nodes);
        let err = player_error(&three, &ours, diag);
        eprintln!(
            "three.js vs Croquis, {file}: max joint error {err:.2e} x diagonal over frames {first}..={last} ({} joints)",
            nodes.len()
        );
        assert!(err <= TOLERANCE, "{file}: {err}");

        // The same check fails on a file whose key was moved: the edited
        // controller's parent turned 10 degrees at the middle key.
        let c = scene.rig.require(controller).unwrap();
        let p = scene.rig.parent(c).unwrap_or(c);
        let mut shifted = edited.clone();
        let track = shifted.track_mut(p);
        let mut rotation = track.rotation.clone().unwrap();
        let mid = (first + last) as f32 / 2.0;
        let key = *rotation
            .keys()
            .iter()
            .min_by(|a, b| (a.frame - mid).abs().total_cmp(&(b.frame - mid).abs()))
            .unwrap();
        rotation
            .set_key(croquis_engine::model::clip::RotationKey {
                frame: key.frame,
                value: key.value * Quat::from_rotation_z(10f32.to_radians()),
            })
            .unwrap();
        track.rotation = Some(rotation);
        let bad = dir.join(format!("{stem}-shifted.glb"));
        write(&scene, &shifted, *clip, Format::Glb, &bad);
        let three = three_positions(&js, &bad, *clip, fps, (*first, *last), &nodes);
        let err = player_error(&three, &ours, diag);
        eprintln!("  with a shifted key: {err:.2e} x diagonal (must fail)");
        assert!(
            err > 10.0 * TOLERANCE,
            "{file}: a shifted key went unseen ({err})"
        );
    }
    // A BVH edit written as glTF (a document built from the rig) plays the
    // same in three.js too, at the clip's own 120 fps.
    let (file, clip, controller, first, last) = EDITS[4];
    let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
    let edited = drawn_edit(&scene.rig, &scene.clips[clip], controller, first, last);
    let path = dir.join("cmu.glb");
    write(&scene, &edited, clip, Format::Glb, &path);
    let back = import::load(&path, &ImportOptions::default()).unwrap();
    let Source::Gltf(source) = &back.source else {
        panic!("glTF source")
    };
    let nodes: Vec<usize> = scene
        .rig
        .names()
        .iter()
        .map(|n| source.controller_nodes()[back.rig.require(n).unwrap()])
        .collect();
    let ours = world_positions(&scene.rig, &edited, first..=last);
    let three = three_positions(&js, &path, 0, edited.frame_rate(), (first, last), &nodes);
    let err = player_error(&three, &ours, clip_diagonal(&scene.rig, &edited));
    eprintln!("three.js vs Croquis, {file} as glTF: max joint error {err:.2e} x diagonal over frames {first}..={last}");
    assert!(err <= TOLERANCE, "{file}: {err}");
}

/// A character with no animation is read at rest (frame 0 of a clip named
/// `rest`, with a warning); posed there and written, it gains an animation
/// that the Khronos validator accepts and three.js plays as Croquis does,
/// within 1e-4 of its size.
#[test]
fn a_posed_rest_character_is_read_back_by_the_validator_and_three_js() {
    let (Some(data), Some(js)) = (data_dir(), js_dir()) else {
        return;
    };
    let dir = scratch_dir("viewers-rest");
    let input = croquis_tests::unanimated_cesium(&data, &dir);
    let scene = import::load(&input, &ImportOptions::default()).unwrap();
    assert_eq!(scene.clips.len(), 1);
    assert_eq!(scene.clips[0].name, import::gltf::REST_CLIP);
    assert_eq!(scene.clips[0].frame_range(), Some((0.0, 0.0)));
    assert!(
        scene.warnings[0].starts_with("no animation: rest pose"),
        "{:?}",
        scene.warnings
    );
    let at_rest = scene.clips[0]
        .sample(&scene.rig, 0.0)
        .world_positions(&scene.rig);
    let rest = croquis_engine::model::pose::Pose::rest(&scene.rig).world_positions(&scene.rig);
    let off = at_rest
        .iter()
        .zip(&rest)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f32::max);
    assert!(off < 1e-6, "frame 0 is the rest pose ({off:e})");

    // The left arm raised 50 degrees at frame 0.
    let arm = scene.rig.require("Skeleton_arm_joint_L__4_").unwrap();
    let mut posed = scene.clips[0].clone();
    let value = scene.rig.rest(arm).rotation * Quat::from_rotation_z(50f32.to_radians());
    posed.track_mut(arm).rotation = Some(
        croquis_engine::model::clip::RotationTrack::new(vec![
            croquis_engine::model::clip::RotationKey { frame: 0.0, value },
        ])
        .unwrap(),
    );
    let path = dir.join("cesium-posed.glb");
    write(&scene, &posed, 0, Format::Glb, &path);
    let back = import::load(&path, &ImportOptions::default()).unwrap();
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    assert_eq!(back.clips[0].name, import::gltf::REST_CLIP);

    let report = &node_json(&js, &["validate.mjs".into(), path.display().to_string()])[0];
    assert_eq!(
        (report["errors"].as_u64(), report["warnings"].as_u64()),
        (Some(0), Some(0)),
        "{:#}",
        report["messages"]
    );
    let Source::Gltf(source) = &scene.source else {
        panic!("glTF source")
    };
    let nodes = source.controller_nodes().to_vec();
    let ours = world_positions(&scene.rig, &posed, 0..=0);
    let moved = ours[0]
        .iter()
        .zip(&rest)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f32::max);
    let three = three_positions(&js, &path, 0, posed.frame_rate(), (0, 0), &nodes);
    let size = clip_diagonal(&scene.rig, &posed);
    let err = player_error(&three, &ours, size);
    eprintln!(
        "posed rest character: the pose moved a joint {moved:.3} (size {size:.3}); three.js vs Croquis at frame 0: {err:.2e} x size"
    );
    assert!(moved > 0.05 * size, "the pose moved the arm");
    assert!(err <= 1e-4, "{err}");
}
