//! The kernels' unit cases on the CPU reference: FABRIK (reach, straight
//! fallback, every SIMD build bit for bit, hinges, malformed tables), the
//! unprojection's planes, lines and degenerate cases, and scoring's ties,
//! padding and bad rows. An integration test, so that the kernel crate is
//! compiled once (its SIMD kernels are CI's slowest item), not a second
//! time as a test harness.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use croquis_reference::kernel::{BatchError, CpuRunner, Kernel, RunError, Runner};

/// A perspective camera as the kernels read it (the data model's
/// `Camera::to_gpu` builds the real ones).
fn test_camera(
    eye: glam::Vec3,
    target: glam::Vec3,
    fov_y: f32,
    viewport: glam::Vec2,
) -> croquis_reference::layout::CameraGpu {
    use glam::{Mat4, Vec4};
    let view = Mat4::look_at_rh(eye, target, glam::Vec3::Y);
    let view_proj = Mat4::perspective_rh(fov_y, viewport.x / viewport.y, 0.01, 1000.0) * view;
    croquis_reference::layout::CameraGpu {
        view_proj,
        inv_view_proj: view_proj.inverse(),
        eye: eye.extend(1.0),
        forward: (target - eye).normalize().extend(0.0),
        viewport: Vec4::new(viewport.x, viewport.y, 0.0, 0.0),
    }
}

/// A batch on one CPU thread (the reference order), its batch error if any.
fn run_seq<K: Kernel>(
    params: &K::Params,
    table: &[K::Table],
    items: &[K::Item],
    out: &mut [K::Out],
) -> Result<(), BatchError> {
    run::<K>(CpuRunner::Seq, params, table, items, out)
}

/// [`run_seq`] under rayon.
fn run_par<K: Kernel>(
    params: &K::Params,
    table: &[K::Table],
    items: &[K::Item],
    out: &mut [K::Out],
) -> Result<(), BatchError> {
    run::<K>(CpuRunner::Rayon, params, table, items, out)
}

fn run<K: Kernel>(
    mut runner: CpuRunner,
    params: &K::Params,
    table: &[K::Table],
    items: &[K::Item],
    out: &mut [K::Out],
) -> Result<(), BatchError> {
    match runner.run::<K>(params, table, items, out) {
        Ok(_) => Ok(()),
        Err(RunError::Batch(e)) => Err(e),
        Err(e) => panic!("the CPU runner failed: {e}"),
    }
}

mod fabrik {
    use super::run_seq;
    use croquis_reference::kernel::BatchError;
    use croquis_reference::kernels::fabrik::{fabrik_simd, fabrik_simd_in, Fabrik, SimdBuild};
    use croquis_reference::layout::{
        FabrikJoint, FabrikLink, FabrikOut, FabrikParams, FABRIK_BAD_BATCH, FABRIK_ROOT,
        LINK_EFFECTOR,
    };

    fn chain(lengths: &[f32], target: [f32; 3]) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        let mut links = Vec::new();
        let mut items = Vec::new();
        let mut x = 0.0;
        for (i, &l) in std::iter::once(&0.0).chain(lengths).enumerate() {
            x += l;
            links.push(FabrikLink::new(
                if i == 0 { FABRIK_ROOT } else { i as u32 - 1 },
                if i == lengths.len() { LINK_EFFECTOR } else { 0 },
            ));
            items.push(FabrikJoint {
                position: [x, 0.0, 0.0],
                target,
            });
        }
        (links, items)
    }

    fn params(joints: usize) -> FabrikParams {
        FabrikParams {
            joints: joints as u32,
            max_iterations: 64,
            tolerance: 1e-5,
            flags: 0,
        }
    }

    #[test]
    fn a_checked_batch_runs_as_a_checked_run_and_its_output_length_is_checked_again() {
        use croquis_reference::kernel::{Checked, CpuRunner, RunError};
        let (links, items) = chain(&[1.0, 1.0], [1.0, 1.0, 0.0]);
        let p = params(3);
        let batch = Checked::<Fabrik>::new(&p, &links, &items, 3).unwrap();
        assert_eq!(batch.works(), 1);
        let mut want = vec![FabrikOut::default(); 3];
        run_seq::<Fabrik>(&p, &links, &items, &mut want).unwrap();
        for runner in [CpuRunner::Seq, CpuRunner::Rayon, CpuRunner::Fast] {
            let mut out = vec![FabrikOut::default(); 3];
            assert_eq!(runner.run_checked(&batch, &mut out).unwrap(), runner.ran());
            assert!(out == want, "{runner:?}: {out:?} != {want:?}");
            let mut short = vec![FabrikOut::default(); 2];
            assert!(
                matches!(
                    runner.run_checked(&batch, &mut short),
                    Err(RunError::Batch(BatchError::OutputSize { .. }))
                ),
                "{runner:?} ran into a short output"
            );
        }
        let mut wrong = chain(&[1.0, 1.0], [1.0, 1.0, 0.0]).1;
        wrong[1].position[0] = f32::NAN;
        assert!(
            Checked::<Fabrik>::new(&p, &links, &wrong, 3).is_err(),
            "NaN accepted"
        );
    }

    #[test]
    fn two_bones_reach_a_reachable_target() {
        let (links, items) = chain(&[1.0, 1.0], [1.0, 1.0, 0.0]);
        let mut out = vec![FabrikOut::default(); 3];
        run_seq::<Fabrik>(&params(3), &links, &items, &mut out).unwrap();
        let e = out[2].position;
        let err = ((e[0] - 1.0).powi(2) + (e[1] - 1.0).powi(2) + e[2].powi(2)).sqrt();
        assert!(err <= 2e-5, "effector {e:?} misses by {err}");
        assert!(out[0].position == [0.0; 3], "root moved");
        assert!(
            out[0].iterations > 0 && out[0].iterations < 64,
            "{}",
            out[0].iterations
        );
    }

    #[test]
    fn unreachable_lies_straight_and_zero_lengths_stay_finite() {
        let (links, items) = chain(&[1.0, 0.0, 2.0], [0.0, 10.0, 0.0]);
        let mut out = vec![FabrikOut::default(); 4];
        run_seq::<Fabrik>(&params(4), &links, &items, &mut out).unwrap();
        assert_eq!(out[3].iterations, 0, "straight case runs no iteration");
        assert!(out[3].position == [0.0, 3.0, 0.0], "{:?}", out[3].position);
        assert!(out[1].position == out[2].position, "zero-length bone kept");
    }

    #[test]
    fn simd_equals_scalar_bit_for_bit_with_a_short_tail() {
        let mut links = Vec::new();
        let mut items = Vec::new();
        for k in 0..11 {
            let (l, i) = chain(&[1.0, 0.5, 0.25], [0.5, 0.2 * k as f32, 0.3]);
            links = l;
            items.extend(i);
        }
        let p = params(4);
        let mut a = vec![FabrikOut::default(); items.len()];
        let mut b = a.clone();
        run_seq::<Fabrik>(&p, &links, &items, &mut a).unwrap();
        fabrik_simd(&p, &links, &items, &mut b).unwrap();
        assert!(a == b, "SIMD differs from scalar");
        for build in [SimdBuild::Avx512, SimdBuild::Avx2, SimdBuild::Baseline] {
            if build.supported() {
                b.fill(FabrikOut::default());
                fabrik_simd_in(build, &p, &links, &items, &mut b).unwrap();
                assert!(a == b, "{build:?} build differs from scalar");
            }
        }
    }

    /// A block of 64 chains (eight AVX2 register groups) plus a short tail
    /// whose first register group starts on its targets (0 iterations)
    /// while the others iterate: the passes skip that group, and every row
    /// and count still equals the scalar reference's.
    #[test]
    fn simd_skips_a_stopped_register_group_and_still_equals_scalar() {
        let lengths = [1.0, 0.5, 0.25];
        let reach: f32 = lengths.iter().sum();
        let mut links = Vec::new();
        let mut items = Vec::new();
        for k in 0..67 {
            let target = if k < 8 {
                [reach, 0.0, 0.0]
            } else {
                [0.4, 0.1 + 0.02 * k as f32, 0.3]
            };
            let (l, i) = chain(&lengths, target);
            links = l;
            items.extend(i);
        }
        let p = params(4);
        let mut a = vec![FabrikOut::default(); items.len()];
        run_seq::<Fabrik>(&p, &links, &items, &mut a).unwrap();
        let counts: Vec<u32> = a.chunks(4).map(|c| c[0].iterations).collect();
        assert!(counts[..8].iter().all(|&n| n == 0), "{counts:?}");
        assert!(counts[8..].iter().all(|&n| n > 1), "{counts:?}");
        for build in [SimdBuild::Avx512, SimdBuild::Avx2, SimdBuild::Baseline] {
            if build.supported() {
                let mut b = vec![FabrikOut::default(); items.len()];
                fabrik_simd_in(build, &p, &links, &items, &mut b).unwrap();
                assert!(a == b, "{build:?} build differs from scalar");
            }
        }
    }

    /// Hip → knee → ankle along −Y, the knee hinged about +X between 0°
    /// and 150° (positive angles swing the shin from −Y towards −Z).
    fn leg(target: [f32; 3]) -> (Vec<FabrikLink>, Vec<FabrikJoint>) {
        let links = vec![
            FabrikLink::new(FABRIK_ROOT, 0),
            FabrikLink::hinge(0, 3, 0.0, 150f64.to_radians()),
            FabrikLink::new(1, LINK_EFFECTOR),
            FabrikLink::new(FABRIK_ROOT, 0),
        ];
        let row = |p: [f32; 3]| FabrikJoint {
            position: p,
            target,
        };
        let items = vec![
            row([0.0, 0.0, 0.0]),
            row([0.0, -1.0, 0.0]),
            row([0.0, -2.0, 0.0]),
            FabrikJoint {
                position: [0.0, -1.0, 0.0],
                target: [1.0, 0.0, 0.0],
            },
        ];
        (links, items)
    }

    /// Signed knee angle about +X from the thigh's direction to the shin's.
    fn knee_angle(out: &[FabrikOut]) -> f32 {
        let v = |a: usize, b: usize| {
            let (p, q) = (out[a].position, out[b].position);
            [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
        };
        let (t, s) = (v(0, 1), v(1, 2));
        let cross_x = t[1] * s[2] - t[2] * s[1];
        let dot = t[1] * s[1] + t[2] * s[2];
        cross_x.atan2(dot).to_degrees()
    }

    #[test]
    fn a_hinge_bends_one_way_only_and_keeps_its_plane() {
        let p = params(4);
        // Both reachable: behind, the thigh swings forward so that the knee
        // still bends the allowed way.
        for target in [[0.0, -1.2, -0.9], [0.0, -1.2, 0.9]] {
            let (links, items) = leg(target);
            let mut out = vec![FabrikOut::default(); 4];
            run_seq::<Fabrik>(&p, &links, &items, &mut out).unwrap();
            let angle = knee_angle(&out);
            assert!(
                (-0.1..=150.1).contains(&angle),
                "knee at {angle}° for {target:?}"
            );
            assert!(out[2].position[0].abs() < 1e-6, "left the hinge plane");
            let e = out[2].position;
            let miss = ((e[1] - target[1]).powi(2) + (e[2] - target[2]).powi(2)).sqrt();
            assert!(miss < 1e-4, "miss {miss} for {target:?}");
            let mut simd = vec![FabrikOut::default(); 4];
            fabrik_simd(&p, &links, &items, &mut simd).unwrap();
            assert!(out == simd, "SIMD differs from scalar with a limit");
        }
    }

    #[test]
    fn malformed_limits_are_refused_at_the_seam() {
        let (mut links, items) = leg([0.0, -1.0, -1.0]);
        links[1].frame = 2;
        let mut out = vec![FabrikOut::default(); 4];
        let err = run_seq::<Fabrik>(&params(4), &links, &items, &mut out).unwrap_err();
        assert!(
            matches!(err, BatchError::TableRow { row: 1, .. }),
            "{err:?}"
        );
        links[1].frame = 3;
        links[1].limit[0] = 3.0;
        assert!(run_seq::<Fabrik>(&params(4), &links, &items, &mut out).is_err());
    }

    #[test]
    fn malformed_table_is_flagged() {
        let (mut links, items) = chain(&[1.0, 1.0], [1.0, 1.0, 0.0]);
        links[1].parent = 2;
        let mut out = vec![FabrikOut::default(); 3];
        run_seq::<Fabrik>(&params(3), &links, &items, &mut out).unwrap();
        assert!(
            out.iter().all(|o| o.iterations == FABRIK_BAD_BATCH),
            "parent after child"
        );
        let mut simd = vec![FabrikOut::default(); 3];
        fabrik_simd(&params(3), &links, &items, &mut simd).unwrap();
        assert!(out == simd, "both drivers flag the same way");
    }
}

mod unproject {
    use super::test_camera;
    use croquis_reference::kernel::Kernel;
    use croquis_reference::kernels::project::project_point;
    use croquis_reference::kernels::unproject::{unproject, Unproject};
    use croquis_reference::layout::{
        ScreenPoint, UnprojectFrame, UnprojectItem, UnprojectOut, UnprojectParams, MODE_AXIS_LINE,
        MODE_AXIS_PLANE, MODE_CAMERA_PLANE, UNPROJECT_BAD_FRAME, UNPROJECT_BAD_MODE,
        UNPROJECT_BEHIND, UNPROJECT_PARALLEL,
    };
    use glam::{Mat4, Vec2, Vec3};

    fn frame() -> UnprojectFrame {
        let camera = test_camera(
            Vec3::new(0.0, 1.0, 5.0),
            Vec3::new(0.0, 1.0, 0.0),
            0.8,
            Vec2::new(800.0, 600.0),
        );
        UnprojectFrame {
            camera,
            to_space: Mat4::IDENTITY,
            from_space: Mat4::IDENTITY,
        }
    }

    fn item(p: Vec3, pixel: Vec2, mode: u32, axis: Vec3) -> UnprojectItem {
        UnprojectItem {
            parent_inv: Mat4::from_translation(Vec3::new(0.0, -1.0, 0.0)),
            position: p.to_array(),
            frame: 0,
            axis: axis.to_array(),
            mode,
            pixel: pixel.to_array(),
            pad: [0; 2],
        }
    }

    #[test]
    fn camera_plane_hit_projects_to_the_pixel_at_the_old_depth() {
        let f = frame();
        let p = Vec3::new(0.2, 1.3, -0.4);
        let o = unproject(&f, &item(p, Vec2::new(500.0, 200.0), 0, Vec3::ZERO));
        assert_eq!(o.flags, 0, "not degenerate");
        let w = Vec3::from(o.world);
        let s: ScreenPoint = project_point(&f.camera, w);
        assert!(
            Vec2::from(s.pixel).distance(Vec2::new(500.0, 200.0)) < 1e-3,
            "{s:?}"
        );
        assert!((w.z - p.z).abs() < 1e-5, "same depth: {w} vs {p}");
        assert!(
            Vec3::from(o.local).abs_diff_eq(w - Vec3::Y, 1e-6),
            "parent-local"
        );
    }

    #[test]
    fn degenerate_cases_keep_the_old_position_with_a_flag() {
        let f = frame();
        let p = Vec3::new(0.0, 1.0, 0.0);
        let px = Vec2::new(400.0, 300.0);
        // Plane containing the view ray: parallel.
        let o = unproject(&f, &item(p, px, MODE_AXIS_PLANE, Vec3::X));
        assert_eq!(o.flags, UNPROJECT_PARALLEL, "parallel");
        assert_eq!(o.world, p.to_array(), "old position kept");
        // Line along the view direction: no screen motion is possible.
        let o = unproject(&f, &item(p, px, MODE_AXIS_LINE, Vec3::Z));
        assert_eq!(o.flags, UNPROJECT_PARALLEL, "line along the view");
        // A point behind the camera: its camera plane is behind the near plane.
        let behind = Vec3::new(0.0, 1.0, 9.0);
        let o = unproject(&f, &item(behind, px, MODE_CAMERA_PLANE, Vec3::ZERO));
        assert_eq!(o.flags, UNPROJECT_BEHIND, "behind");
        let mut bad = item(p, px, 7, Vec3::ZERO);
        let o = unproject(&f, &bad);
        assert_eq!(o.flags, UNPROJECT_BAD_MODE, "mode");
        bad.mode = 0;
        bad.frame = 3;
        let mut out = [UnprojectOut::default()];
        Unproject::eval(&UnprojectParams::default(), &[f], &[bad], &mut out);
        assert_eq!(out[0].flags, UNPROJECT_BAD_FRAME, "frame");
        assert!(
            out.iter()
                .all(|o| o.world.iter().chain(&o.local).all(|v| v.is_finite())),
            "never NaN"
        );
    }

    #[test]
    fn line_mode_moves_along_the_axis_only() {
        let f = frame();
        let p = Vec3::new(0.1, 1.2, 0.3);
        let o = unproject(
            &f,
            &item(p, Vec2::new(650.0, 100.0), MODE_AXIS_LINE, Vec3::Y),
        );
        assert_eq!(o.flags, 0, "not degenerate");
        let w = Vec3::from(o.world);
        assert!(
            (w.x - p.x).abs() < 1e-6 && (w.z - p.z).abs() < 1e-6,
            "{w} vs {p}"
        );
        assert!(w.y > p.y, "moved up towards the stroke point");
    }
}

mod score {
    use super::test_camera;
    use super::{run_par, run_seq};
    use croquis_reference::kernels::project::project_point;
    use croquis_reference::kernels::score::{best_of, camera_of, Score, EMPTY_OUT};
    use croquis_reference::layout::{
        ScoreCandidate, ScoreItem, ScoreOut, ScoreParams, SCORE_BAD_CANDIDATE, SCORE_SKIP,
    };
    use glam::{Vec2, Vec3};

    fn params() -> ScoreParams {
        let cam = test_camera(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::ZERO,
            0.8,
            Vec2::new(800.0, 600.0),
        );
        ScoreParams {
            view_proj: cam.view_proj,
            viewport: [800.0, 600.0],
            controllers: 3,
            tile: 2,
            candidate_count: 2,
            pad: [0; 3],
        }
    }

    fn row(x: f32, y: f32, c: u32) -> ScoreItem {
        ScoreItem {
            position: [x, y, 0.0],
            candidate: c,
        }
    }

    #[test]
    fn nearest_ends_sum_and_ties_go_to_the_lower_index() {
        let p = params();
        let cam = camera_of(&p);
        let left = project_point(&cam, Vec3::new(-1.0, 0.0, 0.0)).pixel;
        let right = project_point(&cam, Vec3::new(1.0, 0.0, 0.0)).pixel;
        // Both candidates hold the same controllers: a tie, won by 0.
        let table = [ScoreCandidate {
            start: left,
            end: right,
            ..Default::default()
        }; 2];
        let rows = |c| [row(1.0, 0.0, c), row(-1.0, 0.0, c), row(0.0, 1.0, c)];
        let items: Vec<ScoreItem> = rows(1).into_iter().chain(rows(0)).collect();
        let mut out = [ScoreOut::default()];
        run_seq::<Score>(&p, &table, &items, &mut out).unwrap();
        let o = out[0];
        assert_eq!((o.candidate, o.start, o.end), (0, 1, 0), "{o:?}");
        assert!(o.score < 1e-3, "ends on controllers: {o:?}");
        assert_eq!((o.flags, o.scored), (0, 2), "{o:?}");
        // An offset ghost moves away and loses.
        let mut table2 = table;
        table2[0].offset = [30.0, 0.0];
        run_par::<Score>(&p, &table2, &items, &mut out).unwrap();
        assert_eq!(out[0].candidate, 1, "the unshifted candidate wins");
        assert!((best_of(&out).unwrap().score) < 1e-3, "best_of keeps it");
    }

    #[test]
    fn behind_camera_padding_and_bad_rows() {
        let p = params();
        let table = [ScoreCandidate::default(); 2];
        let items = [
            row(0.0, 0.0, 0),
            row(0.0, 0.0, SCORE_SKIP),
            row(0.0, 0.0, SCORE_SKIP),
            row(0.0, 0.0, 7),
            row(0.0, 0.0, 7),
            row(0.0, 0.0, 7),
        ];
        let mut out = [ScoreOut::default()];
        run_seq::<Score>(&p, &table, &items, &mut out).unwrap();
        assert_eq!(out[0].flags, SCORE_BAD_CANDIDATE, "{:?}", out[0]);
        assert_eq!(
            (out[0].candidate, out[0].scored),
            (0, 1),
            "padding rows skipped"
        );
        // Everything behind the eye (z > 5): documented empty result.
        let behind: Vec<ScoreItem> = (0..6)
            .map(|i| row(0.0, 0.0, i % 2))
            .map(|mut r| {
                r.position[2] = 9.0;
                r
            })
            .collect();
        run_seq::<Score>(&p, &table, &behind, &mut out).unwrap();
        assert_eq!(out[0], EMPTY_OUT, "nothing visible");
        assert_eq!(best_of(&out), None, "no best candidate");
    }
}
