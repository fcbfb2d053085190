//! Kernel 4 (action surfaces, §4.3) and angle–length interpolation (§4.2):
//! backends agree on ≥ 10⁶ samples, the surface interpolates its keys, equals
//! a direct double Bernstein sum and is C¹ across keys; angle–length
//! reproduces keys, bounds lengths, and shows (and avoids) the figure-15
//! flip; bad input gives typed errors; a scrub stays on the CPU.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::tools::angle_length::{AngleLength, AngleLengthOptions, AngleMode};
use croquis_engine::tools::loa::{CubicBez2, KeyCurve, KeyLoa, LoaError, DEFAULT_ALPHA};
use croquis_engine::tools::surface::{patch_curve, patch_from_curves, ActionSurface};
use croquis_engine::{BackendChoice, Engine, EngineOptions, Ran, Validation};
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_reference::kernels::surface::Surface;
use croquis_reference::layout::{
    SurfaceItem, SurfaceParams, SurfacePatch, SurfacePoint, SURFACE_BAD_FRAME, SURFACE_BAD_PATCH,
};
use croquis_tests::{assert_close, assert_no_validation_messages, gpu_engine, Pcg32};
use glam::{DVec2, Vec2};

/// Samples per line of action in these tests.
const U_SAMPLES: u32 = 32;

fn random_curve(rng: &mut Pcg32, centre: Vec2) -> CubicBez2 {
    let mut p = || centre + Vec2::new(rng.range(-300.0, 300.0), rng.range(-200.0, 200.0));
    CubicBez2::new(p(), p(), p(), p())
}

/// `n` keys at increasing, uneven frames.
fn random_keys(rng: &mut Pcg32, n: usize) -> Vec<KeyLoa> {
    let mut frame = rng.range(-5.0, 5.0).round();
    (0..n)
        .map(|_| {
            let k = KeyLoa {
                frame,
                curve: KeyCurve::Bezier(random_curve(rng, Vec2::new(640.0, 360.0))),
                intermediate: None,
            };
            frame += rng.range(3.0, 30.0).round();
            k
        })
        .collect()
}

fn random_patches(rng: &mut Pcg32, n: usize) -> Vec<SurfacePatch> {
    (0..n)
        .map(|_| {
            let c = [0; 4].map(|_| random_curve(rng, Vec2::new(640.0, 360.0)));
            let f0 = rng.range(0.0, 100.0).round();
            patch_from_curves(c, f0, f0 + rng.range(2.0, 40.0).round())
        })
        .collect()
}

/// Items over every patch: frames spread over (and a little past) the
/// span, plus the exact key frames.
fn items_for(rng: &mut Pcg32, patches: &[SurfacePatch], per_patch: usize) -> Vec<SurfaceItem> {
    let mut items = Vec::with_capacity(patches.len() * per_patch);
    for (i, p) in patches.iter().enumerate() {
        for k in 0..per_patch {
            let frame = match k {
                0 => p.frame0,
                1 => p.frame1,
                _ => rng.range(p.frame0 - 2.0, p.frame1 + 2.0),
            };
            items.push(SurfaceItem {
                patch_index: i as u32,
                frame,
            });
        }
    }
    items
}

fn flat(out: &[SurfacePoint]) -> (Vec<f32>, Vec<u32>) {
    (
        out.iter()
            .flat_map(|s| [s.pixel[0], s.pixel[1], s.u])
            .collect(),
        out.iter().map(|s| s.flags).collect(),
    )
}

/// Σᵢ Σⱼ C(3,i) uⁱ(1−u)³⁻ⁱ C(3,j) tʲ(1−t)³⁻ʲ Pᵢⱼ in f64, written
/// independently of the kernel.
fn double_bernstein(patch: &SurfacePatch, u: f64, t: f64) -> DVec2 {
    let binom = [1.0, 3.0, 3.0, 1.0];
    let b = |i: usize, x: f64| binom[i] * x.powi(i as i32) * (1.0 - x).powi(3 - i as i32);
    let mut s = DVec2::ZERO;
    for i in 0..4 {
        for j in 0..4 {
            let p = DVec2::new(
                f64::from(patch.points[4 * j + i][0]),
                f64::from(patch.points[4 * j + i][1]),
            );
            s += p * (b(i, u) * b(j, t));
        }
    }
    s
}

#[test]
fn rayon_equals_sequential_bit_for_bit() {
    let mut rng = Pcg32::new(11);
    let patches = random_patches(&mut rng, 64);
    let items = items_for(&mut rng, &patches, 200);
    let params = SurfaceParams::new(patches.len() as u32, U_SAMPLES);
    let n = items.len() * U_SAMPLES as usize;
    let mut a = vec![SurfacePoint::default(); n];
    let mut b = a.clone();
    CpuRunner::Seq
        .run::<Surface>(&params, &patches, &items, &mut a)
        .unwrap();
    CpuRunner::Rayon
        .run::<Surface>(&params, &patches, &items, &mut b)
        .unwrap();
    assert!(
        a == b,
        "the rayon driver must reproduce the sequential one exactly"
    );
}

#[test]
fn vulkan_matches_cpu_on_a_million_samples() {
    let Some(engine) = gpu_engine() else { return };
    let mut rng = Pcg32::new(42);
    let patches = random_patches(&mut rng, 128);
    let items = items_for(&mut rng, &patches, 256);
    let params = SurfaceParams::new(patches.len() as u32, U_SAMPLES);
    let n = items.len() * U_SAMPLES as usize;
    assert!(n >= 1_000_000, "{n} samples");
    let mut session = engine.session::<Surface>(&patches).unwrap();
    let mut seq = vec![SurfacePoint::default(); n];
    let mut par = seq.clone();
    let mut gpu = seq.clone();
    session
        .run_on(Ran::CpuSeq, &params, &items, &mut seq)
        .unwrap();
    session.run_on(Ran::Cpu, &params, &items, &mut par).unwrap();
    let report = session
        .run_on(Ran::Vulkan, &params, &items, &mut gpu)
        .unwrap();
    let (s, sf) = flat(&seq);
    let (p, _) = flat(&par);
    let (g, gf) = flat(&gpu);
    assert_eq!(sf, gf, "flags agree");
    assert!(
        sf.iter().all(|&f| f == 0),
        "no flagged sample in a valid batch"
    );
    assert_close("surface seq vs rayon", &s, &p, 0.0, 0.0);
    let worst = assert_close("surface seq vs vulkan", &s, &g, 1e-4, 1e-5);
    let worst_rel = s
        .iter()
        .zip(&g)
        .map(|(a, b)| (a - b).abs() / a.abs().max(b.abs()).max(1.0))
        .fold(0.0f32, f32::max);
    eprintln!(
        "surface: max |cpu - vulkan| = {worst:e} px (relative {worst_rel:e}) over {n} samples, {report:?}"
    );
    // Key-time rows are the key curves on the device too.
    for (w, item) in items.iter().enumerate().filter(|(_, it)| {
        let p = &patches[it.patch_index as usize];
        it.frame == p.frame0 || it.frame == p.frame1
    }) {
        let p = &patches[item.patch_index as usize];
        let key = patch_curve(p, if item.frame == p.frame0 { 0 } else { 3 });
        for k in 0..U_SAMPLES as usize {
            let o = gpu[w * U_SAMPLES as usize + k];
            let d = Vec2::from(o.pixel).distance(key.eval(o.u));
            assert!(
                d <= 1e-6 * key.eval(o.u).length().max(1.0),
                "vulkan key row {w} sample {k}: {d} px off"
            );
        }
    }
    assert_no_validation_messages(&engine);
}

#[test]
fn bad_patch_and_frame_are_flagged_on_every_backend() {
    let mut rng = Pcg32::new(5);
    let patches = random_patches(&mut rng, 3);
    let params = SurfaceParams::new(patches.len() as u32, 4);
    let items = [
        SurfaceItem {
            patch_index: 7,
            frame: 1.0,
        },
        SurfaceItem {
            patch_index: 1,
            frame: f32::NAN,
        },
    ];
    let mut runs = vec![Ran::CpuSeq, Ran::Cpu];
    let engine = gpu_engine();
    if engine.is_some() {
        runs.push(Ran::Vulkan);
    }
    let cpu_engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..Default::default()
    })
    .unwrap();
    let mut session = engine
        .as_ref()
        .unwrap_or(&cpu_engine)
        .session::<Surface>(&patches)
        .unwrap();
    for ran in runs {
        let mut out = vec![SurfacePoint::default(); 8];
        session.run_on(ran, &params, &items, &mut out).unwrap();
        assert!(
            out[..4].iter().all(|o| o.flags == SURFACE_BAD_PATCH),
            "{ran:?}: {out:?}"
        );
        assert!(
            out[4..].iter().all(|o| o.flags == SURFACE_BAD_FRAME),
            "{ran:?}: {out:?}"
        );
        assert!(
            out.iter().all(|o| o.pixel == [0.0; 2]),
            "{ran:?}: flagged samples are (0, 0)"
        );
    }
    if let Some(e) = &engine {
        assert_no_validation_messages(e);
    }
}

#[test]
fn surface_interpolates_its_keys_at_key_times() {
    let mut rng = Pcg32::new(3);
    let mut worst_all = 0.0f32;
    for _ in 0..20 {
        let keys = random_keys(&mut rng, 6);
        let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).unwrap();
        let frames: Vec<f32> = keys.iter().map(|k| k.frame).collect();
        let params = SurfaceParams::new(surface.patches().len() as u32, U_SAMPLES);
        let lines = surface
            .evaluate(&mut CpuRunner::Seq, &frames, U_SAMPLES)
            .unwrap();
        let mut worst = 0.0f32;
        for (line, key) in lines.iter().zip(&keys) {
            assert!(line.key, "frame {} is a key frame", line.frame);
            let KeyCurve::Bezier(c) = key.curve else {
                unreachable!()
            };
            assert_eq!(line.points.len(), U_SAMPLES as usize, "samples");
            for (k, p) in line.points.iter().enumerate() {
                let want = c.eval(params_u(&params, k));
                let d = p.distance(want) / want.length().max(1.0);
                worst = worst.max(d);
            }
        }
        assert!(
            worst <= 1e-6,
            "key curves reproduced: relative error {worst:e}"
        );
        worst_all = worst_all.max(worst);
    }
    eprintln!("surface at key times: relative error {worst_all:e}");
}

fn params_u(params: &SurfaceParams, k: usize) -> f32 {
    croquis_reference::kernels::surface::u_at(params, k as u32)
}

#[test]
fn surface_equals_a_direct_double_bernstein_sum() {
    let mut rng = Pcg32::new(8);
    let patches = random_patches(&mut rng, 50);
    let items = items_for(&mut rng, &patches, 40);
    let params = SurfaceParams::new(patches.len() as u32, U_SAMPLES);
    let mut out = vec![SurfacePoint::default(); items.len() * U_SAMPLES as usize];
    CpuRunner::Seq
        .run::<Surface>(&params, &patches, &items, &mut out)
        .unwrap();
    let mut worst = 0.0f64;
    for (w, item) in items.iter().enumerate() {
        let p = &patches[item.patch_index as usize];
        // t written out from the definition, in f64.
        let t = ((f64::from(item.frame) - f64::from(p.frame0))
            / (f64::from(p.frame1) - f64::from(p.frame0)))
        .clamp(0.0, 1.0);
        for k in 0..U_SAMPLES as usize {
            let u = k as f64 / f64::from(U_SAMPLES - 1);
            let want = double_bernstein(p, u, t);
            let got = Vec2::from(out[w * U_SAMPLES as usize + k].pixel).as_dvec2();
            worst = worst.max((got - want).length() / want.length().max(1.0));
        }
    }
    eprintln!("surface vs double Bernstein sum: relative {worst:e}");
    assert!(worst < 1e-5, "relative difference {worst:e}");
}

/// One-sided second-order derivative of `f` at `x` (`dir` = ±1).
fn one_sided(f: impl Fn(f32) -> Vec2, x: f32, h: f32, dir: f32) -> Vec2 {
    let (a, b, c) = (f(x), f(x - dir * h), f(x - 2.0 * dir * h));
    (a * 3.0 - b * 4.0 + c) / (2.0 * h) * dir
}

/// Largest jump of `∂S/∂frame` across interior keys, relative to its size.
fn worst_join_jump(surface: &ActionSurface) -> f32 {
    let mut worst = 0.0f32;
    let frames = surface.key_frames();
    for &f in &frames[1..frames.len() - 1] {
        for k in 0..=8 {
            let u = k as f32 / 8.0;
            let s = |frame: f32| surface.eval(u, frame).expect("finite");
            let left = one_sided(s, f, 0.05, 1.0);
            let right = one_sided(s, f, 0.05, -1.0);
            worst = worst.max(left.distance(right) / (1.0 + left.length()));
        }
    }
    worst
}

#[test]
fn surface_is_c1_across_keys() {
    let mut rng = Pcg32::new(21);
    let (mut smooth, mut kink) = (0.0f32, f32::INFINITY);
    for _ in 0..10 {
        let keys = random_keys(&mut rng, 6);
        let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).unwrap();
        let jump = worst_join_jump(&surface);
        assert!(
            jump < 5e-3,
            "dS/dframe jumps by {jump:e} (relative) at a join"
        );
        // The same keys with arbitrary drawn intermediate curves: a kink the
        // finite differences must see, or the check above proves nothing.
        let mut drawn = keys.clone();
        for k in &mut drawn {
            let c = Vec2::new(640.0, 360.0);
            k.intermediate = Some([random_curve(&mut rng, c), random_curve(&mut rng, c)]);
        }
        let kinked = worst_join_jump(&ActionSurface::new(&drawn, DEFAULT_ALPHA).unwrap());
        assert!(kinked > 0.05, "arbitrary intermediate curves must break C1");
        smooth = smooth.max(jump);
        kink = kink.min(kinked);
    }
    eprintln!(
        "C1 joins: worst relative jump {smooth:e} (derived), smallest {kink:e} (drawn at random)"
    );
}

fn polyline_keys(rng: &mut Pcg32, keys: usize, points: usize) -> Vec<KeyLoa> {
    let mut frame = 0.0;
    (0..keys)
        .map(|_| {
            let mut p = Vec2::new(rng.range(200.0, 600.0), rng.range(200.0, 500.0));
            let mut angle = rng.range(-3.0, 3.0);
            let pts = (0..points)
                .map(|i| {
                    if i > 0 {
                        angle += rng.range(-0.6, 0.6);
                        p += Vec2::new(angle.cos(), angle.sin()) * rng.range(5.0, 40.0);
                    }
                    p
                })
                .collect();
            let k = KeyLoa {
                frame,
                curve: KeyCurve::Polyline(pts),
                intermediate: None,
            };
            frame += rng.range(2.0, 25.0).round();
            k
        })
        .collect()
}

#[test]
fn angle_length_reproduces_keys_and_bounds_lengths() {
    let mut rng = Pcg32::new(17);
    let mut worst_key = 0.0f32;
    for mode in [AngleMode::Shortest, AngleMode::Relative] {
        for _ in 0..10 {
            let keys = polyline_keys(&mut rng, 5, 13);
            let opts = AngleLengthOptions {
                angles: mode,
                ..Default::default()
            };
            let al = AngleLength::new(&keys, &opts).unwrap();
            assert_eq!(al.segments(), 12, "segments");
            for key in &keys {
                let KeyCurve::Polyline(want) = &key.curve else {
                    unreachable!()
                };
                for (a, b) in al.eval(key.frame).iter().zip(want) {
                    worst_key = worst_key.max(a.distance(*b));
                }
            }
            let key_lengths: Vec<Vec<f32>> = keys
                .iter()
                .map(|k| {
                    let KeyCurve::Polyline(p) = &k.curve else {
                        unreachable!()
                    };
                    p.windows(2).map(|w| w[0].distance(w[1])).collect()
                })
                .collect();
            for s in 0..keys.len() - 1 {
                let (f0, f1) = (keys[s].frame, keys[s + 1].frame);
                for i in 0..=40 {
                    let f = f0 + (f1 - f0) * i as f32 / 40.0;
                    let d = al.decomposition(f);
                    for (seg, &l) in d.lengths.iter().enumerate() {
                        let (a, b) = (key_lengths[s][seg], key_lengths[s + 1][seg]);
                        let slack = 1e-4 * a.max(b);
                        assert!(
                            l >= a.min(b) - slack && l <= a.max(b) + slack,
                            "{mode:?}: segment {seg} at frame {f}: {l} outside [{}, {}]",
                            a.min(b),
                            a.max(b)
                        );
                    }
                }
            }
        }
    }
    eprintln!("angle-length: keys reproduced within {worst_key:e} px");
    assert!(worst_key < 1e-3, "keys reproduced within {worst_key} px");
}

/// An "arm": upper arm, forearm, hand; `turn` rotates the whole arm,
/// `wrist` bends the hand relative to the forearm (degrees).
fn arm(turn: f32, wrist: f32) -> Vec<Vec2> {
    let (a, w) = (turn.to_radians(), (turn + wrist).to_radians());
    let dir = |x: f32| Vec2::new(x.cos(), x.sin());
    let shoulder = Vec2::new(400.0, 300.0);
    let elbow = shoulder + dir(a) * 120.0;
    let wrist_p = elbow + dir(a) * 110.0;
    vec![shoulder, elbow, wrist_p, wrist_p + dir(w) * 50.0]
}

/// Bend (degrees) of the hand relative to the forearm at `frame`.
fn bend(al: &AngleLength, frame: f32) -> f32 {
    let d = al.decomposition(frame);
    croquis_engine::tools::angle_length::wrap_angle(d.angles[2] - d.angles[1]).to_degrees()
}

#[test]
fn figure_15_flip_is_reproduced_and_relative_angles_avoid_it() {
    // The arm turns +150°; the hand, bent +60° then +100°, turns +190°
    // absolutely, which the shortest way is −170°: the wrist twists back.
    let keys = vec![
        KeyLoa {
            frame: 0.0,
            curve: KeyCurve::Polyline(arm(0.0, 60.0)),
            intermediate: None,
        },
        KeyLoa {
            frame: 24.0,
            curve: KeyCurve::Polyline(arm(150.0, 100.0)),
            intermediate: None,
        },
    ];
    let shortest = AngleLength::new(&keys, &AngleLengthOptions::default()).unwrap();
    let relative = AngleLength::new(
        &keys,
        &AngleLengthOptions {
            angles: AngleMode::Relative,
            ..Default::default()
        },
    )
    .unwrap();
    let mid = bend(&shortest, 12.0);
    eprintln!(
        "figure 15: wrist bend at mid-motion {mid}° (shortest), {}° (relative)",
        bend(&relative, 12.0)
    );
    assert!(
        mid < 0.0,
        "shortest-way angles bend the wrist the wrong way mid-motion: {mid}°"
    );
    for f in 0..=24 {
        let b = bend(&relative, f as f32);
        assert!(
            (60.0 - 1e-3..=100.0 + 1e-3).contains(&b),
            "relative angles keep the wrist bent between 60° and 100°: {b}° at frame {f}"
        );
    }
    for al in [&shortest, &relative] {
        for key in &keys {
            let KeyCurve::Polyline(want) = &key.curve else {
                unreachable!()
            };
            for (a, b) in al.eval(key.frame).iter().zip(want) {
                assert!(a.distance(*b) < 1e-3, "key reproduced: {a} vs {b}");
            }
        }
    }
    // And an extra key (the report's workaround) fixes the shortest way.
    let mut with_extra = keys.clone();
    with_extra.insert(
        1,
        KeyLoa {
            frame: 12.0,
            curve: KeyCurve::Polyline(arm(75.0, 80.0)),
            intermediate: None,
        },
    );
    let fixed = AngleLength::new(&with_extra, &AngleLengthOptions::default()).unwrap();
    assert!(
        (0..=24).all(|f| bend(&fixed, f as f32) > 0.0),
        "an intermediate key keeps the wrist bent the right way"
    );
}

#[test]
fn bad_input_gives_typed_errors() {
    let mut rng = Pcg32::new(2);
    let keys = random_keys(&mut rng, 3);
    let opts = AngleLengthOptions::default();
    assert!(
        matches!(
            ActionSurface::new(&keys[..1], DEFAULT_ALPHA),
            Err(LoaError::TooFewKeys { found: 1 })
        ),
        "surface, one key"
    );
    assert!(
        matches!(
            AngleLength::new(&[], &opts),
            Err(LoaError::TooFewKeys { found: 0 })
        ),
        "angle-length, no key"
    );
    let mut same = keys.clone();
    same[2].frame = same[0].frame;
    assert!(
        matches!(
            ActionSurface::new(&same, DEFAULT_ALPHA),
            Err(LoaError::SameFrame {
                first: 0,
                second: 2,
                ..
            })
        ),
        "surface, same frame"
    );
    assert!(
        matches!(
            AngleLength::new(&same, &opts),
            Err(LoaError::SameFrame { .. })
        ),
        "angle-length, same frame"
    );
    let mut counts = polyline_keys(&mut rng, 3, 10);
    if let KeyCurve::Polyline(p) = &mut counts[2].curve {
        p.pop();
    }
    assert!(
        matches!(
            AngleLength::new(&counts, &opts),
            Err(LoaError::SampleCountMismatch {
                key: 2,
                expected: 10,
                found: 9
            })
        ),
        "angle-length, different sample counts"
    );
    let mut nan = keys.clone();
    nan[1].frame = f32::NAN;
    assert!(
        matches!(
            ActionSurface::new(&nan, DEFAULT_ALPHA),
            Err(LoaError::NonFinite { .. })
        ),
        "nan frame"
    );
    let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).unwrap();
    assert!(
        matches!(
            surface.evaluate(&mut CpuRunner::Seq, &[0.0], 1),
            Err(LoaError::TooFewSamples { found: 1, .. })
        ),
        "one u sample"
    );
    let mut point = keys.clone();
    point[0].curve = KeyCurve::Polyline(vec![Vec2::ONE]);
    assert!(
        matches!(
            ActionSurface::new(&point, DEFAULT_ALPHA),
            Err(LoaError::Stroke(_))
        ),
        "a one-point polyline cannot be fitted"
    );
}

#[test]
fn a_scrub_evaluation_stays_on_the_cpu() {
    // Five characters, one table; one frame each: five work items, far
    // under the routing threshold, so no GPU round trip.
    let mut rng = Pcg32::new(99);
    let surfaces: Vec<ActionSurface> = (0..5)
        .map(|_| ActionSurface::new(&random_keys(&mut rng, 4), DEFAULT_ALPHA).unwrap())
        .collect();
    let mut table = Vec::new();
    let mut items = Vec::new();
    for s in &surfaces {
        let frame = s.key_frames()[1] + 1.5;
        items.push(s.item(frame, table.len() as u32));
        table.extend_from_slice(s.patches());
    }
    let require_gpu = std::env::var("CROQUIS_REQUIRE_GPU").as_deref() == Ok("1");
    let engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Auto,
        validation: if require_gpu {
            Validation::Required
        } else {
            Validation::Off
        },
        ..Default::default()
    })
    .unwrap();
    let mut session = engine.session::<Surface>(&table).unwrap();
    assert!(
        session.has_gpu() || !require_gpu,
        "CROQUIS_REQUIRE_GPU=1: the session must have a device"
    );
    let params = SurfaceParams::new(table.len() as u32, U_SAMPLES);
    let mut out = vec![SurfacePoint::default(); items.len() * U_SAMPLES as usize];
    let report = session.run(&params, &items, &mut out).unwrap();
    assert_eq!(report.ran, Ran::Cpu, "a scrub is routed to the CPU");
    assert!(
        report.gpu.is_none(),
        "no device statistics: no GPU round trip"
    );
    for (c, (s, item)) in surfaces.iter().zip(&items).enumerate() {
        for k in 0..U_SAMPLES as usize {
            let o = out[c * U_SAMPLES as usize + k];
            let want = s.eval(o.u, item.frame).unwrap();
            assert_eq!(Vec2::from(o.pixel), want, "character {c} sample {k}");
        }
    }
    assert_no_validation_messages(&engine);
}
