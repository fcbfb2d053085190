//! Kernel 1 (per-frame trajectory unprojection) at 10³, 10⁵ and 10⁶
//! frame × controller items, 64 frames (cameras + drawing spaces).

use criterion::Criterion;
use croquis_benches::{bench_backends, engine};
use croquis_engine::model::camera::Camera;
use croquis_reference::kernels::unproject::Unproject;
use croquis_reference::layout::{UnprojectFrame, UnprojectItem, UnprojectParams};
use croquis_tests::Pcg32;
use glam::{Mat4, Vec2, Vec3};

fn unproject(c: &mut Criterion) {
    let engine = engine();
    let frames: Vec<UnprojectFrame> = (0..64)
        .map(|i| {
            let a = i as f32 * 0.1;
            let eye = Vec3::new(4.0 * a.cos(), 1.5, 4.0 * a.sin());
            let space = Mat4::from_translation(Vec3::new(0.01 * i as f32, 0.0, 0.0));
            UnprojectFrame {
                camera: Camera::look_at(eye, Vec3::Y, 0.7, Vec2::new(1280.0, 720.0)).to_gpu(),
                to_space: space,
                from_space: space.inverse(),
            }
        })
        .collect();
    let params = UnprojectParams {
        frame_count: frames.len() as u32,
        pad: [0; 3],
    };
    let mut session = engine.session::<Unproject>(&frames).expect("session");
    let mut group = c.benchmark_group("unproject");
    group.sample_size(20);
    for n in [1_000usize, 100_000, 1_000_000] {
        let mut rng = Pcg32::new(n as u64);
        let items: Vec<UnprojectItem> = (0..n)
            .map(|i| UnprojectItem {
                parent_inv: Mat4::from_translation(Vec3::new(0.0, -1.0, 0.0)),
                position: [
                    rng.range(-1.0, 1.0),
                    rng.range(0.0, 2.0),
                    rng.range(-1.0, 1.0),
                ],
                frame: (i % 64) as u32,
                axis: [0.0, 1.0, 0.0],
                mode: rng.next_u32() % 2,
                pixel: [rng.range(0.0, 1280.0), rng.range(0.0, 720.0)],
                pad: [0; 2],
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

criterion::criterion_group!(group, unproject);
