//! Exports written back in the source's format and read again: key-level
//! round trips on the six shared files, untouched data byte for byte,
//! edited clips as the same motion, and bad input as typed errors.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::export::{self, AnimationSlot, ExportError, ExportOptions, Format};
use croquis_engine::import::{self, ImportOptions, ImportedScene};
use croquis_engine::model::clip::Clip;
use croquis_engine::model::curve::Curve;
use croquis_tests::{clip_diagonal, data_dir, drawn_edit, scratch_dir, world_positions, EDITS};
use std::path::Path;

fn options(format: Format, clip: usize) -> ExportOptions {
    ExportOptions {
        format,
        source_clip: clip,
        slot: AnimationSlot::Replace,
    }
}

/// Writes `clip` for `scene` into `dir` and reads the file back.
fn round_trip(
    scene: &ImportedScene,
    clip: &Clip,
    format: Format,
    clip_index: usize,
    dir: &Path,
    name: &str,
) -> ImportedScene {
    let path = dir.join(format!("{name}.{}", format.extension()));
    let written = export::write(scene, clip, &[], &options(format, clip_index), &path).unwrap();
    assert!(
        written.files.iter().all(|f| f.is_file()),
        "{:?}",
        written.files
    );
    import::load(&path, &ImportOptions::default()).unwrap()
}

fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

/// Every key of `b` equals `a`'s (times, values, tangents) within `rel`.
fn assert_same_keys(label: &str, a: &Clip, b: &Clip, rel: f32) -> f32 {
    let mut worst = 0.0f32;
    let mut check = |what: String, x: f32, y: f32| {
        worst = worst.max((x - y).abs() / x.abs().max(y.abs()).max(1.0));
        assert!(close(x, y, rel), "{label}: {what}: {x} vs {y}");
    };
    for (c, (ta, tb)) in a.tracks.iter().zip(&b.tracks).enumerate() {
        let curves = |t: &croquis_engine::model::clip::ControllerTrack| -> Vec<Option<Curve>> {
            t.translation.iter().chain(&t.scale).cloned().collect()
        };
        for (k, (ca, cb)) in curves(ta).iter().zip(&curves(tb)).enumerate() {
            match (ca, cb) {
                (None, None) => {}
                (Some(ca), Some(cb)) => {
                    assert_eq!(
                        ca.keys().len(),
                        cb.keys().len(),
                        "{label}: c{c} curve {k} keys"
                    );
                    for (ka, kb) in ca.keys().iter().zip(cb.keys()) {
                        check(format!("c{c} curve {k} frame"), ka.frame, kb.frame);
                        check(format!("c{c} curve {k} value"), ka.value, kb.value);
                        check(format!("c{c} curve {k} in"), ka.in_tangent, kb.in_tangent);
                        check(
                            format!("c{c} curve {k} out"),
                            ka.out_tangent,
                            kb.out_tangent,
                        );
                    }
                }
                _ => panic!("{label}: controller {c} curve {k} present on one side only"),
            }
        }
        match (&ta.rotation, &tb.rotation) {
            (None, None) => {}
            (Some(ra), Some(rb)) => {
                assert_eq!(
                    ra.keys().len(),
                    rb.keys().len(),
                    "{label}: c{c} rotation keys"
                );
                for (ka, kb) in ra.keys().iter().zip(rb.keys()) {
                    check(format!("c{c} rotation frame"), ka.frame, kb.frame);
                    let sign = ka.value.dot(kb.value).signum();
                    for (x, y) in ka.value.to_array().iter().zip((kb.value * sign).to_array()) {
                        check(format!("c{c} rotation"), *x, y);
                    }
                }
            }
            _ => panic!("{label}: controller {c} rotation present on one side only"),
        }
    }
    worst
}

/// The largest distance between two clips' joint world positions over
/// `frames`, relative to `diag`.
fn motion_error(
    a: (&ImportedScene, &Clip),
    b: (&ImportedScene, &Clip),
    frames: std::ops::RangeInclusive<i32>,
    diag: f32,
) -> f32 {
    let pa = world_positions(&a.0.rig, a.1, frames.clone());
    let pb = world_positions(&b.0.rig, b.1, frames);
    let mut worst = 0.0f32;
    for (fa, fb) in pa.iter().zip(&pb) {
        assert_eq!(fa.len(), fb.len(), "same controllers");
        for (x, y) in fa.iter().zip(fb) {
            worst = worst.max(x.distance(*y) / diag);
        }
    }
    worst
}

/// import(export(clip)) is the clip, key for key, for every clip of every
/// shared file, in its own format and (glTF) in both containers.
#[test]
fn unedited_exports_read_back_key_for_key() {
    let Some(data) = data_dir() else { return };
    let dir = scratch_dir("export-unedited");
    for (file, ..) in EDITS {
        let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
        let formats: &[Format] = if file.ends_with(".bvh") {
            &[Format::Bvh]
        } else {
            &[Format::Glb, Format::Gltf]
        };
        for &format in formats {
            for (i, clip) in scene.clips.iter().enumerate() {
                let name = format!(
                    "{}-{i}",
                    Path::new(file).file_stem().unwrap().to_str().unwrap()
                );
                let back = round_trip(&scene, clip, format, i, &dir, &name);
                assert_eq!(back.rig.names(), scene.rig.names(), "{file}: same rig");
                assert_eq!(
                    back.clips.len(),
                    scene.clips.len(),
                    "{file}: same animations"
                );
                let mut worst = 0.0f32;
                for (a, b) in scene.clips.iter().zip(&back.clips) {
                    worst = worst.max(assert_same_keys(file, a, b, 1e-6));
                }
                eprintln!(
                    "{file} clip {i} as {format:?}: worst key difference {worst:.2e} (relative)"
                );
            }
        }
    }
}

/// A BVH read and written without edits gives the source's numbers.
#[test]
fn unedited_bvh_keeps_the_source_values() {
    let Some(data) = data_dir() else { return };
    for (file, ..) in EDITS.iter().filter(|e| e.0.ends_with(".bvh")) {
        let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
        let bytes = export::encode(&scene, &scene.clips[0], &[], &options(Format::Bvh, 0), "")
            .unwrap()
            .main;
        let back = import::bvh::parse(std::str::from_utf8(&bytes).unwrap(), "t").unwrap();
        let (import::Source::Bvh(a), import::Source::Bvh(b)) = (&scene.source, &back.source) else {
            panic!("BVH sources");
        };
        assert_eq!(
            a.joints, b.joints,
            "{file}: same joints, offsets and channels"
        );
        assert_eq!(a.frames, b.frames, "{file}: same frames");
        assert_eq!(a.frame_time, b.frame_time, "{file}: same frame time");
        assert!(a.values == b.values, "{file}: same values, bit for bit");
    }
}

/// The bytes an accessor reads, through its view.
fn accessor_bytes(doc: &gltf::Document, buffers: &[gltf::buffer::Data], index: usize) -> Vec<u8> {
    let acc = doc.accessors().nth(index).unwrap();
    let view = acc.view().unwrap();
    let stride = view.stride().unwrap_or(acc.size());
    let start = view.offset() + acc.offset();
    let len = (acc.count() - 1) * stride + acc.size();
    buffers[view.buffer().index()][start..start + len].to_vec()
}

/// Accessors of meshes and skins, and of every animation but `skip`.
fn kept_accessors(doc: &gltf::Document, skip: usize) -> Vec<usize> {
    let mut out = Vec::new();
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            out.extend(p.attributes().map(|(_, a)| a.index()));
            out.extend(p.indices().map(|a| a.index()));
        }
    }
    out.extend(
        doc.skins()
            .filter_map(|s| s.inverse_bind_matrices())
            .map(|a| a.index()),
    );
    for anim in doc.animations().filter(|a| a.index() != skip) {
        for s in anim.samplers() {
            out.extend([s.input().index(), s.output().index()]);
        }
    }
    out
}

fn read_gltf(path: &Path) -> (gltf::Document, Vec<gltf::buffer::Data>, Vec<Vec<u8>>) {
    let (doc, buffers, _) = gltf::import(path).unwrap();
    let images = doc
        .images()
        .map(|im| match im.source() {
            gltf::image::Source::View { view, .. } => buffers[view.buffer().index()]
                [view.offset()..view.offset() + view.length()]
                .to_vec(),
            gltf::image::Source::Uri { uri, .. } => uri.as_bytes().to_vec(),
        })
        .collect();
    (doc, buffers, images)
}

/// After an edit, everything the edit did not touch is still in the file:
/// mesh, skin and other animations' accessor bytes, image bytes, and the
/// JSON of meshes, materials, textures, samplers, skins and cameras.
#[test]
fn edited_gltf_keeps_the_untouched_document() {
    let Some(data) = data_dir() else { return };
    let dir = scratch_dir("export-kept");
    for (file, clip, controller, first, last) in EDITS.iter().filter(|e| !e.0.ends_with(".bvh")) {
        let source = data.join(file);
        let scene = import::load(&source, &ImportOptions::default()).unwrap();
        let edited = drawn_edit(&scene.rig, &scene.clips[*clip], controller, *first, *last);
        for format in [Format::Glb, Format::Gltf] {
            let path = dir.join(format!(
                "{}.{}",
                Path::new(file).file_stem().unwrap().to_str().unwrap(),
                format.extension()
            ));
            export::write(&scene, &edited, &[], &options(format, *clip), &path).unwrap();
            let (da, ba, ia) = read_gltf(&source);
            let (db, bb, ib) = read_gltf(&path);
            let kept = kept_accessors(&da, *clip);
            for &acc in &kept {
                assert!(
                    accessor_bytes(&da, &ba, acc) == accessor_bytes(&db, &bb, acc),
                    "{file}: accessor {acc} bytes changed"
                );
            }
            assert_eq!(ia, ib, "{file}: image bytes");
            // Node transforms: the same matrix (a matrix node the edit
            // animates is written as its TRS).
            for (x, y) in da.nodes().zip(db.nodes()) {
                let (mx, my) = (x.transform().matrix(), y.transform().matrix());
                for (a, b) in mx.as_flattened().iter().zip(my.as_flattened()) {
                    assert!(
                        (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                        "{file}: node {} transform",
                        x.index()
                    );
                }
            }
            let (ja, jb) = (
                serde_json::to_value(da.into_json()).unwrap(),
                serde_json::to_value(db.into_json()).unwrap(),
            );
            for key in [
                "meshes",
                "materials",
                "textures",
                "samplers",
                "skins",
                "cameras",
                "asset",
            ] {
                assert_eq!(ja.get(key), jb.get(key), "{file}: `{key}` changed");
            }
            let (na, nb) = (&ja["nodes"], &jb["nodes"]);
            assert_eq!(
                na.as_array().unwrap().len(),
                nb.as_array().unwrap().len(),
                "{file}: nodes"
            );
            for (x, y) in na.as_array().unwrap().iter().zip(nb.as_array().unwrap()) {
                for key in ["name", "mesh", "skin", "camera", "extras", "extensions"] {
                    assert_eq!(x.get(key), y.get(key), "{file}: node `{key}` changed");
                }
            }
            eprintln!(
                "{file} as {format:?}: {} untouched accessors and {} images identical",
                kept.len(),
                ia.len()
            );
        }
    }
}

/// An edited clip read back is the same motion: every controller's world
/// position at every frame within 1e-5 of the rig's diagonal (glTF and
/// BVH, each written in its own format and in the other).
#[test]
fn edited_exports_are_the_same_motion() {
    let Some(data) = data_dir() else { return };
    let dir = scratch_dir("export-edited");
    for (file, clip, controller, first, last) in EDITS {
        let scene = import::load(&data.join(file), &ImportOptions::default()).unwrap();
        let edited = drawn_edit(&scene.rig, &scene.clips[clip], controller, first, last);
        let diag = clip_diagonal(&scene.rig, &edited);
        let (a, b) = edited.frame_range().unwrap();
        let frames = a.floor() as i32..=b.ceil() as i32;
        let stem = Path::new(file).file_stem().unwrap().to_str().unwrap();
        let own = if file.ends_with(".bvh") {
            Format::Bvh
        } else {
            Format::Glb
        };
        let other = if own == Format::Bvh {
            Format::Glb
        } else {
            Format::Bvh
        };
        for format in [own, other] {
            let back = round_trip(
                &scene,
                &edited,
                format,
                clip,
                &dir,
                &format!("{stem}-{format:?}"),
            );
            let read = back.clips.get(clip).unwrap_or(&back.clips[0]);
            let err = motion_error((&scene, &edited), (&back, read), frames.clone(), diag);
            eprintln!(
                "{file} edited, as {format:?}: max joint error {err:.2e} x diagonal over {} frames",
                frames.clone().count()
            );
            // BVH holds no scale and no node above the root: a glTF rig
            // with them moves the same up to f32 decomposition error.
            let tol = if format == own || format == Format::Glb {
                1e-5
            } else {
                1e-4
            };
            assert!(err <= tol, "{file} as {format:?}: {err}");
        }
    }
}

/// SimpleSkin.gltf as JSON, changed by `edit`, written to `dir/name`.
fn changed_simple_skin(
    data: &Path,
    dir: &Path,
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> std::path::PathBuf {
    let text = std::fs::read_to_string(data.join("gltf/SimpleSkin.gltf")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut json);
    let path = dir.join(name);
    std::fs::write(&path, json.to_string()).unwrap();
    path
}

fn load_error(path: &Path) -> String {
    match import::load(path, &ImportOptions::default()) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

/// Malformed or unsupported glTF input is a typed error naming the
/// problem, never a panic; an animation that moves a node above the
/// skeleton refuses edits.
#[test]
fn bad_gltf_input_is_a_typed_error() {
    let Some(data) = data_dir() else { return };
    let dir = scratch_dir("export-bad-input");
    // A node above the skeleton, moved by the animation.
    let path = changed_simple_skin(&data, &dir, "moving-ancestor.gltf", |j| {
        j["nodes"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"name": "holder", "children": [1]}));
        j["scenes"][0]["nodes"] = serde_json::json!([0, 3]);
        j["animations"][0]["channels"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"sampler": 0, "target": {"node": 3, "path": "rotation"}}));
    });
    let scene = import::load(&path, &ImportOptions::default()).unwrap();
    let err = scene.check_editable(0).unwrap_err().to_string();
    assert!(
        err.contains("node 3") && err.contains("not a joint"),
        "{err}"
    );
    // A sparse animation accessor.
    let path = changed_simple_skin(&data, &dir, "sparse.gltf", |j| {
        j["accessors"][6]["sparse"] = serde_json::json!({
            "count": 1,
            "indices": {"bufferView": 4, "componentType": 5125},
            "values": {"bufferView": 4}
        });
    });
    let err = load_error(&path);
    assert!(err.contains("sparse"), "{err}");
    // An accessor past its buffer view.
    let path = changed_simple_skin(&data, &dir, "overrun.gltf", |j| {
        j["accessors"][6]["count"] = serde_json::json!(1_000_000_000u64);
    });
    let err = load_error(&path);
    assert!(err.contains("runs past"), "{err}");
    // Rotations stored as VEC3.
    let path = changed_simple_skin(&data, &dir, "mistyped.gltf", |j| {
        j["accessors"][6]["type"] = serde_json::json!("VEC3");
    });
    let err = load_error(&path);
    assert!(err.contains("cannot read"), "{err}");
    // A missing .bin.
    let path = changed_simple_skin(&data, &dir, "missing-bin.gltf", |j| {
        j["buffers"][0] = serde_json::json!({"uri": "nowhere.bin", "byteLength": 168});
    });
    let err = load_error(&path);
    assert!(
        err.contains("nowhere.bin") && err.contains("missing"),
        "{err}"
    );
    eprintln!("bad glTF input: {err}");
    // %-escapes that are not UTF-8 (the gltf crate's decoder panics on
    // them), from a file and from memory; a file URI from memory.
    let path = changed_simple_skin(&data, &dir, "not-utf8.gltf", |j| {
        j["buffers"][0] = serde_json::json!({"uri": "%FF%FE.bin", "byteLength": 168});
    });
    let err = load_error(&path);
    assert!(err.contains("not UTF-8"), "{err}");
    let bytes = std::fs::read(&path).unwrap();
    let err = import::gltf::from_slice(&bytes, &ImportOptions::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(err.contains("read from memory"), "{err}");
}

/// An export never writes over an existing file, never leaves a partial
/// or temporary file, and a `.gltf` whose `.bin` exists is not written.
#[test]
fn exports_never_overwrite_or_leave_partial_files() {
    let Some(data) = data_dir() else { return };
    let dir = scratch_dir("export-no-clobber");
    let scene = import::load(
        &data.join("gltf/RiggedSimple.glb"),
        &ImportOptions::default(),
    )
    .unwrap();
    let clip = &scene.clips[0];
    let glb = dir.join("out.glb");
    std::fs::write(&glb, b"the user's file").unwrap();
    let err = export::write(&scene, clip, &[], &options(Format::Glb, 0), &glb).unwrap_err();
    assert!(
        matches!(&err, ExportError::Io { source, .. } if source.kind() == std::io::ErrorKind::AlreadyExists),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&glb).unwrap(),
        b"the user's file",
        "untouched"
    );
    let gltf = dir.join("pair.gltf");
    std::fs::write(dir.join("pair.bin"), b"the user's buffer").unwrap();
    let err = export::write(&scene, clip, &[], &options(Format::Gltf, 0), &gltf).unwrap_err();
    assert!(matches!(err, ExportError::Io { .. }), "{err}");
    assert!(!gltf.exists(), "no .gltf without its own .bin");
    assert_eq!(
        std::fs::read(dir.join("pair.bin")).unwrap(),
        b"the user's buffer"
    );
    // An unwritable folder: nothing left behind.
    let missing = dir.join("no-such-folder/out.glb");
    assert!(
        export::write(&scene, clip, &[], &options(Format::Glb, 0), &missing).is_err(),
        "no folder"
    );
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        ["out.glb", "pair.bin"],
        "no temporary or partial file: {names:?}"
    );
    // A second animation beside the original keeps both.
    let path = dir.join("beside.glb");
    let beside = ExportOptions {
        slot: AnimationSlot::New("edited".into()),
        ..options(Format::Glb, 0)
    };
    export::write(&scene, clip, &[], &beside, &path).unwrap();
    let back = import::load(&path, &ImportOptions::default()).unwrap();
    assert_eq!(back.clips.len(), 2, "original and new");
    assert_eq!(back.clips[1].name, "edited", "named");
    let err = export::write(&back, clip, &[], &beside, &dir.join("again.glb")).unwrap_err();
    assert!(err.to_string().contains("already"), "{err}");
}

/// The fuzzer's finds (tests/fuzz/regressions/gltf): each is now a typed
/// error naming its problem, where the `gltf` crate panicked or a value
/// came back as `null`.
#[test]
fn fuzzed_gltf_inputs_are_typed_errors() {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fuzz/regressions/gltf"
    ));
    for (file, want) in [
        ("invalid-channel-path.gltf", "path is invalid"),
        ("empty-accessor.gltf", "no elements"),
        ("missing-position-accessor.gltf", "POSITION accessor 99"),
        ("number-past-f32.gltf", "past the f32 range"),
        ("glb-length-under-header.glb", "GLB header"),
    ] {
        let err = load_error(&dir.join(file));
        assert!(err.contains(want), "{file}: {err}");
    }
}
