//! Kernel 4, action-surface evaluation: 64 and 4096 surfaces × 32 u
//! samples × 240 frames (every frame of a 10 s shot at 24 fps).

use criterion::Criterion;
use croquis_benches::{bench_backends, engine};
use croquis_engine::tools::loa::CubicBez2;
use croquis_engine::tools::surface::patch_from_curves;
use croquis_reference::kernels::surface::Surface;
use croquis_reference::layout::{SurfaceItem, SurfaceParams};
use croquis_tests::Pcg32;
use glam::Vec2;

const U_SAMPLES: u32 = 32;
const FRAMES: u32 = 240;

fn surface(c: &mut Criterion) {
    let engine = engine();
    let mut group = c.benchmark_group("surface");
    group.sample_size(10);
    for surfaces in [64u32, 4096] {
        let mut rng = Pcg32::new(u64::from(surfaces));
        // One patch per surface spanning the whole shot.
        let table: Vec<_> = (0..surfaces)
            .map(|_| {
                let curve = |rng: &mut Pcg32| {
                    let mut p = || Vec2::new(rng.range(0.0, 1280.0), rng.range(0.0, 720.0));
                    CubicBez2::new(p(), p(), p(), p())
                };
                let cols = [0; 4].map(|_| curve(&mut rng));
                patch_from_curves(cols, 0.0, (FRAMES - 1) as f32)
            })
            .collect();
        let items: Vec<SurfaceItem> = (0..surfaces)
            .flat_map(|s| {
                (0..FRAMES).map(move |f| SurfaceItem {
                    patch_index: s,
                    frame: f as f32,
                })
            })
            .collect();
        let params = SurfaceParams::new(surfaces, U_SAMPLES);
        let mut session = engine.session::<Surface>(&table).expect("session");
        let samples = items.len() * U_SAMPLES as usize;
        bench_backends(
            &mut group,
            &mut session,
            &format!("{surfaces}x{U_SAMPLES}x{FRAMES}"),
            &params,
            &items,
            samples,
            samples as u64,
        );
    }
    group.finish();
}

criterion::criterion_group!(group, surface);
