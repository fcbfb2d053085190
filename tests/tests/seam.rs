//! The seam validates every batch once, before any backend runs: a batch
//! whose counts disagree with its table gets the same typed error from
//! every CPU runner, from the engine's runner on the device, and from an
//! explicit kernel session, so no backend ever reads past a table.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use bytemuck::Zeroable;
use croquis_engine::{BackendChoice, Engine, EngineOptions, RunError};
use croquis_reference::kernel::{BatchError, CpuRunner, Kernel, Runner};
use croquis_reference::kernels::{fabrik::Fabrik, project::Project, score::Score};
use croquis_reference::kernels::{surface::Surface, unproject::Unproject};
use croquis_reference::layout::*;
use croquis_tests::{assert_no_validation_messages, gpu_engine};

/// Runs one batch on every backend there is; every run must fail with
/// `want`, and no output row may have been written.
fn rejected_everywhere<K: Kernel>(
    gpu: &mut Option<Engine>,
    params: K::Params,
    table: &[K::Table],
    items: &[K::Item],
    out_len: usize,
    want: &BatchError,
) where
    K::Out: PartialEq,
{
    let untouched: Vec<K::Out> = vec![bytemuck::Zeroable::zeroed(); out_len];
    let mut cpu_engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..EngineOptions::default()
    })
    .unwrap();
    let mut results: Vec<(String, Result<(), BatchError>)> = Vec::new();
    let mut outs = Vec::new();
    for runner in [CpuRunner::Seq, CpuRunner::Rayon, CpuRunner::Fast] {
        let mut out = untouched.clone();
        let r = {
            let mut runner = runner;
            runner.run::<K>(&params, table, items, &mut out)
        };
        results.push((format!("{runner:?}"), r.map(|_| ()).map_err(batch)));
        outs.push(out);
    }
    let mut out = untouched.clone();
    let r = cpu_engine.run::<K>(&params, table, items, &mut out);
    results.push(("engine cpu".into(), r.map(|_| ()).map_err(batch)));
    outs.push(out);
    if let Some(engine) = gpu {
        let mut out = untouched.clone();
        let r = engine.run::<K>(&params, table, items, &mut out);
        results.push(("engine vulkan".into(), r.map(|_| ()).map_err(batch)));
        outs.push(out);
        let mut session = engine.session::<K>(table).unwrap();
        let mut out = untouched.clone();
        let r = session.run(&params, items, &mut out);
        results.push((
            "kernel session vulkan".into(),
            r.map(|_| ()).map_err(|e| match e {
                croquis_engine::EngineError::Batch(b) => b,
                other => panic!("not a batch error: {other}"),
            }),
        ));
        outs.push(out);
        assert_no_validation_messages(engine);
    }
    for (who, r) in &results {
        assert_eq!(r.as_ref().err(), Some(want), "{} on {who}", K::NAME);
    }
    assert!(
        outs.iter().all(|o| *o == untouched),
        "{}: a rejected batch writes nothing",
        K::NAME
    );
    eprintln!("{}: `{want}` on {} backends", K::NAME, results.len());
}

fn batch(e: RunError) -> BatchError {
    match e {
        RunError::Batch(b) => b,
        other => panic!("not a batch error: {other}"),
    }
}

#[test]
fn inconsistent_batches_get_the_same_typed_error_on_every_backend() {
    let mut gpu = gpu_engine();
    let count = |kernel, field, params, table| BatchError::TableCount {
        kernel,
        field,
        params,
        table,
    };
    // project: three cameras announced, one given.
    let params = ProjectParams {
        camera_count: 3,
        ..Default::default()
    };
    let items = vec![ProjectItem::default(); 8];
    rejected_everywhere::<Project>(
        &mut gpu,
        params,
        &[CameraGpu::zeroed()],
        &items,
        8,
        &count("project", "camera_count", 3, 1),
    );
    // unproject: frame_count past the frame table.
    let params = UnprojectParams {
        frame_count: 100,
        pad: [0; 3],
    };
    rejected_everywhere::<Unproject>(
        &mut gpu,
        params,
        &[],
        &[UnprojectItem::zeroed(); 4],
        4,
        &count("unproject", "frame_count", 100, 0),
    );
    // surface: patch_count past the patches.
    let params = SurfaceParams::new(5, 4);
    rejected_everywhere::<Surface>(
        &mut gpu,
        params,
        &[SurfacePatch::default(); 2],
        &[SurfaceItem::default(); 3],
        12,
        &count("surface", "patch_count", 5, 2),
    );
    // score: candidate_count past the candidates.
    let params = ScoreParams {
        controllers: 2,
        tile: 1,
        candidate_count: 9,
        ..ScoreParams::zeroed()
    };
    rejected_everywhere::<Score>(
        &mut gpu,
        params,
        &[ScoreCandidate::default(); 1],
        &[ScoreItem::default(); 4],
        2,
        &count("score", "candidate_count", 9, 1),
    );
    // fabrik: links for 2 joints, 4 announced; then more joints than a
    // work item holds.
    let params = FabrikParams {
        joints: 4,
        max_iterations: 4,
        tolerance: 0.0,
        flags: 0,
    };
    rejected_everywhere::<Fabrik>(
        &mut gpu,
        params,
        &[FabrikLink::default(); 2],
        &[FabrikJoint::default(); 8],
        8,
        &count("fabrik", "joints", 4, 2),
    );
    let params = FabrikParams {
        joints: 40,
        ..params
    };
    rejected_everywhere::<Fabrik>(
        &mut gpu,
        params,
        &[FabrikLink::default(); 40],
        &[FabrikJoint::default(); 40],
        40,
        &BatchError::ParamRange {
            kernel: "fabrik",
            field: "joints",
            value: 40,
            max: u64::from(FABRIK_MAX_JOINTS),
        },
    );
    // A negative tolerance would read as converged before the first pass.
    let params = FabrikParams {
        joints: 2,
        tolerance: -1.0,
        ..params
    };
    rejected_everywhere::<Fabrik>(
        &mut gpu,
        params,
        &[FabrikLink::default(); 2],
        &[FabrikJoint::default(); 4],
        4,
        &BatchError::ParamValue {
            kernel: "fabrik",
            field: "tolerance",
            value: -1.0,
            expected: "a finite tolerance >= 0",
        },
    );
    // Targets past FABRIK_MAX_COORD (1e20) or infinite would collapse the
    // chain onto its root, or give NaN positions.
    for value in [1e20, f32::INFINITY] {
        let mut items = [FabrikJoint::default(); 4];
        items[3].target = [value, 0.0, 0.0];
        rejected_everywhere::<Fabrik>(
            &mut gpu,
            FabrikParams {
                tolerance: 1e-4,
                ..params
            },
            &[FabrikLink::default(); 2],
            &items,
            4,
            &BatchError::ItemValue {
                kernel: "fabrik",
                row: 3,
                field: "target",
                value,
                max: croquis_reference::kernels::fabrik::FABRIK_MAX_COORD,
            },
        );
    }
    // Row counts: a ragged input and a short output are caught the same way.
    let params = ProjectParams {
        camera_count: 1,
        ..Default::default()
    };
    rejected_everywhere::<Project>(
        &mut gpu,
        params,
        &[CameraGpu::zeroed()],
        &items,
        7,
        &BatchError::OutputSize {
            kernel: "project",
            expected: 8,
            got: 7,
        },
    );
}
