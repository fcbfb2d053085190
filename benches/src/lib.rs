//! Shared bench plumbing: one engine for every group, and a helper that
//! benches one kernel batch on CPU seq, rayon and Vulkan side by side.

#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use criterion::{BenchmarkGroup, BenchmarkId, Throughput};
use croquis_engine::{BackendChoice, Engine, EngineOptions, KernelSession, Ran};
use croquis_reference::kernel::Kernel;
use croquis_reference::layout::{FabrikJoint, FabrikLink, FABRIK_ROOT, LINK_EFFECTOR};
use croquis_tests::Pcg32;
use glam::Vec3;
use std::time::{Duration, Instant};

/// The engine for benches: Vulkan when present (no validation layer: it
/// would dominate the timings), else CPU only with a printed note.
pub fn engine() -> Engine {
    let options = EngineOptions {
        backend: BackendChoice::Auto,
        gpu_min_works: Some(0),
        ..Default::default()
    };
    Engine::new(&options).expect("engine opens")
}

/// An engine on `backend` alone (every batch there, however small), or
/// `None` when it is Vulkan and no device opens.
pub fn engine_on(backend: BackendChoice) -> Option<Engine> {
    let e = Engine::new(&EngineOptions {
        backend,
        gpu_min_works: Some(0),
        ..Default::default()
    })
    .ok()?;
    (backend != BackendChoice::Vulkan || e.device_info().is_some()).then_some(e)
}

/// Benches `items` on every backend, as `<group>/<backend>/<id>`: `cpu-seq`, `cpu-rayon`,
/// `vulkan` (end to end: upload, dispatch, readback) and `vulkan-kernel`
/// (device timestamps only, via `iter_custom`).
pub fn bench_backends<K: Kernel>(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    session: &mut KernelSession<K>,
    id: &str,
    params: &K::Params,
    items: &[K::Item],
    out_len: usize,
    elements: u64,
) {
    group.throughput(Throughput::Elements(elements));
    let mut out = vec![bytemuck::Zeroable::zeroed(); out_len];
    let mut runs = vec![(Ran::CpuSeq, "cpu-seq"), (Ran::CpuRayon, "cpu-rayon")];
    if session.has_gpu() {
        runs.push((Ran::Vulkan, "vulkan"));
    }
    for (ran, name) in runs {
        group.bench_function(BenchmarkId::new(name, id), |b| {
            b.iter(|| session.run_on(ran, params, items, &mut out).expect("run"))
        });
    }
    vulkan_kernel(group, session, "vulkan-kernel", id, params, items, &mut out);
}

/// Benches the device's kernel time alone (timestamps, via `iter_custom`)
/// as `<group>/<name>/<id>`, when the session has a device.
pub fn vulkan_kernel<K: Kernel>(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    session: &mut KernelSession<K>,
    name: &str,
    id: &str,
    params: &K::Params,
    items: &[K::Item],
    out: &mut [K::Out],
) {
    if !session.has_gpu() {
        return;
    }
    group.bench_function(BenchmarkId::new(name, id), |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let start = Instant::now();
                let r = session
                    .run_on(Ran::Vulkan, params, items, out)
                    .expect("run");
                total += r
                    .gpu
                    .and_then(|g| g.kernel_ns)
                    .map_or(start.elapsed(), Duration::from_nanos);
            }
            total
        })
    });
}

/// The FABRIK benches' batch: `chains` plain chains of `j` joints (random
/// bones of length 0.5–1 going up), each with a reachable target inside
/// half its reach (never the straight shortcut). Seeded by the sizes.
pub fn fabrik_chains(chains: usize, j: usize) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
    let links = (0..j)
        .map(|i| {
            FabrikLink::new(
                if i == 0 { FABRIK_ROOT } else { i as u32 - 1 },
                if i == j - 1 { LINK_EFFECTOR } else { 0 },
            )
        })
        .collect();
    let mut rng = Pcg32::new((chains * 31 + j) as u64);
    let mut items = Vec::with_capacity(chains * j);
    for _ in 0..chains {
        let mut p = Vec3::ZERO;
        let mut pts = Vec::with_capacity(j);
        let mut reach = 0.0;
        for i in 0..j {
            if i > 0 {
                let d = Vec3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(0.2, 1.0),
                    rng.range(-1.0, 1.0),
                );
                let l = rng.range(0.5, 1.0);
                p += d.normalize() * l;
                reach += l;
            }
            pts.push(p);
        }
        // Inside half the reach: reachable, never the straight shortcut.
        let t = Vec3::new(
            rng.range(-0.3, 0.3),
            rng.range(0.1, 0.4),
            rng.range(-0.3, 0.3),
        ) * reach;
        items.extend(pts.iter().map(|q| FabrikJoint {
            position: q.to_array(),
            target: t.to_array(),
        }));
    }
    (links, items)
}
