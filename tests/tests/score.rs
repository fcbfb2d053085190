//! Kernel 3 (bodyline scoring) and the selection tools built on it:
//! CPU and Vulkan pick the same best candidate on 10⁴ seeded scenes,
//! selection on real rigs (shared/data), the §3.2.1 multi-bodyline split,
//! bad input, and the small-batch routing.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import;
use croquis_engine::model::camera::Camera;
use croquis_engine::model::rig::{ControllerSpec, Rig};
use croquis_engine::model::stroke::{Stroke, StrokeError};
use croquis_engine::tools::bodyline::{self, Direction, EndSet, SelectError};
use croquis_engine::tools::ghost::ScreenSpaceOffset;
use croquis_engine::tools::select::{self, Scene, ScoreBatch};
use croquis_engine::{KernelSession, Ran, DEFAULT_GPU_MIN_WORKS};
use croquis_reference::kernel::{CpuRunner, Kernel, Runner};
use croquis_reference::kernels::score::{best_of, Score, EMPTY_OUT};
use croquis_reference::layout::{ScoreCandidate, ScoreItem, ScoreOut, ScoreParams, SCORE_SKIP};
use croquis_tests::{assert_no_validation_messages, data_dir, gpu_engine, routing_engine, Pcg32};
use glam::{Vec2, Vec3};

/// Stated tolerance between backends on scores (pixels).
const SCORE_TOL: f32 = 1e-3;

fn camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 1.5, 8.0),
        Vec3::new(0.0, 1.0, 0.0),
        0.9,
        Vec2::new(1280.0, 720.0),
    )
}

/// One seeded scene as a kernel batch: characters 1–16, each with 0–12
/// ghosts and 10–80 controllers (some behind the camera, some ghosts exact
/// copies of the current frame to exercise the tie rule).
fn scene_batch(
    rng: &mut Pcg32,
    first_candidate: u32,
) -> (Vec<ScoreCandidate>, Vec<Vec<Vec<ScoreItem>>>) {
    let chars = 1 + rng.next_u32() % 16;
    let start = [rng.range(0.0, 1280.0), rng.range(0.0, 720.0)];
    let end = [rng.range(0.0, 1280.0), rng.range(0.0, 720.0)];
    let per_frame = [rng.range(-8.0, 8.0), rng.range(-3.0, 3.0)];
    let mut table = Vec::new();
    let mut tiles = Vec::new();
    for _ in 0..chars {
        let ghosts = rng.next_u32() % 13;
        let n = 10 + rng.next_u32() % 71;
        let root = Vec3::new(
            rng.range(-4.0, 4.0),
            rng.range(0.0, 2.0),
            rng.range(-4.0, 2.0),
        );
        let current: Vec<Vec3> = (0..n)
            .map(|_| {
                let p = root
                    + Vec3::new(
                        rng.range(-0.8, 0.8),
                        rng.range(-0.9, 0.9),
                        rng.range(-0.5, 0.5),
                    );
                // A few controllers behind the eye (z > 8).
                if rng.next_u32().is_multiple_of(40) {
                    p + Vec3::new(0.0, 0.0, 10.0)
                } else {
                    p
                }
            })
            .collect();
        let mut tile = Vec::new();
        for g in 0..=ghosts {
            let copy = g > 0 && rng.next_u32().is_multiple_of(8);
            let world: Vec<Vec3> = if g == 0 || copy {
                current.clone()
            } else {
                current
                    .iter()
                    .map(|&p| {
                        p + Vec3::new(
                            rng.range(-0.2, 0.2),
                            rng.range(-0.2, 0.2),
                            rng.range(-0.2, 0.2),
                        )
                    })
                    .collect()
            };
            let offset = if copy {
                [0.0, 0.0]
            } else {
                [per_frame[0] * g as f32 * 4.0, per_frame[1] * g as f32 * 4.0]
            };
            let index = first_candidate + table.len() as u32;
            table.push(ScoreCandidate {
                start,
                end,
                offset,
                pad: [0; 2],
            });
            tile.push(
                world
                    .iter()
                    .map(|p| ScoreItem {
                        position: p.to_array(),
                        candidate: index,
                    })
                    .collect(),
            );
        }
        tiles.push(tile);
    }
    (table, tiles)
}

/// Packs tiles into items padded to `rows` × `tile`.
fn pack(tiles: &[Vec<Vec<ScoreItem>>], rows: usize, tile: usize) -> Vec<ScoreItem> {
    let pad = ScoreItem {
        position: [0.0; 3],
        candidate: SCORE_SKIP,
    };
    let mut items = Vec::new();
    for t in tiles {
        for k in 0..tile {
            let cand = t.get(k).map_or(&[][..], Vec::as_slice);
            items.extend_from_slice(cand);
            items.extend(std::iter::repeat_n(pad, rows - cand.len()));
        }
    }
    items
}

#[test]
fn rayon_equals_sequential_bit_for_bit() {
    let mut rng = Pcg32::new(11);
    let (mut table, mut tiles) = (Vec::new(), Vec::new());
    for _ in 0..200 {
        let (t, s) = scene_batch(&mut rng, table.len() as u32);
        table.extend(t);
        tiles.extend(s);
    }
    let params = ScoreParams {
        view_proj: camera().to_gpu().view_proj,
        viewport: [1280.0, 720.0],
        controllers: 80,
        tile: 13,
        candidate_count: table.len() as u32,
        pad: [0; 3],
    };
    let items = pack(&tiles, 80, 13);
    let mut a = vec![ScoreOut::default(); tiles.len()];
    let mut b = a.clone();
    CpuRunner::Seq
        .run::<Score>(&params, &table, &items, &mut a)
        .unwrap();
    CpuRunner::Rayon
        .run::<Score>(&params, &table, &items, &mut b)
        .unwrap();
    assert!(a == b, "rayon must reproduce the sequential driver exactly");
    // The tile reduction equals scoring every candidate alone (tile = 1).
    let singles: Vec<Vec<Vec<ScoreItem>>> =
        tiles.iter().flatten().map(|c| vec![c.clone()]).collect();
    let one = ScoreParams { tile: 1, ..params };
    let mut c = vec![ScoreOut::default(); singles.len()];
    CpuRunner::Seq
        .run::<Score>(&one, &table, &pack(&singles, 80, 1), &mut c)
        .unwrap();
    let mut k = 0;
    for (t, o) in tiles.iter().zip(&a) {
        let best = best_of(&c[k..k + t.len()]);
        k += t.len();
        assert_eq!(
            best.map(|b| (b.candidate, b.score)),
            (o.scored > 0).then_some((o.candidate, o.score)),
            "tile reduction"
        );
    }
}

#[test]
fn vulkan_picks_the_same_best_on_ten_thousand_scenes() {
    let Some(engine) = gpu_engine() else { return };
    let mut session: KernelSession<Score> = engine.session::<Score>(&[]).unwrap();
    let mut rng = Pcg32::new(2024);
    let (mut scenes, mut same, mut worst, mut works_total) = (0, 0, 0.0f32, 0usize);
    let mut multi = 0;
    // 10⁴ scenes, 100 per dispatch (one tile per character, padded).
    for _ in 0..100 {
        let (mut table, mut tiles, mut owner) = (Vec::new(), Vec::new(), Vec::new());
        for s in 0..100 {
            let (t, c) = scene_batch(&mut rng, table.len() as u32);
            table.extend(t);
            owner.extend(std::iter::repeat_n(s, c.len()));
            tiles.extend(c);
        }
        let rows = tiles.iter().flatten().map(Vec::len).max().unwrap();
        let tile = tiles.iter().map(Vec::len).max().unwrap();
        let params = ScoreParams {
            view_proj: camera().to_gpu().view_proj,
            viewport: [1280.0, 720.0],
            controllers: rows as u32,
            tile: tile as u32,
            candidate_count: table.len() as u32,
            pad: [0; 3],
        };
        let items = pack(&tiles, rows, tile);
        session.set_table(&table).unwrap();
        let mut cpu = vec![ScoreOut::default(); tiles.len()];
        let mut gpu = cpu.clone();
        session.run_on(Ran::Cpu, &params, &items, &mut cpu).unwrap();
        let report = session
            .run_on(Ran::Vulkan, &params, &items, &mut gpu)
            .unwrap();
        assert_eq!(report.ran, Ran::Vulkan, "forced to the device");
        works_total += tiles.len();
        for s in 0..100 {
            let pick = |outs: &[ScoreOut]| {
                let mine: Vec<ScoreOut> = outs
                    .iter()
                    .zip(&owner)
                    .filter(|(_, &o)| o == s)
                    .map(|(x, _)| *x)
                    .collect();
                best_of(&mine)
            };
            let (c, g) = (pick(&cpu), pick(&gpu));
            scenes += 1;
            match (c, g) {
                (Some(c), Some(g)) => {
                    assert_eq!(
                        (c.candidate, c.start, c.end),
                        (g.candidate, g.start, g.end),
                        "scene {scenes}: cpu {c:?} vs vulkan {g:?}"
                    );
                    let d = Score::difference(&c, &g);
                    assert!(d <= SCORE_TOL, "scene {scenes}: score differs by {d}");
                    worst = worst.max(d);
                    same += 1;
                }
                (None, None) => same += 1,
                other => panic!("scene {scenes}: one backend found nothing: {other:?}"),
            }
        }
        for (a, b) in cpu.iter().zip(&gpu) {
            assert!(Score::difference(a, b) <= SCORE_TOL, "tile {a:?} vs {b:?}");
            // Exact-copy ghosts tie with the current frame: lower index wins.
            if a.scored > 1 {
                multi += 1;
            }
        }
    }
    assert_eq!(same, scenes, "same best candidate on every scene");
    eprintln!(
        "score: {same}/{scenes} scenes agree, {works_total} tiles, {multi} multi-candidate tiles, max |cpu - vulkan| = {worst:e} px"
    );
    assert_no_validation_messages(&engine);
}

#[test]
fn tie_rule_is_the_same_on_both_backends() {
    let Some(engine) = gpu_engine() else { return };
    // Three identical candidates in two tiles: candidate 0 must win everywhere.
    let cam = camera();
    let table = vec![
        ScoreCandidate {
            start: [600.0, 300.0],
            end: [700.0, 400.0],
            ..Default::default()
        };
        3
    ];
    let rows = |c: u32| {
        (0..4).map(move |i| ScoreItem {
            position: [i as f32 * 0.3, 1.0, 0.0],
            candidate: c,
        })
    };
    let items: Vec<ScoreItem> = rows(2)
        .chain(rows(0))
        .chain(rows(1))
        .chain(rows(SCORE_SKIP))
        .collect();
    let params = ScoreParams {
        view_proj: cam.to_gpu().view_proj,
        viewport: [1280.0, 720.0],
        controllers: 4,
        tile: 2,
        candidate_count: 3,
        pad: [0; 3],
    };
    let mut session = engine.session::<Score>(&table).unwrap();
    for ran in [Ran::CpuSeq, Ran::Vulkan] {
        let mut out = vec![ScoreOut::default(); 2];
        session.run_on(ran, &params, &items, &mut out).unwrap();
        assert_eq!(out[0].candidate, 0, "{ran:?}: tie inside a tile");
        assert_eq!(
            best_of(&out).unwrap().candidate,
            0,
            "{ran:?}: tie across tiles"
        );
    }
    assert_no_validation_messages(&engine);
}

/// A camera framing every position from the front-right.
fn framing(world: &[Vec3]) -> Camera {
    let lo = world.iter().fold(Vec3::splat(f32::MAX), |a, &b| a.min(b));
    let hi = world.iter().fold(Vec3::splat(f32::MIN), |a, &b| a.max(b));
    let c = 0.5 * (lo + hi);
    let size = (hi - lo).max_element();
    Camera::look_at(
        c + Vec3::new(0.4, 0.2, 1.0).normalize() * 2.2 * size,
        c,
        0.8,
        Vec2::new(1280.0, 720.0),
    )
}

#[test]
fn real_rigs_foot_to_hand_selects_that_bodyline_directed() {
    let Some(dir) = data_dir() else { return };
    for file in [
        "bvh/cmu_131_01_start_walk_stop.bvh",
        "bvh/cmu_131_03_start_hop_stop.bvh",
    ] {
        let scene = import::load(&dir.join(file), &Default::default()).unwrap();
        let (rig, clip) = (&scene.rig, &scene.clips[0]);
        let world = clip.sample(rig, 200.0).world_positions(rig);
        let cam = framing(&world);
        let px = |n: &str| Vec2::from(cam.world_to_screen(world[rig.require(n).unwrap()]).pixel);
        let (foot, hand) = (
            rig.require("LeftToe_end").unwrap(),
            rig.require("RFingers_end").unwrap(),
        );
        let stroke =
            Stroke::from_points(&[px("LeftToe_end") + 2.0, px("RFingers_end") - 2.0]).unwrap();
        let s = bodyline::select(
            &mut CpuRunner::Seq,
            rig,
            &world,
            &cam,
            Vec2::ZERO,
            &stroke,
            EndSet::Maximal,
        )
        .unwrap();
        let expected: Vec<usize> = rig.path(foot, hand).unwrap();
        assert_eq!(
            s.bodyline.controllers(),
            expected.as_slice(),
            "{file}: {:?}",
            s.bodyline.names(rig)
        );
        assert_eq!(
            (s.bodyline.start(), s.bodyline.end()),
            (foot, hand),
            "{file}: directed"
        );
        let parts = s.bodyline.sub_bodylines();
        assert_eq!(parts.len(), 2, "{file}: leg + torso-arm");
        assert_eq!(parts[0].direction, Direction::Up, "{file}: leg runs up");
        assert_eq!(
            rig.name(*parts[0].controllers.last().unwrap()),
            "Hips",
            "{file}: join"
        );
        // Reversed stroke → reversed bodyline.
        let back = Stroke::from_points(&[px("RFingers_end"), px("LeftToe_end")]).unwrap();
        let r = bodyline::select(
            &mut CpuRunner::Seq,
            rig,
            &world,
            &cam,
            Vec2::ZERO,
            &back,
            EndSet::Maximal,
        )
        .unwrap();
        assert_eq!(r.bodyline, s.bodyline.reversed(), "{file}: reversed");
        // Maximal flag respected: a stroke ending on the wrist still ends
        // on a leaf in maximal mode, on the wrist itself in all mode.
        let wrist = rig.require("RightWrist").unwrap();
        let mid = Stroke::from_points(&[px("LeftToe_end"), px("RightWrist")]).unwrap();
        let m = bodyline::select(
            &mut CpuRunner::Seq,
            rig,
            &world,
            &cam,
            Vec2::ZERO,
            &mid,
            EndSet::Maximal,
        )
        .unwrap();
        assert!(
            rig.children(m.bodyline.end()).is_empty(),
            "{file}: maximal ends on a leaf"
        );
        let a = bodyline::select(
            &mut CpuRunner::Seq,
            rig,
            &world,
            &cam,
            Vec2::ZERO,
            &mid,
            EndSet::All,
        )
        .unwrap();
        assert_eq!(
            a.bodyline.end(),
            wrist,
            "{file}: any bodyline may end on the wrist"
        );
        // Unflag everything below the wrist: maximal bodylines stop there.
        let flagged = unflag_below(rig, wrist);
        let f = bodyline::select(
            &mut CpuRunner::Seq,
            &flagged,
            &world,
            &cam,
            Vec2::ZERO,
            &stroke,
            EndSet::Maximal,
        )
        .unwrap();
        assert_eq!(
            f.bodyline.end(),
            wrist,
            "{file}: flag makes the wrist the maximal end"
        );
    }
}

/// `rig` with every controller below `top` left out of maximal bodylines.
fn unflag_below(rig: &Rig, top: usize) -> Rig {
    let specs = (0..rig.len())
        .map(|i| {
            let mut flags = rig.flags(i);
            flags.maximal_bodylines &= !rig.ancestors(i).any(|a| a == top);
            ControllerSpec {
                name: rig.name(i).to_owned(),
                parent: rig.parent(i),
                limb: rig.limb(i).map(str::to_owned),
                separator: rig.is_separator(i),
                flags,
                rest: *rig.rest(i),
            }
        })
        .collect();
    Rig::from_controllers(specs, rig.fabrik_effectors().clone()).unwrap()
}

fn px(scene: &Scene, c: usize, name: &str) -> Vec2 {
    let ch = &scene.characters[c];
    ch.instances[0].screen(&scene.camera)[ch.rig.require(name).unwrap()].unwrap()
}

#[test]
fn one_stroke_across_three_characters_gives_each_its_bodyline() {
    let scene = croquis_engine::demo::scene(3, 1.2, 0.0, &[], ScreenSpaceOffset::default());
    // Facing the camera, each character's right hand is on screen left.
    for c in 0..3 {
        assert!(
            px(&scene, c, "HandR").x < px(&scene, c, "HandL").x,
            "mirror view"
        );
    }
    let y = (0..3).map(|c| px(&scene, c, "HandR").y).sum::<f32>() / 3.0;
    let left = Vec2::new(px(&scene, 0, "HandR").x - 40.0, y);
    let right = Vec2::new(px(&scene, 2, "HandL").x + 40.0, y);
    let pts: Vec<Vec2> = (0..=30)
        .map(|i| left.lerp(right, i as f32 / 30.0))
        .collect();
    let stroke = Stroke::from_points(&pts).unwrap();
    let picks =
        select::select_one_stroke(&mut CpuRunner::Rayon, &scene, &stroke, EndSet::Maximal).unwrap();
    assert_eq!(picks.len(), 3, "one pick per piece");
    for (k, p) in picks.iter().enumerate() {
        let rig = &scene.characters[p.character].rig;
        assert_eq!(p.character, k, "piece {k} goes to the character under it");
        assert_eq!(p.piece, k, "piece index");
        assert_eq!(
            p.selection.bodyline.names(rig),
            [
                "HandR",
                "ElbowR",
                "ShoulderR",
                "ShoulderL",
                "ElbowL",
                "HandL"
            ],
            "piece {k}"
        );
    }
    // Reversed stroke: the same characters, bodylines reversed.
    let back: Vec<Vec2> = pts.iter().rev().copied().collect();
    let rev = select::select_one_stroke(
        &mut CpuRunner::Rayon,
        &scene,
        &Stroke::from_points(&back).unwrap(),
        EndSet::Maximal,
    )
    .unwrap();
    for p in &rev {
        let q = picks.iter().find(|q| q.character == p.character).unwrap();
        assert_eq!(
            p.selection.bodyline,
            q.selection.bodyline.reversed(),
            "reversed piece"
        );
    }
    // Multi-stroke mode: both legs of character 1 (two bodylines, one character).
    let legs = [("FootL", "HipL"), ("FootR", "HipR")]
        .map(|(a, b)| Stroke::from_points(&[px(&scene, 1, a), px(&scene, 1, b)]).unwrap());
    let picks = select::select_strokes(&mut CpuRunner::Rayon, &scene, &legs, EndSet::All).unwrap();
    let rig = &scene.characters[1].rig;
    assert_eq!(picks.len(), 2, "two strokes");
    assert!(
        picks.iter().all(|p| p.character == 1),
        "both on character 1"
    );
    assert_eq!(
        picks[0].selection.bodyline.names(rig),
        ["FootL", "KneeL", "HipL"],
        "left leg"
    );
    assert_eq!(
        picks[1].selection.bodyline.names(rig),
        ["FootR", "KneeR", "HipR"],
        "right leg"
    );
}

#[test]
fn ghosts_are_picked_with_their_offset() {
    let offset = ScreenSpaceOffset {
        per_frame: Vec2::new(12.0, 0.0),
    };
    let scene = croquis_engine::demo::scene(2, 1.5, 0.0, &[12.0, 24.0], offset);
    let ch = &scene.characters[1];
    let drawn = ch.instances[2].screen(&scene.camera);
    let at = |n: &str| drawn[ch.rig.require(n).unwrap()].unwrap();
    let stroke = Stroke::from_points(&[at("FootR"), at("Head")]).unwrap();
    let p = select::pick(&mut CpuRunner::Rayon, &scene, &stroke, EndSet::Maximal).unwrap();
    assert_eq!(
        (p.character, p.ghost),
        (1, 2),
        "the ghost at frame 24, as drawn"
    );
    assert!(
        p.selection.score < 1e-3,
        "ends drawn on its controllers: {}",
        p.selection.score
    );
}

#[test]
fn bad_input_gives_typed_errors_or_empty_results() {
    let scene = croquis_engine::demo::scene(1, 1.0, 0.0, &[], ScreenSpaceOffset::default());
    let stroke = Stroke::from_points(&[Vec2::new(10.0, 10.0), Vec2::new(200.0, 300.0)]).unwrap();
    let empty = Scene {
        camera: scene.camera,
        characters: Vec::new(),
    };
    assert!(
        matches!(
            select::pick(&mut CpuRunner::Rayon, &empty, &stroke, EndSet::Maximal),
            Err(SelectError::NoCharacters)
        ),
        "no characters"
    );
    assert!(
        matches!(
            select::select_one_stroke(&mut CpuRunner::Rayon, &empty, &stroke, EndSet::Maximal),
            Err(SelectError::NoCharacters)
        ),
        "no characters (split)"
    );
    assert!(
        matches!(
            select::select_strokes(&mut CpuRunner::Rayon, &scene, &[], EndSet::Maximal),
            Err(SelectError::NoStrokes)
        ),
        "no strokes"
    );
    // A one-point stroke cannot be built, and converts to a selection error.
    let one = Stroke::from_points(&[Vec2::new(3.0, 4.0)]);
    assert_eq!(one, Err(StrokeError::OneSample), "one point");
    let as_select: Result<Stroke, SelectError> = one.map_err(Into::into);
    assert!(
        matches!(as_select, Err(SelectError::Stroke(StrokeError::OneSample))),
        "typed"
    );
    // All controllers behind the camera: nothing visible.
    let mut behind = scene.clone();
    behind.camera.view =
        glam::Mat4::look_at_rh(Vec3::new(0.0, 1.0, 5.0), Vec3::new(0.0, 1.0, 10.0), Vec3::Y);
    assert!(
        matches!(
            select::pick(&mut CpuRunner::Rayon, &behind, &stroke, EndSet::Maximal),
            Err(SelectError::NothingVisible)
        ),
        "behind"
    );
    let picks = select::select_one_stroke(&mut CpuRunner::Rayon, &behind, &stroke, EndSet::Maximal)
        .unwrap();
    assert!(picks.is_empty(), "documented empty result");
    // A pose of the wrong size.
    let mut short = scene.clone();
    short.characters[0].instances[0].world.truncate(3);
    assert!(
        matches!(
            select::pick(&mut CpuRunner::Rayon, &short, &stroke, EndSet::Maximal),
            Err(SelectError::PoseSize { .. })
        ),
        "pose size"
    );
    // Behind-camera batches come back empty on the device too.
    let Some(engine) = gpu_engine() else { return };
    let batch =
        ScoreBatch::new(&behind, &[(Vec2::ZERO, Vec2::ONE)], &[(0, 0)], EndSet::All).unwrap();
    let mut session = engine.session::<Score>(&batch.table).unwrap();
    let mut out = vec![ScoreOut::default(); batch.works()];
    session
        .run_on(Ran::Vulkan, &batch.params, &batch.items, &mut out)
        .unwrap();
    assert_eq!(out, vec![EMPTY_OUT], "empty on Vulkan");
    assert_no_validation_messages(&engine);
}

#[test]
fn one_character_stays_on_the_cpu() {
    // The engine's own routing (default threshold), under validation.
    let Some(gpu) = gpu_engine() else { return };
    drop(gpu);
    let mut engine = routing_engine(None);
    let scene = croquis_engine::demo::scene(1, 1.0, 0.0, &[], ScreenSpaceOffset::default());
    let stroke = Stroke::from_points(&[px(&scene, 0, "FootL"), px(&scene, 0, "HandR")]).unwrap();
    let p = select::pick(&mut engine, &scene, &stroke, EndSet::Maximal).unwrap();
    let steps = engine.take_steps();
    assert_eq!(steps.len(), 1, "one kernel run: {steps:?}");
    assert_eq!(
        steps[0].ran,
        Ran::Cpu,
        "one character must not pay a GPU round trip"
    );
    assert_eq!(
        p.selection.bodyline.end(),
        scene.characters[0].rig.require("HandR").unwrap(),
        "selected"
    );
    // A batch at the threshold goes to a GPU; a CPU-type device (lavapipe)
    // gets it only under an explicit threshold.
    let works = DEFAULT_GPU_MIN_WORKS;
    let table = vec![ScoreCandidate::default(); works];
    let items: Vec<ScoreItem> = (0..works as u32)
        .map(|c| ScoreItem {
            position: [0.0, 1.0, 0.0],
            candidate: c,
        })
        .collect();
    let params = ScoreParams {
        view_proj: scene.camera.to_gpu().view_proj,
        viewport: [960.0, 540.0],
        controllers: 1,
        tile: 1,
        candidate_count: works as u32,
        pad: [0; 3],
    };
    let mut out = vec![ScoreOut::default(); works];
    let cpu_device = engine.device_info().expect("a device").is_cpu;
    let ran = engine
        .run::<Score>(&params, &table, &items, &mut out)
        .unwrap();
    let want = if cpu_device { Ran::Cpu } else { Ran::Vulkan };
    assert_eq!(
        ran,
        want,
        "{works} candidates, device {:?}",
        engine.device_info()
    );
    assert_no_validation_messages(&engine);
    let mut explicit = routing_engine(Some(works));
    let ran = explicit
        .run::<Score>(&params, &table, &items, &mut out)
        .unwrap();
    assert_eq!(
        ran,
        Ran::Vulkan,
        "an explicit threshold routes to any device"
    );
    assert_no_validation_messages(&explicit);
}

/// Degenerate cameras (zero field of view, zero viewport, near past far)
/// are typed errors, not a NaN score that still "selects".
#[test]
fn degenerate_cameras_are_refused_not_scored_as_nan() {
    use croquis_engine::model::camera::{CameraError, Projection};
    let scene = croquis_engine::demo::scene(2, 1.5, 0.0, &[], ScreenSpaceOffset::default());
    let stroke = Stroke::from_points(&[Vec2::new(100.0, 400.0), Vec2::new(300.0, 100.0)]).unwrap();
    let mut zero_fov = scene.clone();
    zero_fov.camera.projection = Projection::Perspective {
        fov_y: 0.0,
        near: 0.01,
        far: 100.0,
    };
    let mut zero_viewport = scene.clone();
    zero_viewport.camera.viewport = Vec2::ZERO;
    let mut planes = scene.clone();
    planes.camera.projection = Projection::Perspective {
        fov_y: 0.8,
        near: 10.0,
        far: 1.0,
    };
    for (what, s, want) in [
        ("zero fov", &zero_fov, CameraError::FieldOfView(0.0)),
        (
            "zero viewport",
            &zero_viewport,
            CameraError::Viewport(0.0, 0.0),
        ),
        (
            "near past far",
            &planes,
            CameraError::Planes {
                near: 10.0,
                far: 1.0,
            },
        ),
    ] {
        let got = select::pick(&mut CpuRunner::Fast, s, &stroke, EndSet::Maximal);
        assert!(
            matches!(&got, Err(SelectError::Camera(e)) if *e == want),
            "{what}: {got:?}"
        );
        let ch = &s.characters[0];
        let world = ch.instances[0].world.clone();
        let one = bodyline::select(
            &mut CpuRunner::Fast,
            &ch.rig,
            &world,
            &s.camera,
            Vec2::ZERO,
            &stroke,
            EndSet::Maximal,
        );
        assert!(
            matches!(one, Err(SelectError::Camera(_))),
            "{what}: {one:?}"
        );
    }
}
