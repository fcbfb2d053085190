//! Files stay inside their folder (docs/errors.md): a glTF whose buffer
//! names a file outside its folder (absolute, `../`, `file:`, a symbolic
//! link) is refused with the URI named and nothing written, by the CLI and
//! by the batch; a buffer no view uses is not carried into the output; a
//! symbolic link inside the batch's `--out` is refused, never followed.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const TOKEN: &[u8] = b"CROQUIS-SECRET-TOKEN-42";

fn croquis(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_croquis"))
        .env("CROQUIS_VALIDATION", "1")
        .args(["--backend", "cpu"])
        .args(args)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("croquis-outside-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `CesiumMan.glb` split into a `.gltf` document and its buffer in
/// `skin.bin` next to it (a plain external buffer), as JSON.
fn external_skin(folder: &Path) -> Option<Value> {
    let glb = std::fs::read(croquis_tests::data_dir()?.join("gltf/CesiumMan.glb")).unwrap();
    let chunk = |at: usize| {
        let len = u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
        (&glb[at + 8..at + 8 + len], at + 8 + len)
    };
    let (json, next) = chunk(12);
    let (bin, _) = chunk(next);
    std::fs::write(folder.join("skin.bin"), bin).unwrap();
    let mut doc: Value = serde_json::from_slice(json).unwrap();
    doc["buffers"][0]["uri"] = json!("skin.bin");
    Some(doc)
}

fn write_gltf(folder: &Path, name: &str, doc: &Value) -> PathBuf {
    let path = folder.join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(doc).unwrap()).unwrap();
    path
}

fn trajectory(input: &Path, out: &Path) -> Output {
    croquis(&[
        "trajectory",
        input.to_str().unwrap(),
        "--controller",
        "Skeleton_arm_joint_L__2_",
        "--offset",
        "0,-40",
        "--first",
        "2",
        "--last",
        "20",
        "--out",
        out.to_str().unwrap(),
    ])
}

fn files_in(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| d.count())
}

/// The bad URIs a glTF may hold, each with the words of its refusal.
fn bad_documents(root: &Path, doc: &Value) -> Vec<(&'static str, PathBuf)> {
    let inside = root.join("in");
    let outside = root.join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::copy(inside.join("skin.bin"), outside.join("skin.bin")).unwrap();
    std::os::unix::fs::symlink(outside.join("skin.bin"), inside.join("link.bin")).unwrap();
    let absolute = outside.join("skin.bin").to_str().unwrap().to_owned();
    [
        ("abs.gltf", absolute.clone(), "is an absolute path"),
        ("up.gltf", "../outside/skin.bin".into(), "climbs out"),
        ("file.gltf", format!("file://{absolute}"), "has a scheme"),
        ("link.gltf", "link.bin".into(), "symbolic link"),
    ]
    .into_iter()
    .map(|(name, uri, words)| {
        let mut bad = doc.clone();
        bad["buffers"][0]["uri"] = json!(uri);
        (words, write_gltf(&inside, name, &bad))
    })
    .collect()
}

#[test]
fn the_cli_reads_no_file_outside_the_gltfs_folder() {
    let root = scratch("cli");
    std::fs::create_dir_all(root.join("in")).unwrap();
    let Some(doc) = external_skin(&root.join("in")) else {
        return;
    };
    let good = write_gltf(&root.join("in"), "skin.gltf", &doc);
    let out = trajectory(&good, &root.join("good"));
    assert!(
        out.status.success(),
        "the contained glTF works: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (words, path) in bad_documents(&root, &doc) {
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        for args in [vec!["inspect", path.to_str().unwrap()], vec![]] {
            let out = if args.is_empty() {
                trajectory(&path, &root.join(format!("out-{name}")))
            } else {
                croquis(&args)
            };
            let err = String::from_utf8_lossy(&out.stderr);
            println!("{name}: {}", err.trim());
            assert!(!out.status.success(), "{name} refused");
            assert!(
                err.contains(words) && err.contains("buffer 0"),
                "{name}: {err}"
            );
        }
        assert_eq!(
            files_in(&root.join(format!("out-{name}"))),
            0,
            "{name}: nothing written"
        );
    }
}

#[test]
fn a_buffer_no_view_uses_is_not_carried_into_the_output() {
    let root = scratch("token");
    std::fs::create_dir_all(root.join("in")).unwrap();
    let Some(mut doc) = external_skin(&root.join("in")) else {
        return;
    };
    std::fs::write(root.join("in/token.bin"), TOKEN).unwrap();
    doc["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"uri": "token.bin", "byteLength": TOKEN.len()}));
    let input = write_gltf(&root.join("in"), "token.gltf", &doc);
    let out = trajectory(&input, &root.join("out"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut written = 0;
    for entry in std::fs::read_dir(root.join("out")).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        assert!(
            !bytes.windows(TOKEN.len()).any(|w| w == TOKEN),
            "the unused buffer's bytes stay out"
        );
        written += 1;
    }
    assert!(written > 0, "the edit wrote its output");
}

#[test]
fn the_batch_refuses_outside_files_and_symbolic_links_in_its_output() {
    let root = scratch("batch");
    std::fs::create_dir_all(root.join("in")).unwrap();
    let Some(doc) = external_skin(&root.join("in")) else {
        return;
    };
    let good = write_gltf(&root.join("in"), "skin.gltf", &doc);
    let edit = json!([{"kind": "trajectory", "controllers": ["Skeleton_arm_joint_L__2_"], "first": 2,
                       "last": 20, "offset": [0.0, -40.0]}]);
    let mut jobs = vec![];
    for (i, (_, path)) in bad_documents(&root, &doc).into_iter().enumerate() {
        jobs.push(json!({"id": format!("bad{i}"), "input": path, "edits": edit}));
    }
    jobs.push(json!({"id": "linked", "input": good, "output": "sub/skin.gltf", "edits": edit}));
    let manifest = root.join("jobs.json");
    std::fs::write(
        &manifest,
        serde_json::to_vec(&json!({ "jobs": jobs })).unwrap(),
    )
    .unwrap();
    let out_dir = root.join("out");
    let elsewhere = root.join("elsewhere");
    std::fs::create_dir_all(&out_dir).unwrap();
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out_dir.join("sub")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_croquis"))
        .args(["--backend", "cpu", "batch"])
        .arg(&manifest)
        .arg("--out")
        .arg(&out_dir)
        .args(["--progress", "jsonl"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(!out.status.success(), "failed jobs fail the run");
    let lines: Vec<Value> = stdout
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let error_of = |id: &str| {
        lines
            .iter()
            .find(|l| l["job"] == id)
            .and_then(|l| l["error"].as_str())
            .unwrap_or_default()
            .to_owned()
    };
    for (i, words) in [
        "is an absolute path",
        "climbs out",
        "has a scheme",
        "symbolic link",
    ]
    .iter()
    .enumerate()
    {
        let err = error_of(&format!("bad{i}"));
        assert!(err.contains(words), "bad{i}: {err}");
    }
    assert!(
        error_of("linked").contains("symbolic link"),
        "{}",
        error_of("linked")
    );
    assert_eq!(files_in(&elsewhere), 0, "nothing written through the link");
    let outputs = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_str().unwrap().to_owned())
        .filter(|n| !n.starts_with("croquis-batch") && n != "sub")
        .count();
    assert_eq!(outputs, 0, "no job wrote anything");
}
