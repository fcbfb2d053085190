//! Projection kernel at 10³, 10⁵ and 10⁶ points, 12 cameras.

use criterion::Criterion;
use croquis_benches::{bench_backends, engine};
use croquis_engine::model::camera::Camera;
use croquis_reference::kernels::project::Project;
use croquis_reference::layout::{ProjectItem, ProjectParams};
use croquis_tests::Pcg32;
use glam::{Vec2, Vec3};

fn project(c: &mut Criterion) {
    let engine = engine();
    let cams: Vec<_> = (0..12)
        .map(|i| {
            let a = i as f32 * 0.5;
            let eye = Vec3::new(4.0 * a.cos(), 1.5, 4.0 * a.sin());
            Camera::look_at(eye, Vec3::Y, 0.7, Vec2::new(1280.0, 720.0)).to_gpu()
        })
        .collect();
    let params = ProjectParams {
        camera_count: cams.len() as u32,
        ..Default::default()
    };
    let mut session = engine.session::<Project>(&cams).expect("session");
    let mut group = c.benchmark_group("project");
    group.sample_size(20);
    for n in [1_000usize, 100_000, 1_000_000] {
        let mut rng = Pcg32::new(n as u64);
        let items: Vec<ProjectItem> = (0..n)
            .map(|_| ProjectItem {
                position: [
                    rng.range(-1.0, 1.0),
                    rng.range(0.0, 2.0),
                    rng.range(-1.0, 1.0),
                ],
                camera: rng.next_u32() % 12,
            })
            .collect();
        bench_backends(
            &mut group,
            &mut session,
            &format!("{n}"),
            &params,
            &items,
            n,
            n as u64,
        );
    }
    group.finish();
}

criterion::criterion_group!(group, project);
