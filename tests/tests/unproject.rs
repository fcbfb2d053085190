//! Kernel 1 (per-frame trajectory unprojection) and the trajectory tool:
//! seeded properties, CPU seq / rayon / Vulkan on 10⁶ items, a real clip
//! (CMU 131_01), drawing rhythm, axis locks, spaces and bad input.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::demo;
use croquis_engine::import;
use croquis_engine::model::camera::framing_camera;
use croquis_engine::model::camera::{Camera, CameraTrack, Projection};
use croquis_engine::model::clip::Clip;
use croquis_engine::model::curve::{Curve, Key};
use croquis_engine::model::stroke::{StrokeError, StrokeSample};
use croquis_engine::tools::trajectory::edit as apply_edit;
use croquis_engine::tools::trajectory::{
    AxisLock, EditOptions, EditOutput, EditRequest, EditedAnimation, Space, TrajectoryError,
};
use croquis_engine::Ran;
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_reference::kernels::project::project_point;
use croquis_reference::kernels::unproject::{mul_point, pixel_ray, Unproject};
use croquis_reference::layout::{
    UnprojectFrame, UnprojectItem, UnprojectOut, UnprojectParams, MODE_AXIS_LINE, MODE_AXIS_PLANE,
    MODE_CAMERA_PLANE, UNPROJECT_BAD_FRAME, UNPROJECT_BAD_MODE, UNPROJECT_BEHIND,
};
use croquis_tests::{assert_close, assert_no_validation_messages, data_dir, gpu_engine, Pcg32};
use glam::{Mat4, Quat, Vec2, Vec3, Vec4Swizzles};

const VIEWPORT: Vec2 = Vec2::new(1280.0, 720.0);

fn rand_unit(rng: &mut Pcg32) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v / l;
        }
    }
}

/// Seeded frame rows: perspective and orthographic cameras around the
/// origin, each with a random rigid drawing space (rotation + translation).
fn frames(n: usize, seed: u64) -> Vec<UnprojectFrame> {
    let mut rng = Pcg32::new(seed);
    (0..n)
        .map(|i| {
            let a = rng.range(0.0, std::f32::consts::TAU);
            let eye = Vec3::new(4.0 * a.cos(), rng.range(0.5, 2.5), 4.0 * a.sin());
            let mut cam =
                Camera::look_at(eye, Vec3::new(0.0, 1.0, 0.0), rng.range(0.5, 1.1), VIEWPORT);
            if i % 5 == 4 {
                cam.projection = Projection::Orthographic {
                    height: 3.0,
                    near: 0.01,
                    far: 100.0,
                };
            }
            let space = if i % 3 == 0 {
                Mat4::IDENTITY
            } else {
                Mat4::from_rotation_translation(
                    Quat::from_axis_angle(rand_unit(&mut rng), rng.range(-0.3, 0.3)),
                    Vec3::new(
                        rng.range(-0.3, 0.3),
                        rng.range(-0.3, 0.3),
                        rng.range(-0.3, 0.3),
                    ),
                )
            };
            UnprojectFrame {
                camera: cam.to_gpu(),
                to_space: space,
                from_space: space.inverse(),
            }
        })
        .collect()
}

/// Seeded items whose drawing-space position is in front of its camera and
/// whose plane is far from parallel to the view (so both backends see a
/// well-conditioned hit); `degenerate` of every 100 items are made
/// degenerate on purpose (bad frame, bad mode, behind the camera).
fn items(n: usize, table: &[UnprojectFrame], seed: u64, degenerate: u32) -> Vec<UnprojectItem> {
    let mut rng = Pcg32::new(seed);
    (0..n)
        .map(|_| {
            let frame = rng.next_u32() % table.len() as u32;
            let row = &table[frame as usize];
            let forward = row.camera.forward.xyz();
            let p = Vec3::new(
                rng.range(-1.0, 1.0),
                rng.range(0.0, 2.0),
                rng.range(-1.0, 1.0),
            );
            let pixel = Vec2::new(rng.range(0.0, VIEWPORT.x), rng.range(0.0, VIEWPORT.y));
            let mode = rng.next_u32() % 3;
            // The axis is chosen in drawing space, well away from parallel
            // to this pixel's ray (plane) or to the view (line), then taken
            // to world, where the items carry it.
            let (_, dir) = pixel_ray(&row.camera, pixel);
            let d = dir.normalize();
            let mut axis = rand_unit(&mut rng);
            let f = axis.dot(d);
            if mode == MODE_AXIS_PLANE && f.abs() < 0.5 {
                axis = (axis + d * if f >= 0.0 { 0.9 } else { -0.9 }).normalize();
            }
            let f = axis.dot(forward);
            if mode == MODE_AXIS_LINE && f.abs() > 0.8 {
                axis = (axis - forward * f).normalize();
            }
            let axis = row.from_space.transform_vector3(axis);
            let world = row.from_space;
            let parent = Mat4::from_scale_rotation_translation(
                Vec3::splat(rng.range(0.5, 2.0)),
                Quat::from_axis_angle(rand_unit(&mut rng), rng.range(-3.0, 3.0)),
                Vec3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ),
            );
            let mut item = UnprojectItem {
                parent_inv: parent.inverse(),
                // p is given in drawing space; store the world position.
                position: mul_point(&world, p).to_array(),
                frame,
                axis: axis.to_array(),
                mode,
                pixel: pixel.to_array(),
                pad: [0; 2],
            };
            match rng.next_u32() % 100 {
                k if k < degenerate / 3 => item.frame = table.len() as u32 + 5,
                k if k < 2 * degenerate / 3 => item.mode = 9,
                k if k < degenerate => {
                    // Far behind the eye, camera-facing plane: hit behind.
                    let eye = row.camera.inv_view_proj * glam::Vec4::new(0.0, 0.0, 0.0, 1.0);
                    let behind = eye.xyz() / eye.w - forward * 50.0;
                    item.position = mul_point(&world, behind).to_array();
                    item.mode = MODE_CAMERA_PLANE;
                }
                _ => {}
            }
            item
        })
        .collect()
}

fn flat(out: &[UnprojectOut]) -> (Vec<f32>, Vec<u32>) {
    (
        out.iter()
            .flat_map(|o| o.world.into_iter().chain(o.local).chain([o.t]))
            .collect(),
        out.iter().map(|o| o.flags).collect(),
    )
}

#[test]
fn new_positions_lie_on_their_ray_and_plane_and_project_onto_the_stroke() {
    let table = frames(48, 11);
    let it = items(20_000, &table, 12, 0);
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut out = vec![UnprojectOut::default(); it.len()];
    CpuRunner::Seq
        .run::<Unproject>(&params, &table, &it, &mut out)
        .unwrap();
    let (mut worst_ray, mut worst_plane, mut worst_px) = (0.0f32, 0.0f32, 0.0f32);
    let (mut checked, mut reprojected) = (0, 0);
    for (item, o) in it.iter().zip(&out) {
        assert!(
            o.world.iter().chain(&o.local).all(|v| v.is_finite()),
            "never NaN: {o:?}"
        );
        if o.flags != 0 {
            continue;
        }
        checked += 1;
        let row = &table[item.frame as usize];
        let p = mul_point(&row.to_space, Vec3::from(item.position));
        let h = mul_point(&row.to_space, Vec3::from(o.world));
        let scale = p.length().max(h.length()).max(1.0);
        let (origin, dir) = pixel_ray(&row.camera, Vec2::from(item.pixel));
        let axis = Vec3::from(item.axis);
        match item.mode {
            MODE_AXIS_LINE => {
                // On the line through the old position.
                let a = (row.to_space.transform_vector3(axis)).normalize();
                let off = (h - p) - a * (h - p).dot(a);
                worst_plane = worst_plane.max(off.length() / scale);
            }
            mode => {
                let n = if mode == MODE_CAMERA_PLANE {
                    row.camera.forward.xyz()
                } else {
                    row.from_space.transpose().transform_vector3(axis)
                }
                .normalize();
                let on_ray = (h - origin).cross(dir.normalize()).length();
                worst_ray = worst_ray.max(on_ray / scale);
                worst_plane = worst_plane.max(n.dot(h - p).abs() / scale);
                let s = project_point(&row.camera, h);
                assert_eq!(s.flags, 0, "a hit in front of the camera projects");
                // Pixel accuracy is bounded by f32 positions (≈4e-7 m at 4 m
                // from the origin): 0.03 px for a hit 1 cm from the eye. The
                // 0.01 px property is stated for hits ≥ 10 cm in front.
                let w = croquis_reference::kernels::project::to_clip(&row.camera, h).w;
                if row.camera.eye.w == 0.0 || w >= 0.1 {
                    let e = Vec2::from(s.pixel).distance(Vec2::from(item.pixel));
                    worst_px = worst_px.max(e);
                    reprojected += 1;
                }
            }
        }
        // Parent-local is the same point.
        let back = Vec3::from(o.local);
        let again = mul_point(&item.parent_inv.inverse(), back);
        assert!(
            again.distance(Vec3::from(o.world)) <= 1e-4 * scale,
            "local ↔ world"
        );
    }
    eprintln!(
        "unproject properties over {checked} cases: on ray {worst_ray:e}, on plane/line {worst_plane:e} (relative), reprojection {worst_px:e} px ({reprojected} hits ≥ 0.1 m in front)"
    );
    assert!(
        reprojected >= 10_000,
        "only {reprojected} reprojection cases"
    );
    assert!(checked >= 10_000, "only {checked} non-degenerate cases");
    assert!(worst_ray <= 1e-5, "off its ray by {worst_ray:e} (relative)");
    assert!(
        worst_plane <= 1e-5,
        "off its plane by {worst_plane:e} (relative)"
    );
    assert!(
        worst_px <= 0.01,
        "reprojects {worst_px} px off the stroke point"
    );
}

#[test]
fn degenerate_items_are_flagged_not_nan() {
    let table = frames(8, 5);
    let it = items(3_000, &table, 6, 30);
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut out = vec![UnprojectOut::default(); it.len()];
    CpuRunner::Seq
        .run::<Unproject>(&params, &table, &it, &mut out)
        .unwrap();
    let count = |f: u32| out.iter().filter(|o| o.flags & f != 0).count();
    let (bad, mode, behind) = (
        count(UNPROJECT_BAD_FRAME),
        count(UNPROJECT_BAD_MODE),
        count(UNPROJECT_BEHIND),
    );
    eprintln!("flagged: bad frame {bad}, bad mode {mode}, behind {behind}");
    assert!(
        bad > 100 && mode > 100 && behind > 100,
        "each degenerate kind occurs and is flagged"
    );
    for (i, o) in it.iter().zip(&out) {
        if o.flags != 0 {
            assert_eq!(o.world, i.position, "flagged items keep the old position");
        }
        assert!(
            o.world.iter().chain(&o.local).all(|v| v.is_finite()),
            "finite"
        );
    }
}

#[test]
fn rayon_equals_sequential_bit_for_bit() {
    let table = frames(64, 21);
    let it = items(200_000, &table, 22, 3);
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut a = vec![UnprojectOut::default(); it.len()];
    let mut b = a.clone();
    CpuRunner::Seq
        .run::<Unproject>(&params, &table, &it, &mut a)
        .unwrap();
    CpuRunner::Rayon
        .run::<Unproject>(&params, &table, &it, &mut b)
        .unwrap();
    assert!(
        a == b,
        "the rayon driver must reproduce the sequential one exactly"
    );
}

#[test]
fn vulkan_matches_cpu_on_a_million_items() {
    let Some(engine) = gpu_engine() else { return };
    let table = frames(64, 31);
    let it = items(1_000_000, &table, 32, 3);
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut session = engine.session::<Unproject>(&table).unwrap();
    let mut seq = vec![UnprojectOut::default(); it.len()];
    let mut par = seq.clone();
    let mut gpu = seq.clone();
    session.run_on(Ran::CpuSeq, &params, &it, &mut seq).unwrap();
    session.run_on(Ran::Cpu, &params, &it, &mut par).unwrap();
    let report = session.run_on(Ran::Vulkan, &params, &it, &mut gpu).unwrap();
    let (s, sf) = flat(&seq);
    let (p, pf) = flat(&par);
    let (g, gf) = flat(&gpu);
    assert_eq!(sf, pf, "rayon flags");
    assert_eq!(sf, gf, "vulkan flags");
    assert_close("unproject rayon", &s, &p, 0.0, 0.0);
    let worst = assert_close("unproject vulkan", &s, &g, 1e-5, 1e-5);
    let worst_rel = seq
        .iter()
        .zip(&gpu)
        .map(|(a, b)| <Unproject as croquis_reference::kernel::Kernel>::difference(a, b))
        .fold(0.0f32, f32::max);
    eprintln!(
        "unproject: max |cpu - vulkan| = {worst:e}, max relative (Kernel::difference) = {worst_rel:e} over {} items, {report:?}",
        it.len()
    );
    assert!(worst_rel <= 1e-5, "relative difference {worst_rel:e}");
    assert_no_validation_messages(&engine);
}

/// The pixel of drawing-space point `x` through `cam`, in f64, and its
/// clip `w` (> 0 in front of the eye).
fn pixel_f64(cam: &croquis_reference::layout::CameraGpu, x: [f64; 3]) -> ([f64; 2], f64) {
    let m = cam.view_proj.to_cols_array();
    let c = |r: usize| (0..3).map(|k| m[k * 4 + r] as f64 * x[k]).sum::<f64>() + m[12 + r] as f64;
    let (cx, cy, cw) = (c(0), c(1), c(3));
    let (vw, vh) = (cam.viewport.x as f64, cam.viewport.y as f64);
    ([(cx / cw + 1.0) * 0.5 * vw, (1.0 - cy / cw) * 0.5 * vh], cw)
}

/// The independent derivation of line mode, in f64 and in screen terms:
/// the images of two points of the line give its screen line; the stroke
/// point's orthogonal foot on it is the nearest screen point; the line's
/// point there is found by inverting the perspective division along the
/// screen axis the line spans most. `None` when the line is seen nearly
/// end-on (under 100 px per unit along it, where f32 inputs leave its
/// nearest point uncertain beyond 1e-5)
/// or the foot lies on the part of the image behind the eye.
fn screen_nearest_on_line(
    cam: &croquis_reference::layout::CameraGpu,
    p: [f64; 3],
    d: [f64; 3],
    q: [f64; 2],
) -> Option<[f64; 3]> {
    let at = |s: f64| [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]];
    let (a, wa) = pixel_f64(cam, p);
    let (b, wb) = pixel_f64(cam, at(1e-3));
    if wa <= 0.0 || wb <= 0.0 {
        return None;
    }
    let e = [(b[0] - a[0]) / 1e-3, (b[1] - a[1]) / 1e-3];
    let len2 = e[0] * e[0] + e[1] * e[1];
    if len2 < 100.0 * 100.0 {
        return None;
    }
    let u = ((q[0] - a[0]) * e[0] + (q[1] - a[1]) * e[1]) / len2;
    let foot = [a[0] + u * e[0], a[1] + u * e[1]];
    // pixel_x(s) = (X0 + s·Xd) / (W0 + s·Wd) on the axis the line spans most.
    let m = cam.view_proj.to_cols_array();
    let axis = if e[0].abs() >= e[1].abs() { 0 } else { 1 };
    let (vw, vh) = (cam.viewport.x as f64, cam.viewport.y as f64);
    let clip = |r: usize, x: [f64; 3], w: f64| {
        (0..3).map(|k| m[k * 4 + r] as f64 * x[k]).sum::<f64>() + w * m[12 + r] as f64
    };
    let (x0, xd, w0, wd) = if axis == 0 {
        let f = |x, w| 0.5 * vw * (clip(0, x, w) + clip(3, x, w));
        (f(p, 1.0), f(d, 0.0), clip(3, p, 1.0), clip(3, d, 0.0))
    } else {
        let f = |x, w| 0.5 * vh * (clip(3, x, w) - clip(1, x, w));
        (f(p, 1.0), f(d, 0.0), clip(3, p, 1.0), clip(3, d, 0.0))
    };
    let s = (foot[axis] * w0 - x0) / (xd - foot[axis] * wd);
    let hit = at(s);
    (s.is_finite() && pixel_f64(cam, hit).1 > 0.0).then_some(hit)
}

/// Lock-axis line mode (two locked axes) means the point of the line whose
/// screen position is nearest the stroke point, in perspective too: the
/// CPU kernel, the shader and a numerical minimisation of that distance
/// agree within 1e-5 relative on ≥ 10⁴ perspective cases.
#[test]
fn line_mode_is_the_screen_nearest_point_of_the_line() {
    let table = frames(64, 77);
    let mut it = items(30_000, &table, 78, 0);
    for item in &mut it {
        item.mode = MODE_AXIS_LINE;
    }
    it.retain(|item| table[item.frame as usize].camera.eye.w != 0.0);
    let params = UnprojectParams {
        frame_count: table.len() as u32,
        pad: [0; 3],
    };
    let mut cpu = vec![UnprojectOut::default(); it.len()];
    CpuRunner::Seq
        .run::<Unproject>(&params, &table, &it, &mut cpu)
        .unwrap();
    let (mut compared, mut worst, mut worst_px) = (0usize, 0.0f64, 0.0f64);
    for (item, o) in it.iter().zip(&cpu) {
        let row = &table[item.frame as usize];
        let p = mul_point(&row.to_space, Vec3::from(item.position));
        let d = row.to_space.transform_vector3(Vec3::from(item.axis));
        let f = |v: Vec3| [v.x as f64, v.y as f64, v.z as f64];
        let q = [item.pixel[0] as f64, item.pixel[1] as f64];
        let Some(want) = screen_nearest_on_line(&row.camera, f(p), f(d), q) else {
            continue;
        };
        if o.flags != 0 {
            continue;
        }
        let got = f(mul_point(&row.to_space, Vec3::from(o.world)));
        let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let err = (0..3).map(|k| (got[k] - want[k]).abs()).fold(0.0, f64::max) / scale;
        let (gp, _) = pixel_f64(&row.camera, got);
        let (wp, _) = pixel_f64(&row.camera, want);
        worst_px = worst_px.max(((gp[0] - wp[0]).powi(2) + (gp[1] - wp[1]).powi(2)).sqrt());
        worst = worst.max(err);
        compared += 1;
    }
    eprintln!(
        "line mode: {compared} perspective cases against the f64 derivation: max relative {worst:e}, max {worst_px:e} px"
    );
    assert!(compared >= 10_000, "only {compared} cases compared");
    assert!(
        worst <= 1e-5,
        "CPU line mode off the screen-nearest point by {worst:e}"
    );
    let Some(engine) = gpu_engine() else { return };
    let mut session = engine.session::<Unproject>(&table).unwrap();
    let mut gpu = vec![UnprojectOut::default(); it.len()];
    session.run_on(Ran::Vulkan, &params, &it, &mut gpu).unwrap();
    let worst_gpu = cpu
        .iter()
        .zip(&gpu)
        .map(|(a, b)| <Unproject as croquis_reference::kernel::Kernel>::difference(a, b))
        .fold(0.0f32, f32::max);
    eprintln!(
        "line mode: max relative CPU vs Vulkan {worst_gpu:e} over {} items",
        it.len()
    );
    assert!(
        worst_gpu <= 1e-5,
        "Vulkan line mode differs by {worst_gpu:e}"
    );
    assert_no_validation_messages(&engine);
}

// ------------------------------------------------------------ the tool

fn sample(p: Vec2, t: f32) -> StrokeSample {
    StrokeSample {
        x: p.x,
        y: p.y,
        t,
        frame: None,
    }
}

fn request(
    controller: &str,
    first: i32,
    last: i32,
    stroke: Vec<StrokeSample>,
    camera: CameraTrack,
) -> EditRequest {
    EditRequest {
        controllers: vec![controller.into()],
        first_frame: first,
        last_frame: last,
        current_frame: first,
        stroke,
        camera,
        space: Space::Global,
        options: EditOptions::default(),
    }
}

/// Distance from `p` to the polyline `line`.
fn to_polyline(p: Vec2, line: &[Vec2]) -> f32 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let s = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
            p.distance(a + ab * s)
        })
        .fold(f32::INFINITY, f32::min)
}

#[test]
fn camera_space_new_trail_projects_onto_the_stroke() {
    let (rig, clip) = demo::character();
    // A dolly-and-pan camera over the whole walk.
    let track = CameraTrack {
        first_frame: 0,
        cameras: (0..=48)
            .map(|f| {
                let a = f as f32 * 0.02;
                Camera::look_at(
                    Vec3::new(2.5 * a.sin() + 1.0, 1.3, 3.5 + 0.02 * f as f32),
                    Vec3::new(0.0, 0.9, 0.0),
                    0.7,
                    VIEWPORT,
                )
            })
            .collect(),
    };
    let mut rng = Pcg32::new(77);
    let mut worst = 0.0f32;
    let mut frames_checked = 0;
    for hand in ["HandL", "HandR", "FootL", "Head"] {
        for _ in 0..5 {
            let (first, last) = (
                (rng.next_u32() % 10) as i32,
                30 + (rng.next_u32() % 18) as i32,
            );
            let start = Vec2::new(rng.range(300.0, 900.0), rng.range(200.0, 500.0));
            let bend = rng.range(-200.0, 200.0);
            let stroke: Vec<StrokeSample> = (0..40)
                .map(|i| {
                    let s = i as f32 / 39.0;
                    sample(start + Vec2::new(300.0 * s, bend * s * (1.0 - s)), s)
                })
                .collect();
            let mut req = request(hand, first, last, stroke, track.clone());
            req.space = Space::Camera;
            req.options.rdp_tolerance = 0.0;
            let r = apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req).unwrap();
            let c = &r.controllers[0];
            assert!(c.flags.iter().all(|&f| f == 0), "no degenerate frame");
            assert!(c.new_trail.visible(), "in front of the camera");
            for (k, (p, s)) in c.new_trail.pixels().iter().zip(&c.stroke).enumerate() {
                // The camera-space trail of frame f is seen by the camera at f.
                let f = first + k as i32;
                let direct = track.at(f).world_to_screen(c.targets[k]);
                worst = worst
                    .max(p.distance(*s))
                    .max(Vec2::from(direct.pixel).distance(*s));
                frames_checked += 1;
            }
        }
    }
    eprintln!(
        "camera space: new trail within {worst:e} px of the stroke over {frames_checked} frames"
    );
    assert!(worst <= 0.01, "new trail {worst} px off the stroke");
}

fn curve_error(curves: [&Curve; 3], first: i32, constraints: &[Vec3]) -> f32 {
    constraints
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let f = (first + k as i32) as f32;
            Vec3::new(curves[0].eval(f), curves[1].eval(f), curves[2].eval(f)).distance(*c)
        })
        .fold(0.0, f32::max)
}

#[test]
fn real_clip_cmu_left_wrist_redrawn_40_px_higher() {
    let Some(dir) = data_dir() else { return };
    let scene = import::load(
        &dir.join("bvh/cmu_131_01_start_walk_stop.bvh"),
        &Default::default(),
    )
    .unwrap();
    let (rig, clip) = (&scene.rig, &scene.clips[0]);
    let (first, last) = (200, 260);
    let camera = CameraTrack::fixed(framing_camera(rig, clip, (first, last), VIEWPORT));
    let wrist = "LeftWrist";
    let old = croquis_engine::tools::trajectory::space::controller_trail(
        rig,
        clip,
        &[],
        wrist,
        first,
        last,
        first,
        &camera,
        &Space::Global,
    )
    .unwrap();
    assert!(old.visible(), "the wrist is in view");
    let offset = Vec2::new(0.0, -40.0);
    // Timestamps at the frame times: drawing rhythm gives each frame its own point back.
    let stroke: Vec<StrokeSample> = old
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| sample(*p + offset, k as f32 / clip.frame_rate()))
        .collect();
    let stroke_line: Vec<Vec2> = stroke.iter().map(|s| s.pos()).collect();
    let mut req = request(wrist, first, last, stroke.clone(), camera.clone());
    req.options.rdp_tolerance = 0.0;

    // Uniform timing: every edited frame on the stroke.
    let r = apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &req).unwrap();
    let c = &r.controllers[0];
    let off_stroke = c
        .new_trail
        .pixels()
        .iter()
        .map(|p| to_polyline(*p, &stroke_line))
        .fold(0.0f32, f32::max);
    // Drawing rhythm: every frame back on its own offset point.
    req.options.keep_drawing_rhythm = true;
    let rr = apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &req).unwrap();
    let cr = &rr.controllers[0];
    let off_own = cr
        .new_trail
        .pixels()
        .iter()
        .zip(old.pixels())
        .map(|(p, o)| p.distance(o + offset))
        .fold(0.0f32, f32::max);
    eprintln!(
        "CMU 131_01 {wrist} frames {first}..={last}: uniform timing max {off_stroke:.2e} px off the stroke; rhythm max {off_own:.2e} px off its own offset point"
    );
    assert_eq!(c.new_trail.points.len(), 61, "61 frames");
    assert!(off_stroke <= 0.5, "uniform: {off_stroke} px off the stroke");
    assert!(off_own <= 0.5, "rhythm: {off_own} px off the offset trail");
    assert_eq!(
        rr.controllers[0].keys.interval_keys.len(),
        61,
        "0 %: a key per frame"
    );
    assert!(matches!(r.animation, EditedAnimation::Clip(_)), "new clip");

    // RDP sweep: 100 % keeps the ends, the count never rises.
    let mut counts = Vec::new();
    for p in (0..=100).step_by(5) {
        req.options.rdp_tolerance = p as f32;
        let e = apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &req).unwrap();
        let k = &e.controllers[0].keys;
        counts.push((p, k.interval_keys.len(), k.max_error));
    }
    eprintln!("RDP (tolerance %, keys, max error in file units): {counts:?}");
    assert_eq!(counts[0].1, 61, "0 % = every frame");
    assert_eq!(counts.last().unwrap().1, 2, "100 % = the two ends");
    assert!(
        counts.windows(2).all(|w| w[1].1 <= w[0].1),
        "monotone: {counts:?}"
    );

    // Keep-keys on a clip with sparse keys: first reduce (RDP 10 %), then
    // redraw 40 px further keeping those keys.
    req.options.rdp_tolerance = 10.0;
    let base = match apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &req)
        .unwrap()
        .animation
    {
        EditedAnimation::Clip(c) => c,
        EditedAnimation::Layer(_) => unreachable!("a new clip was asked for"),
    };
    let w = rig.index_of(wrist).unwrap();
    let before: Vec<Vec<Key>> = base.tracks[w]
        .translation
        .iter()
        .map(|c| c.as_ref().unwrap().keys().to_vec())
        .collect();
    let old2 = croquis_engine::tools::trajectory::space::controller_trail(
        rig,
        &base,
        &[],
        wrist,
        first,
        last,
        first,
        &camera,
        &Space::Global,
    )
    .unwrap();
    let stroke2: Vec<StrokeSample> = old2
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| sample(*p + Vec2::new(40.0, 0.0), k as f32 / clip.frame_rate()))
        .collect();
    let mut keep = request(wrist, first, last, stroke2, camera.clone());
    keep.options.keep_existing_keyframes = true;
    keep.options.keep_drawing_rhythm = true;
    let kr = apply_edit(&mut CpuRunner::Rayon, rig, &base, &[], &keep).unwrap();
    let EditedAnimation::Clip(kept) = &kr.animation else {
        unreachable!("new clip")
    };
    let after: Vec<&Curve> = kept.tracks[w]
        .translation
        .iter()
        .map(|c| c.as_ref().unwrap())
        .collect();
    for (b, a) in before.iter().zip(&after) {
        let fb: Vec<f32> = b.iter().map(|k| k.frame).collect();
        let fa: Vec<f32> = a.keys().iter().map(|k| k.frame).collect();
        assert_eq!(
            fb, fa,
            "keep-keys leaves the key frames exactly as they were"
        );
    }
    // Same keys and values, the old tangents instead of the fitted ones.
    let old_tangents: Vec<Curve> = after
        .iter()
        .zip(&before)
        .map(|(a, b)| {
            Curve::new(
                a.keys()
                    .iter()
                    .zip(b)
                    .map(|(ka, kb)| Key {
                        in_tangent: kb.in_tangent,
                        out_tangent: kb.out_tangent,
                        ..*ka
                    })
                    .collect(),
            )
            .unwrap()
        })
        .collect();
    let constraints = &kr.controllers[0].constraints;
    let fitted = curve_error([after[0], after[1], after[2]], first, constraints);
    let unfitted = curve_error(
        [&old_tangents[0], &old_tangents[1], &old_tangents[2]],
        first,
        constraints,
    );
    eprintln!(
        "keep-keys: {} keys kept; max error vs constraints {fitted:.4} (fitted tangents) vs {unfitted:.4} (unedited tangents)",
        before[0].len()
    );
    assert!(
        fitted < unfitted,
        "fitting lowers the error: {fitted} vs {unfitted}"
    );

    // Key addition drives the error under the tolerance.
    keep.options.allow_keyframe_addition = true;
    keep.options.rdp_tolerance = 0.3;
    let added = apply_edit(&mut CpuRunner::Rayon, rig, &base, &[], &keep).unwrap();
    let k = &added.controllers[0].keys;
    eprintln!(
        "key addition at 0.3 %: {} interval keys, max error {:.4} (ε = {:.4})",
        k.interval_keys.len(),
        k.max_error,
        k.tolerance
    );
    assert!(
        k.max_error <= k.tolerance + 1e-4,
        "below tolerance after addition"
    );
    assert!(
        k.interval_keys.len() > kr.controllers[0].keys.interval_keys.len(),
        "keys were added"
    );

    // The additive-layer output gives the same motion.
    req.options.rdp_tolerance = 0.0;
    req.options.output = EditOutput::Layer;
    let lr = apply_edit(&mut CpuRunner::Rayon, rig, clip, &[], &req).unwrap();
    let lay = lr.controllers[0].new_trail.pixels();
    let max = lay
        .iter()
        .zip(cr.new_trail.pixels())
        .map(|(a, b)| a.distance(b))
        .fold(0.0f32, f32::max);
    assert!(max < 0.05, "layer and new clip agree within {max} px");
    assert!(matches!(lr.animation, EditedAnimation::Layer(_)), "layer");
}

#[test]
fn slow_fast_slow_stroke_gives_slow_fast_slow_motion() {
    let (rig, clip) = demo::character();
    let cam = CameraTrack::fixed(demo::camera());
    // A straight stroke whose pen speed is 1 − cos(2πt): slow, fast, slow.
    let stroke: Vec<StrokeSample> = (0..=100)
        .map(|i| {
            let t = i as f32 / 100.0;
            let x = 300.0 + 400.0 * (t - (std::f32::consts::TAU * t).sin() / std::f32::consts::TAU);
            sample(Vec2::new(x, 250.0), t)
        })
        .collect();
    let mut req = request("HandL", 0, 30, stroke, cam);
    req.options.rdp_tolerance = 0.0;
    let spacing = |req: &EditRequest| -> Vec<f32> {
        let r = apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], req).unwrap();
        let px = r.controllers[0].new_trail.pixels();
        px.windows(2).map(|w| w[0].distance(w[1])).collect()
    };
    let uniform = spacing(&req);
    req.options.keep_drawing_rhythm = true;
    let rhythm = spacing(&req);
    let third = |d: &[f32], i: usize| {
        let n = d.len() / 3;
        d[i * n..(i + 1) * n].iter().sum::<f32>() / n as f32
    };
    let fmt = |d: &[f32]| {
        d.iter()
            .map(|x| format!("{x:.1}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    eprintln!("per-frame screen distance, uniform: {}", fmt(&uniform));
    eprintln!("per-frame screen distance, rhythm:  {}", fmt(&rhythm));
    let (a, b, c) = (third(&rhythm, 0), third(&rhythm, 1), third(&rhythm, 2));
    eprintln!("rhythm thirds (mean px/frame): {a:.1} {b:.1} {c:.1}");
    assert!(
        b > 2.5 * a && b > 2.5 * c,
        "fast middle, slow ends: {a} {b} {c}"
    );
    let (ua, ub, uc) = (third(&uniform, 0), third(&uniform, 1), third(&uniform, 2));
    assert!(
        ub < 1.2 * ua && ub < 1.2 * uc,
        "uniform timing stays even: {ua} {ub} {uc}"
    );
    // Slowest at the ends: the first and last steps are the smallest quarter.
    let mut sorted = rhythm.clone();
    sorted.sort_by(f32::total_cmp);
    let q = sorted[sorted.len() / 4];
    assert!(
        rhythm[0] <= q && rhythm[rhythm.len() - 1] <= q,
        "ends are slow"
    );
}

#[test]
fn axis_locks_world_and_local() {
    let (rig, clip) = demo::character();
    let cam = CameraTrack::fixed(demo::camera());
    let stroke: Vec<StrokeSample> = (0..20)
        .map(|i| {
            sample(
                Vec2::new(350.0 + 12.0 * i as f32, 200.0 + 5.0 * i as f32),
                i as f32,
            )
        })
        .collect();
    let hand = rig.index_of("HandL").unwrap();
    let old_world = |f: i32| clip.sample(&rig, f as f32).world_matrices(&rig)[hand];
    let mut req = request("HandL", 5, 25, stroke, cam);
    req.options.rdp_tolerance = 0.0;
    // World Y locked: the height never changes.
    req.options.lock = AxisLock {
        y: true,
        ..Default::default()
    };
    let r = apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req).unwrap();
    for (k, t) in r.controllers[0].targets.iter().enumerate() {
        let o = old_world(5 + k as i32).w_axis.xyz();
        assert!((t.y - o.y).abs() < 1e-5, "world Y kept: {} vs {}", t.y, o.y);
        assert!(t.distance(o) > 1e-3, "it moved in X/Z");
    }
    // Local X and Z locked: motion along the hand's own Y axis only.
    req.options.lock = AxisLock {
        x: true,
        z: true,
        local: true,
        ..Default::default()
    };
    let r = apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req).unwrap();
    for (k, t) in r.controllers[0].targets.iter().enumerate() {
        let m = old_world(5 + k as i32);
        let d = *t - m.w_axis.xyz();
        let y = m.y_axis.xyz().normalize();
        assert!(
            (d - y * d.dot(y)).length() < 1e-5,
            "along local Y only: {d}"
        );
    }
    req.options.lock = AxisLock {
        x: true,
        y: true,
        z: true,
        local: false,
    };
    assert!(
        matches!(
            apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req),
            Err(TrajectoryError::AllAxesLocked)
        ),
        "all locked"
    );
}

#[test]
fn local_and_dynamic_spaces() {
    let (rig, clip) = demo::character();
    let cam = CameraTrack::fixed(demo::camera());
    // Local: the hand's trail relative to the chest, redrawn 30 px right.
    let space = Space::Local {
        relative_to: "Chest".into(),
    };
    let old = croquis_engine::tools::trajectory::space::controller_trail(
        &rig,
        &clip,
        &[],
        "HandL",
        0,
        24,
        0,
        &cam,
        &space,
    )
    .unwrap();
    let stroke: Vec<StrokeSample> = old
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| sample(*p + Vec2::new(30.0, 0.0), k as f32))
        .collect();
    let mut req = request("HandL", 0, 24, stroke, cam.clone());
    req.space = space;
    req.options.rdp_tolerance = 0.0;
    req.options.keep_drawing_rhythm = true;
    let r = apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req).unwrap();
    let worst = r.controllers[0]
        .new_trail
        .pixels()
        .iter()
        .zip(old.pixels())
        .map(|(n, o)| n.distance(o + Vec2::new(30.0, 0.0)))
        .fold(0.0f32, f32::max);
    assert!(
        worst < 0.01,
        "local-space trail follows the stroke within {worst} px"
    );
    req.space = Space::Local {
        relative_to: "HandL".into(),
    };
    assert!(
        matches!(
            apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &req),
            Err(TrajectoryError::ReferenceEdited { .. })
        ),
        "reference edited"
    );

    // Dynamic: a still pose is spread by exactly the offset per frame.
    let mut still = Clip::new("still", 24.0, rig.len()).unwrap();
    still.tracks = clip
        .tracks
        .iter()
        .map(|t| {
            let mut t = t.clone();
            if let Some(r) = &t.rotation {
                t.rotation = Some(
                    croquis_engine::model::clip::RotationTrack::new(vec![
                        r.keys()[0],
                        croquis_engine::model::clip::RotationKey {
                            frame: 48.0,
                            value: r.keys()[0].value,
                        },
                    ])
                    .unwrap(),
                );
            }
            t.translation = t.translation.map(|c| {
                c.map(|c| Curve::linear(&[(0.0, c.eval(0.0)), (48.0, c.eval(0.0))]).unwrap())
            });
            t
        })
        .collect();
    let dynamic = Space::Dynamic {
        offset_px: [6.0, -2.0],
    };
    let tr = croquis_engine::tools::trajectory::space::controller_trail(
        &rig,
        &still,
        &[],
        "HandL",
        0,
        20,
        10,
        &cam,
        &dynamic,
    )
    .unwrap();
    let px = tr.pixels();
    for w in px.windows(2) {
        assert!(
            (w[1] - w[0]).distance(Vec2::new(6.0, -2.0)) < 1e-2,
            "spread by the offset: {}",
            w[1] - w[0]
        );
    }
    assert!(
        px[10].distance(Vec2::from(
            cam.at(0)
                .world_to_screen(
                    still.sample(&rig, 10.0).world_positions(&rig)[rig.index_of("HandL").unwrap()]
                )
                .pixel
        )) < 1e-3,
        "no offset at the reference frame"
    );
    // And a stroke drawn over the dynamic trail is read in that space.
    let stroke: Vec<StrokeSample> = px
        .iter()
        .enumerate()
        .map(|(k, p)| sample(*p + Vec2::new(0.0, -25.0), k as f32))
        .collect();
    let mut req = request("HandL", 0, 20, stroke, cam.clone());
    req.current_frame = 10;
    req.space = dynamic.clone();
    req.options.rdp_tolerance = 0.0;
    req.options.keep_drawing_rhythm = true;
    let r = apply_edit(&mut CpuRunner::Rayon, &rig, &still, &[], &req).unwrap();
    let worst = r.controllers[0]
        .new_trail
        .pixels()
        .iter()
        .zip(&px)
        .map(|(n, o)| n.distance(*o + Vec2::new(0.0, -25.0)))
        .fold(0.0f32, f32::max);
    assert!(
        worst < 0.01,
        "dynamic-space edit follows the stroke within {worst} px"
    );

    // On a moving clip the dynamic trail passes through the ghosts drawn
    // with the same screen-space offset (§6): a trajectory drawn on them.
    let ghosts = croquis_engine::tools::ghost::instances(
        &rig,
        &clip,
        10.0,
        &[0.0, 4.0, 16.0, 20.0],
        croquis_engine::tools::ghost::ScreenSpaceOffset {
            per_frame: Vec2::new(6.0, -2.0),
        },
    );
    let moving = croquis_engine::tools::trajectory::space::controller_trail(
        &rig,
        &clip,
        &[],
        "HandL",
        0,
        20,
        10,
        &cam,
        &dynamic,
    )
    .unwrap()
    .pixels();
    for g in &ghosts {
        let drawn = g.screen(cam.at(0))[rig.index_of("HandL").unwrap()].unwrap();
        let on_trail = moving[g.frame as usize];
        assert!(
            drawn.distance(on_trail) < 1e-2,
            "ghost {}: {drawn} vs {on_trail}",
            g.frame
        );
    }

    // Root-stretched (SketchiMo): the still pose unrolls along the
    // character's heading (the demo root faces +Z), 2 cm per frame.
    let unrolled = Space::DynamicRoot { per_frame: 0.02 };
    let tr = croquis_engine::tools::trajectory::space::controller_trail(
        &rig,
        &still,
        &[],
        "HandL",
        0,
        20,
        10,
        &cam,
        &unrolled,
    )
    .unwrap();
    let hand = still.sample(&rig, 10.0).world_positions(&rig)[rig.index_of("HandL").unwrap()];
    for (k, p) in tr.pixels().iter().enumerate() {
        let want = cam
            .at(0)
            .world_to_screen(hand + Vec3::Z * 0.02 * (k as f32 - 10.0))
            .pixel;
        assert!(
            p.distance(Vec2::from(want)) < 1e-2,
            "frame {k}: {p} vs {want:?}"
        );
    }
    let px = tr.pixels();
    assert!(
        px[0].distance(px[20]) > 20.0,
        "an in-place pose spreads out"
    );
    let stroke: Vec<StrokeSample> = px
        .iter()
        .enumerate()
        .map(|(k, p)| sample(*p + Vec2::new(0.0, -25.0), k as f32))
        .collect();
    let mut req = request("HandL", 0, 20, stroke, cam.clone());
    req.current_frame = 10;
    req.space = unrolled;
    req.options.rdp_tolerance = 0.0;
    req.options.keep_drawing_rhythm = true;
    let r = apply_edit(&mut CpuRunner::Rayon, &rig, &still, &[], &req).unwrap();
    let worst = r.controllers[0]
        .new_trail
        .pixels()
        .iter()
        .zip(&px)
        .map(|(n, o)| n.distance(*o + Vec2::new(0.0, -25.0)))
        .fold(0.0f32, f32::max);
    assert!(
        worst < 0.01,
        "root-stretched edit follows the stroke within {worst} px"
    );
    req.space = Space::DynamicRoot {
        per_frame: f32::NAN,
    };
    assert!(matches!(
        apply_edit(&mut CpuRunner::Rayon, &rig, &still, &[], &req),
        Err(TrajectoryError::InvalidOffset { .. })
    ));
}

#[test]
fn bad_input_is_a_typed_error() {
    let (rig, clip) = demo::character();
    let cam = CameraTrack::fixed(demo::camera());
    let good: Vec<StrokeSample> = (0..10)
        .map(|i| sample(Vec2::new(100.0 + 10.0 * i as f32, 200.0), i as f32))
        .collect();
    let run = |f: &dyn Fn(&mut EditRequest)| {
        let mut r = request("HandL", 4, 20, good.clone(), cam.clone());
        f(&mut r);
        apply_edit(&mut CpuRunner::Rayon, &rig, &clip, &[], &r)
    };
    assert!(run(&|_| {}).is_ok(), "the good request works");
    assert!(
        matches!(
            run(&|r| r.stroke.clear()),
            Err(TrajectoryError::Stroke(StrokeError::Empty))
        ),
        "empty stroke"
    );
    assert!(
        matches!(
            run(&|r| r.stroke.truncate(1)),
            Err(TrajectoryError::Stroke(StrokeError::OneSample))
        ),
        "one sample"
    );
    assert!(
        matches!(
            run(&|r| r.stroke[3].y = f32::NAN),
            Err(TrajectoryError::Stroke(StrokeError::NonFinite { index: 3 }))
        ),
        "NaN sample"
    );
    assert!(
        matches!(
            run(&|r| {
                r.first_frame = 30;
                r.last_frame = 10;
            }),
            Err(TrajectoryError::IntervalReversed {
                first: 30,
                last: 10
            })
        ),
        "f0 > f1"
    );
    assert!(
        matches!(run(&|r| r.controllers = vec!["Tail".into()]), Err(TrajectoryError::UnknownController { name, .. }) if name == "Tail"),
        "unknown controller"
    );
    assert!(
        matches!(
            run(&|r| r.last_frame = 60),
            Err(TrajectoryError::IntervalOutsideClip { last: 60, .. })
        ),
        "interval outside the clip"
    );
    assert!(
        matches!(
            run(&|r| r.first_frame = -3),
            Err(TrajectoryError::IntervalOutsideClip { .. })
        ),
        "before the clip"
    );
    assert!(
        matches!(
            run(&|r| r.options.rdp_tolerance = 150.0),
            Err(TrajectoryError::InvalidTolerance { .. })
        ),
        "tolerance"
    );
    assert!(
        matches!(
            run(&|r| r.options.rdp_tolerance = f32::NAN),
            Err(TrajectoryError::InvalidTolerance { .. })
        ),
        "NaN tolerance"
    );
    assert!(
        matches!(
            run(&|r| r.controllers.clear()),
            Err(TrajectoryError::NoController)
        ),
        "no controller"
    );
    assert!(
        matches!(
            run(&|r| r.controllers = vec!["HandL".into(), "ElbowL".into()]),
            Err(TrajectoryError::NestedControllers { .. })
        ),
        "nested"
    );
    assert!(
        matches!(
            run(&|r| r.controllers = vec!["chest_arms_sep".into()]),
            Err(TrajectoryError::SeparatorNotEditable { .. })
        ),
        "separator"
    );
    assert!(
        matches!(
            run(&|r| r.options.record_trajectory = true),
            Err(TrajectoryError::RecordFrameMissing { index: 0 })
        ),
        "record mode needs frames"
    );
    assert!(
        matches!(
            run(&|r| {
                r.options.keep_drawing_rhythm = true;
                for s in &mut r.stroke {
                    s.t = 0.0;
                }
            }),
            Err(TrajectoryError::StrokeWithoutDuration)
        ),
        "rhythm needs time"
    );
    assert!(
        matches!(
            run(&|r| r.space = Space::Dynamic {
                offset_px: [f32::INFINITY, 0.0]
            }),
            Err(TrajectoryError::InvalidOffset { .. })
        ),
        "offset"
    );
    // Record mode: the interval is the recorded frames.
    let rec = run(&|r| {
        for (i, s) in r.stroke.iter_mut().enumerate() {
            s.frame = Some(10 + 2 * i as i32);
        }
        r.options.record_trajectory = true;
    })
    .unwrap();
    assert_eq!(
        (rec.first_frame, rec.frame_count()),
        (10, 19),
        "frames 10..=28 recorded"
    );
}

#[test]
fn demo_edit_lifts_the_hand() {
    let (rig, clip) = demo::character();
    let request = demo::hand_request(&rig, &clip, &demo::camera()).unwrap();
    let r = apply_edit(&mut CpuRunner::Fast, &rig, &clip, &[], &request).unwrap();
    let hand = &r.controllers[0];
    let (old, new) = (hand.old_trail.pixels(), hand.new_trail.pixels());
    let keys = hand.keys.interval_keys.len();
    assert_eq!(old.len(), 37, "frames 4..=40");
    assert!((2..37).contains(&keys), "RDP reduced the keys: {keys}");
    let lift: Vec<f32> = old.iter().zip(&new).map(|(o, n)| o.y - n.y).collect();
    let off = new
        .iter()
        .zip(&hand.stroke)
        .map(|(n, s)| n.distance(*s))
        .fold(0.0f32, f32::max);
    eprintln!("demo edit: {keys} keys, new trail within {off:.2} px of the stroke");
    assert!(
        lift.iter().all(|&l| l > 30.0),
        "the hand is drawn higher everywhere"
    );
    assert!(off < 5.0, "RDP 5 % stays near the stroke: {off} px");
    assert!(
        matches!(r.animation, EditedAnimation::Clip(_)),
        "a new clip"
    );
}
