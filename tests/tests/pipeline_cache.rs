//! The on-disk pipeline cache: a run that compiles kernels saves them, the
//! next run finds them, and a corrupt or foreign cache file is ignored and
//! replaced rather than read or trusted.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::layout::{ProjectItem, ProjectParams, ScreenPoint};
use croquis_engine::{BackendChoice, EngineOptions, Runner};
use croquis_reference::kernels::project::Project;
use croquis_tests::{assert_no_validation_messages, gpu_engine_with, scratch_dir};
use std::path::Path;

fn cache_files(dir: &Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(dir)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default()
}

/// Opens a device engine caching in `dir`, runs the projection kernel on
/// it, and returns what the cache held at open.
fn run_once(dir: &Path) -> Option<Vec<String>> {
    let mut engine = gpu_engine_with(EngineOptions {
        backend: BackendChoice::Vulkan,
        pipeline_cache_dir: Some(dir.to_path_buf()),
        ..Default::default()
    })?;
    let loaded = engine.cached_pipelines().to_vec();
    let camera = [croquis_engine::demo::camera().to_gpu()];
    let items = [ProjectItem::default(); 4];
    let mut out = [ScreenPoint::default(); 4];
    engine
        .run::<Project>(
            &ProjectParams {
                camera_count: 1,
                ..Default::default()
            },
            &camera,
            &items,
            &mut out,
        )
        .unwrap();
    assert_no_validation_messages(&engine);
    Some(loaded)
}

#[test]
fn compiled_pipelines_are_found_by_the_next_run() {
    let dir = scratch_dir("pipeline-cache");
    let Some(first) = run_once(&dir) else {
        return;
    };
    assert!(first.is_empty(), "a new folder holds nothing: {first:?}");
    let files = cache_files(&dir);
    assert_eq!(files.len(), 1, "one file per device: {files:?}");
    let bytes = std::fs::read(&files[0]).unwrap();
    assert!(bytes.starts_with(b"CRQPIPE1"), "the Croquis cache format");
    let second = run_once(&dir).unwrap();
    assert_eq!(second, ["project"], "the first run's kernel is known");

    // A corrupt file (a header cut short, garbage after it) is ignored,
    // and replaced by a good one on the next save.
    std::fs::write(&files[0], b"CRQPIPE1\xff\xff\xff\x7fgarbage").unwrap();
    let third = run_once(&dir).unwrap();
    assert!(third.is_empty(), "corrupt cache ignored: {third:?}");
    assert_eq!(
        run_once(&dir).unwrap(),
        ["project"],
        "rewritten after the corrupt one"
    );
    assert!(
        cache_files(&dir).len() == 1,
        "no temporary file left behind"
    );
}
