//! A host session's committed edit is the CLI's: `croquis trajectory` on a
//! shared file and a session previewing the same edit (moved pen first),
//! committing and exporting it write the same bytes.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::batch::spec::{read_files, EditSpec, TrajectorySpec};
use croquis_engine::export::{AnimationSlot, ExportOptions, Format};
use croquis_engine::import;
use croquis_engine::session::{Session, TrajectoryEdit};
use croquis_engine::{BackendChoice, Engine, EngineOptions};
use std::path::Path;
use std::process::Command;

fn spec(controller: &str, first: i32, last: i32, dx: f32) -> TrajectorySpec {
    serde_json::from_value(serde_json::json!({
        "controllers": [controller],
        "first": first,
        "last": last,
        "offset": [dx, -15.0],
    }))
    .unwrap()
}

#[test]
fn a_committed_session_edit_writes_the_cli_file_byte_for_byte() {
    let Some(data) = croquis_tests::data_dir() else {
        return;
    };
    for (file, controller, first, last, ext) in [
        (
            "bvh/cmu_131_01_start_walk_stop.bvh",
            "LeftWrist",
            200,
            260,
            "bvh",
        ),
        (
            "gltf/CesiumMan.glb",
            "Skeleton_arm_joint_L__2_",
            2,
            20,
            "glb",
        ),
    ] {
        let input = data.join(file);
        let dir = croquis_tests::scratch_dir(&format!("session-cli-{ext}"));
        let out = Command::new(env!("CARGO_BIN_EXE_croquis"))
            .args(["--backend", "cpu", "trajectory"])
            .arg(&input)
            .args(["--controller", controller, "--offset", "12,-15"])
            .args(["--first", &first.to_string(), "--last", &last.to_string()])
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stem = Path::new(file).file_stem().unwrap().to_str().unwrap();
        let cli = std::fs::read(dir.join(format!("{stem}_trajectory.{ext}"))).unwrap();

        let scene = import::load(&input, &Default::default()).unwrap();
        let engine = Engine::new(&EngineOptions {
            backend: BackendChoice::Cpu,
            ..Default::default()
        })
        .unwrap();
        let mut session = Session::new(engine);
        let ch = session.load_path(&input, 0).unwrap();
        // A pen 30 px off first, then the CLI's stroke.
        for dx in [42.0, 12.0] {
            let spec = spec(controller, first, last, dx);
            let files = read_files(&EditSpec::Trajectory(spec.clone()), Path::new("")).unwrap();
            let (request, follow) = spec.request(&scene.rig, &scene.clips[0], &files).unwrap();
            session
                .preview_trajectory(ch, &TrajectoryEdit { request, follow })
                .unwrap();
        }
        assert_eq!(session.setups(), 1, "{file}");
        session.commit().unwrap();
        let path = dir.join(format!("session.{ext}"));
        let options = ExportOptions {
            format: Format::from_path(&path).unwrap(),
            source_clip: 0,
            slot: AnimationSlot::Replace,
        };
        session.export(ch, &path, &options).unwrap();
        let mine = std::fs::read(&path).unwrap();
        assert!(
            mine == cli,
            "{file}: the session's export differs from `croquis trajectory`'s ({} vs {} bytes)",
            mine.len(),
            cli.len()
        );
        eprintln!("{file}: session commit = CLI output, {} bytes", cli.len());
    }
}
