//! Scoring kernel (kernel 3) at 1, 64 and 4096 candidates × 64 controllers,
//! one candidate per work item (`tile = 1`), so the three sizes are 1, 64
//! and 4096 work items on every backend.

use criterion::Criterion;
use croquis_benches::{bench_backends, engine};
use croquis_engine::model::camera::Camera;
use croquis_reference::kernels::score::Score;
use croquis_reference::layout::{ScoreCandidate, ScoreItem, ScoreParams};
use croquis_tests::Pcg32;
use glam::{Vec2, Vec3};

const CONTROLLERS: usize = 64;

fn score(c: &mut Criterion) {
    let engine = engine();
    let cam = Camera::look_at(
        Vec3::new(0.0, 1.5, 8.0),
        Vec3::new(0.0, 1.0, 0.0),
        0.9,
        Vec2::new(1280.0, 720.0),
    );
    let mut group = c.benchmark_group("score");
    group.sample_size(20);
    for n in [1usize, 64, 4096] {
        let mut rng = Pcg32::new(n as u64);
        let table: Vec<ScoreCandidate> = (0..n)
            .map(|g| ScoreCandidate {
                start: [rng.range(0.0, 1280.0), rng.range(0.0, 720.0)],
                end: [rng.range(0.0, 1280.0), rng.range(0.0, 720.0)],
                offset: [4.0 * (g % 13) as f32, 0.0],
                pad: [0; 2],
            })
            .collect();
        let items: Vec<ScoreItem> = (0..n * CONTROLLERS)
            .map(|i| ScoreItem {
                position: [
                    rng.range(-4.0, 4.0),
                    rng.range(0.0, 2.0),
                    rng.range(-4.0, 2.0),
                ],
                candidate: (i / CONTROLLERS) as u32,
            })
            .collect();
        let params = ScoreParams {
            view_proj: cam.to_gpu().view_proj,
            viewport: [1280.0, 720.0],
            controllers: CONTROLLERS as u32,
            tile: 1,
            candidate_count: n as u32,
            pad: [0; 3],
        };
        let mut session = engine.session::<Score>(&table).expect("session");
        bench_backends(
            &mut group,
            &mut session,
            &format!("{n}x{CONTROLLERS}"),
            &params,
            &items,
            n,
            (n * CONTROLLERS) as u64,
        );
    }
    group.finish();
}

criterion::criterion_group!(group, score);
