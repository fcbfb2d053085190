//! The host session (issue 11): a preview committed gives the one-shot
//! edit's keys on every shared file, previews of a moved stroke reuse
//! their setup, the previewed pose keeps bones and reaches the drawn
//! targets, the edit stack walks back and forth, bad calls get their
//! typed errors, and a Vulkan session agrees with the CPU one.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::export::{AnimationSlot, ExportOptions, Format};
use croquis_engine::import;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::session::{SceneFormat, Session, SessionError, TrajectoryEdit};
use croquis_engine::tools::hold::Holds;
use croquis_engine::tools::trajectory::{
    edit as translation_edit, EditOutput, FollowOptions, TrajectoryError,
};
use croquis_engine::{BackendChoice, CpuRunner, EngineOptions};
use croquis_tests::{
    assert_no_validation_messages, clip_diagonal, data_dir, drawn_edit, drawn_request,
    gpu_engine_with, scratch_dir, EDITS,
};
use glam::{Mat4, Vec3};

/// A file's scene, and a CPU session with it loaded.
fn loaded(
    data: &std::path::Path,
    file: &str,
) -> (
    croquis_engine::import::ImportedScene,
    Session<CpuRunner>,
    usize,
) {
    let path = data.join(file);
    let scene = import::load(&path, &Default::default()).unwrap();
    let mut session = Session::new(CpuRunner::Fast);
    let ch = session.load_path(&path, 0).unwrap();
    (scene, session, ch)
}

fn follow_edit(request: croquis_engine::tools::trajectory::EditRequest) -> TrajectoryEdit {
    TrajectoryEdit {
        request,
        follow: Some(FollowOptions::default()),
    }
}

#[test]
fn committed_previews_give_the_one_shot_keys_on_every_shared_file() {
    let Some(data) = data_dir() else { return };
    for (file, clip, controller, first, last) in EDITS {
        let mut session = Session::new(CpuRunner::Fast);
        let ch = session.load_path(&data.join(file), clip).unwrap();
        let scene = import::load(&data.join(file), &Default::default()).unwrap();
        let (rig, base) = (&scene.rig, &scene.clips[clip]);
        // Two pen positions, then the final one: one setup for all three.
        for phase in [2.0, 1.0, 0.0] {
            let edit = follow_edit(drawn_request(rig, base, controller, first, last, phase));
            let info = session.preview_trajectory(ch, &edit).unwrap();
            assert_eq!(info.frames, (last - first + 1) as usize, "{file}");
        }
        assert_eq!(session.setups(), 1, "{file}: a moved stroke re-set up");
        session.commit().unwrap();
        let expected = drawn_edit(rig, base, controller, first, last);
        assert!(
            *session.clip(ch).unwrap() == expected,
            "{file}: the committed clip differs from the one-shot edit's"
        );
    }
}

#[test]
fn a_translation_preview_commits_the_translation_edit() {
    let Some(data) = data_dir() else { return };
    let (scene, mut session, ch) = loaded(&data, "bvh/cmu_131_01_start_walk_stop.bvh");
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let request = drawn_request(rig, base, "Hips", 100, 160, 0.0);
    let edit = TrajectoryEdit {
        request: request.clone(),
        follow: None,
    };
    session.preview_trajectory(ch, &edit).unwrap();
    let mut world = vec![Mat4::IDENTITY; rig.len()];
    // The previewed hips sit on the unprojected stroke at every frame.
    let one_shot = translation_edit(&mut CpuRunner::Fast, rig, base, &[], &request).unwrap();
    let hips = rig.index_of("Hips").unwrap();
    for (k, target) in one_shot.controllers[0].targets.iter().enumerate() {
        session
            .pose_at(ch, (100 + k as i32) as f32, &mut world)
            .unwrap();
        let got = world[hips].w_axis.truncate();
        assert!(got.distance(*target) < 1e-3, "frame {k}: {got} vs {target}");
    }
    session.commit().unwrap();
    let croquis_engine::tools::trajectory::EditedAnimation::Clip(expected) = one_shot.animation
    else {
        panic!("a new clip was asked for")
    };
    assert!(
        *session.clip(ch).unwrap() == expected,
        "translation keys differ"
    );
}

#[test]
fn the_previewed_pose_keeps_bones_and_reaches_the_drawn_targets() {
    let Some(data) = data_dir() else { return };
    let (scene, mut session, ch) = loaded(&data, "bvh/cmu_131_01_start_walk_stop.bvh");
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let diagonal = clip_diagonal(rig, base);
    let request = drawn_request(rig, base, "LeftWrist", 200, 260, 0.0);
    let info = session
        .preview_trajectory(ch, &follow_edit(request.clone()))
        .unwrap();
    assert!(info.max_end_error < 1e-3 * diagonal, "{info:?}");
    let targets = translation_edit(&mut CpuRunner::Fast, rig, base, &[], &request)
        .unwrap()
        .controllers
        .remove(0)
        .targets;
    let wrist = rig.index_of("LeftWrist").unwrap();
    let mut world = vec![Mat4::IDENTITY; rig.len()];
    let mut moved = 0.0f32;
    for (k, target) in targets.iter().enumerate() {
        let frame = (200 + k) as f32;
        session.pose_at(ch, frame, &mut world).unwrap();
        let before = base.sample(rig, frame).world_positions(rig);
        let p: Vec<Vec3> = world.iter().map(|m| m.w_axis.truncate()).collect();
        assert!(
            p[wrist].distance(*target) < 1e-3 * diagonal,
            "frame {frame}: wrist {} off its target",
            p[wrist].distance(*target)
        );
        for c in 0..rig.len() {
            if let Some(parent) = rig.parent(c) {
                let (now, was) = (p[c].distance(p[parent]), before[c].distance(before[parent]));
                assert!((now - was).abs() < 1e-4 * diagonal, "bone {c} at {frame}");
            }
        }
        moved = moved.max(p[wrist].distance(before[wrist]));
    }
    assert!(
        moved > 1e-2 * diagonal,
        "the preview did not move the wrist"
    );
    // Outside the interval the committed clip shows.
    session.pose_at(ch, 100.0, &mut world).unwrap();
    let expected = base.sample(rig, 100.0).world_matrices(rig);
    assert!(world == expected, "pose outside the preview");
}

#[test]
fn the_edit_stack_walks_back_and_forth() {
    let Some(data) = data_dir() else { return };
    let (scene, mut session, ch) = loaded(&data, "gltf/CesiumMan.glb");
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    assert!(matches!(
        session.commit(),
        Err(SessionError::NothingToCommit)
    ));
    assert!(!session.undo(ch).unwrap(), "nothing to undo yet");
    let arm = "Skeleton_arm_joint_L__2_";
    let edit = follow_edit(drawn_request(rig, base, arm, 2, 20, 0.0));
    session.preview_trajectory(ch, &edit).unwrap();
    session.commit().unwrap();
    let edited = session.clip(ch).unwrap().clone();
    assert!(edited != *base, "the commit changed nothing");
    assert!(session.undo(ch).unwrap());
    assert!(*session.clip(ch).unwrap() == *base, "undo");
    assert!(session.redo(ch).unwrap());
    assert!(*session.clip(ch).unwrap() == edited, "redo");
    assert!(!session.redo(ch).unwrap(), "nothing left to redo");
    // A snapshot poses the committed clip on another thread.
    let snapshot = session.snapshot(ch).unwrap();
    let handle = std::thread::spawn(move || {
        let mut pose = croquis_engine::model::pose::Pose { local: Vec::new() };
        let mut world = vec![Mat4::IDENTITY; snapshot.rig.len()];
        snapshot.pose_at(10.0, &mut pose, &mut world).unwrap();
        world
    });
    let from_thread = handle.join().unwrap();
    assert!(from_thread == edited.sample(rig, 10.0).world_matrices(rig));
    // Export writes a new file and never overwrites it.
    let dir = scratch_dir("session-export");
    let out = dir.join("edited.glb");
    let options = ExportOptions {
        format: Format::Glb,
        source_clip: 0,
        slot: AnimationSlot::Replace,
    };
    session.export(ch, &out, &options).unwrap();
    let back = import::load(&out, &Default::default()).unwrap();
    let p = back.clips[0]
        .sample(&back.rig, 10.0)
        .world_positions(&back.rig);
    let q = edited.sample(rig, 10.0).world_positions(rig);
    for (a, b) in p.iter().zip(&q) {
        assert!(a.distance(*b) < 1e-4, "exported pose {a} vs {b}");
    }
    assert!(session.export(ch, &out, &options).is_err(), "overwrote");
}

#[test]
fn bad_calls_get_their_typed_errors() {
    let Some(data) = data_dir() else { return };
    let file = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let scene = import::load(&file, &Default::default()).unwrap();
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let mut session = Session::new(CpuRunner::Fast);
    assert!(matches!(
        session.load_path(&file, 3),
        Err(SessionError::NoSuchClip { index: 3, .. })
    ));
    assert!(matches!(
        session.load_bytes(b"not a scene", SceneFormat::Bvh, "junk", 0),
        Err(SessionError::Import(_))
    ));
    assert!(matches!(
        session.load_bytes(b"glTF\x02\0\0\0", SceneFormat::Gltf, "junk", 0),
        Err(SessionError::Import(_))
    ));
    let bytes = std::fs::read(&file).unwrap();
    let ch = session
        .load_bytes(&bytes, SceneFormat::Bvh, "cmu", 0)
        .unwrap();
    let mut world = vec![Mat4::IDENTITY; rig.len()];
    assert!(matches!(
        session.pose_at(7, 0.0, &mut world),
        Err(SessionError::UnknownCharacter { index: 7, count: 1 })
    ));
    assert!(matches!(
        session.pose_at(ch, 0.0, &mut world[1..]),
        Err(SessionError::BufferSize { .. })
    ));
    assert!(matches!(
        session.pose_at(ch, f32::NAN, &mut world),
        Err(SessionError::Frame(_))
    ));
    let good = follow_edit(drawn_request(rig, base, "LeftWrist", 200, 260, 0.0));
    let mut unknown = good.clone();
    unknown.request.controllers = vec!["NoSuchBone".into()];
    assert!(matches!(
        session.preview_trajectory(ch, &unknown),
        Err(SessionError::Trajectory(
            TrajectoryError::UnknownController { .. }
        ))
    ));
    let mut layer = good.clone();
    layer.request.options.output = EditOutput::Layer;
    assert!(matches!(
        session.preview_trajectory(ch, &layer),
        Err(SessionError::LayerOutput)
    ));
    session.preview_trajectory(ch, &good).unwrap();
    // A NaN pen sample is refused and drops the preview shown.
    let mut nan = good.clone();
    nan.request.stroke[3] = StrokeSample {
        x: f32::NAN,
        ..nan.request.stroke[3]
    };
    assert!(matches!(
        session.preview_trajectory(ch, &nan),
        Err(SessionError::Trajectory(TrajectoryError::Stroke(_)))
    ));
    session.pose_at(ch, 230.0, &mut world).unwrap();
    assert!(world == base.sample(rig, 230.0).world_matrices(rig));
    assert!(matches!(
        session.commit(),
        Err(SessionError::NothingToCommit)
    ));
    // The same edit recovers with a good stroke.
    session.preview_trajectory(ch, &good).unwrap();
    session.commit().unwrap();
}

#[test]
fn characters_are_edited_apart() {
    let Some(data) = data_dir() else { return };
    let mut session = Session::new(CpuRunner::Fast);
    let cmu = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let cesium = data.join("gltf/CesiumMan.glb");
    let a = session.load_path(&cmu, 0).unwrap();
    let b = session.load_path(&cesium, 0).unwrap();
    let scene = import::load(&cmu, &Default::default()).unwrap();
    let other = import::load(&cesium, &Default::default()).unwrap();
    let edit = follow_edit(drawn_request(
        &scene.rig,
        &scene.clips[0],
        "LeftWrist",
        200,
        260,
        0.0,
    ));
    session.preview_trajectory(a, &edit).unwrap();
    let mut world = vec![Mat4::IDENTITY; other.rig.len()];
    session.pose_at(b, 10.0, &mut world).unwrap();
    assert!(
        world
            == other.clips[0]
                .sample(&other.rig, 10.0)
                .world_matrices(&other.rig)
    );
    // Committing edits the previewed character only.
    session.commit().unwrap();
    assert!(*session.clip(b).unwrap() == other.clips[0]);
    assert!(*session.clip(a).unwrap() != scene.clips[0]);
}

#[test]
fn a_vulkan_session_agrees_with_the_cpu_one() {
    let Some(data) = data_dir() else { return };
    let Some(engine) = gpu_engine_with(EngineOptions {
        backend: BackendChoice::Vulkan,
        ..Default::default()
    }) else {
        return;
    };
    let file = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let scene = import::load(&file, &Default::default()).unwrap();
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let mut gpu = Session::new(engine);
    let mut cpu = Session::new(CpuRunner::Fast);
    let (g, c) = (
        gpu.load_path(&file, 0).unwrap(),
        cpu.load_path(&file, 0).unwrap(),
    );
    let mut wg = vec![Mat4::IDENTITY; rig.len()];
    let mut wc = wg.clone();
    for phase in [1.0, 0.0] {
        let edit = follow_edit(drawn_request(rig, base, "LeftWrist", 200, 260, phase));
        gpu.preview_trajectory(g, &edit).unwrap();
        cpu.preview_trajectory(c, &edit).unwrap();
        for frame in 200..=260 {
            gpu.pose_at(g, frame as f32, &mut wg).unwrap();
            cpu.pose_at(c, frame as f32, &mut wc).unwrap();
            // Both kernels are bit-identical across backends, so the
            // poses built from them are too.
            assert!(wg == wc, "frame {frame}: the Vulkan pose differs");
        }
    }
    let steps = gpu.runner_mut().take_steps();
    assert!(
        steps.iter().all(|s| s.ran == croquis_engine::Ran::Vulkan),
        "{steps:?}"
    );
    gpu.commit().unwrap();
    cpu.commit().unwrap();
    assert!(
        gpu.clip(g).unwrap() == cpu.clip(c).unwrap(),
        "committed keys differ"
    );
    assert_no_validation_messages(gpu.runner_mut());
}

#[test]
fn a_record_mode_stroke_sets_up_the_frames_it_recorded() {
    use croquis_engine::tools::trajectory::EditSetup;
    let Some(data) = data_dir() else { return };
    let (scene, mut session, ch) = loaded(&data, "bvh/cmu_131_01_start_walk_stop.bvh");
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let mut request = drawn_request(rig, base, "LeftWrist", 200, 260, 0.0);
    request.options.record_trajectory = true;
    for (k, s) in request.stroke.iter_mut().enumerate() {
        s.frame = Some(200 + k as i32);
    }
    let info = session
        .preview_trajectory(ch, &follow_edit(request.clone()))
        .unwrap();
    assert_eq!((info.first_frame, info.frames), (200, 61));
    // The pen recorded ten frames later: the session sets that up.
    let mut later = request.clone();
    for s in &mut later.stroke {
        s.frame = s.frame.map(|f| f + 10);
    }
    let info = session
        .preview_trajectory(ch, &follow_edit(later.clone()))
        .unwrap();
    assert_eq!((info.first_frame, info.frames), (210, 61));
    assert_eq!(session.setups(), 2);
    // A setup refuses a stroke recorded over other frames.
    let mut setup = EditSetup::new(rig, base, &[], &request).unwrap();
    assert!(matches!(
        setup.restroke(&later.stroke),
        Err(TrajectoryError::RecordIntervalChanged {
            first: 200,
            last: 260
        })
    ));
    setup.restroke(&request.stroke).unwrap();
}

#[test]
fn a_stroke_selects_the_character_it_was_drawn_on() {
    use croquis_engine::model::camera::framing_camera;
    use croquis_engine::tools::bodyline::EndSet;
    use croquis_reference::kernels::project::project_point;
    let Some(data) = data_dir() else { return };
    let mut session = Session::new(CpuRunner::Fast);
    let cmu = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    session
        .load_path(&data.join("gltf/CesiumMan.glb"), 0)
        .unwrap();
    let ch = session.load_path(&cmu, 0).unwrap();
    let scene = import::load(&cmu, &Default::default()).unwrap();
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let frame = 250.0;
    let camera = framing_camera(rig, base, (250, 250), glam::Vec2::new(1280.0, 720.0));
    let world = base.sample(rig, frame).world_positions(rig);
    let cam = camera.to_gpu();
    let points: Vec<glam::Vec2> = ["LeftShoulder", "LeftElbow", "LeftWrist"]
        .iter()
        .map(|n| glam::Vec2::from(project_point(&cam, world[rig.index_of(n).unwrap()]).pixel))
        .collect();
    let picked = session
        .select(
            frame,
            &camera,
            &points,
            EndSet::default(),
            &[],
            Default::default(),
        )
        .unwrap();
    assert_eq!(picked.character, ch, "{picked:?}");
    assert_eq!(picked.ghost, 0);
    // Ghosts 50 frames away, drawn 200 px aside: the current frame wins a
    // stroke drawn on it; the same stroke moved onto a ghost picks it.
    let ghosts = [200.0, 300.0];
    let offset = croquis_engine::tools::ghost::ScreenSpaceOffset::default();
    let ghosted = session
        .select(frame, &camera, &points, EndSet::default(), &ghosts, offset)
        .unwrap();
    assert_eq!((ghosted.character, ghosted.ghost), (ch, 0));
    let later = base.sample(rig, 300.0).world_positions(rig);
    let on_ghost: Vec<glam::Vec2> = ["LeftShoulder", "LeftElbow", "LeftWrist"]
        .iter()
        .map(|n| {
            glam::Vec2::from(project_point(&cam, later[rig.index_of(n).unwrap()]).pixel)
                + offset.at(frame, 300.0)
        })
        .collect();
    let picked = session
        .select(
            frame,
            &camera,
            &on_ghost,
            EndSet::default(),
            &ghosts,
            offset,
        )
        .unwrap();
    assert_eq!((picked.character, picked.ghost), (ch, 2), "{picked:?}");
    assert!(matches!(
        session.select(frame, &camera, &points[..1], EndSet::default(), &[], offset),
        Err(SessionError::Select(_))
    ));
}

#[test]
fn a_line_of_action_pose_is_one_edit_of_the_stack() {
    use croquis_engine::model::camera::framing_camera;
    use croquis_engine::tools::sketch_pose::SketchOptions;
    use croquis_reference::kernels::project::project_point;
    let Some(data) = data_dir() else { return };
    let (scene, mut session, ch) = loaded(&data, "bvh/cmu_131_01_start_walk_stop.bvh");
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let camera = framing_camera(rig, base, (250, 250), glam::Vec2::new(1280.0, 720.0));
    let world = base.sample(rig, 250.0).world_positions(rig);
    let cam = camera.to_gpu();
    // The arm's line of action, bowed 30 px.
    let points: Vec<glam::Vec2> = ["LeftShoulder", "LeftElbow", "LeftWrist"]
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let p = glam::Vec2::from(project_point(&cam, world[rig.index_of(n).unwrap()]).pixel);
            p + glam::Vec2::new(0.0, if k == 1 { -30.0 } else { 0.0 })
        })
        .collect();
    let keyed = session
        .pose_by_stroke(ch, 250.0, &camera, &points, &SketchOptions::default())
        .unwrap();
    assert!(keyed > 0, "no channel keyed");
    assert!(*session.clip(ch).unwrap() != *base);
    assert!(session.undo(ch).unwrap());
    assert!(*session.clip(ch).unwrap() == *base);

    // Two lines at one frame: the second keeps what the first posed (§8).
    let options = SketchOptions::default();
    let (_, first) = session
        .pose_line(ch, 250.0, &camera, &points, &options, &Holds::default())
        .unwrap();
    let posed_first: Vec<usize> = first
        .posed
        .iter()
        .flat_map(|b| b.controllers().to_vec())
        .collect();
    let sample =
        |s: &Session<CpuRunner>| s.clip(ch).unwrap().sample(rig, 250.0).world_positions(rig);
    let after_first = sample(&session);
    let px = |n: &str| {
        let w = after_first[rig.index_of(n).unwrap()];
        glam::Vec2::from(project_point(&cam, w).pixel)
    };
    let (a, b) = (px("LeftWrist"), px("RightWrist"));
    let across: Vec<glam::Vec2> = (0..=16)
        .map(|k| {
            let t = k as f32 / 16.0;
            a.lerp(b, t) + glam::Vec2::new(0.0, -60.0 * (std::f32::consts::PI * t).sin())
        })
        .collect();
    let (_, second) = session
        .pose_line(ch, 250.0, &camera, &across, &options, &Holds::default())
        .unwrap();
    let posed_second: Vec<usize> = second
        .posed
        .iter()
        .flat_map(|b| b.controllers().to_vec())
        .collect();
    assert!(!posed_second.is_empty() && posed_second.iter().all(|c| !posed_first.contains(c)));
    let after_second = sample(&session);
    let height = after_first.iter().map(|p| p.y).fold(f32::MIN, f32::max)
        - after_first.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    for &c in &posed_first {
        let moved = after_second[c].distance(after_first[c]);
        assert!(moved <= 1e-5 * height, "{} moved {moved}", rig.name(c));
    }
    session.end_lines();
}

/// What docs/session.md promises about threads: a session moves to an
/// editing thread; a snapshot is shared with a render thread.
#[test]
fn sessions_are_send_and_snapshots_send_and_sync() {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}
    send::<Session<croquis_engine::Engine>>();
    send::<Session<CpuRunner>>();
    send::<croquis_engine::session::Snapshot>();
    sync::<croquis_engine::session::Snapshot>();
}
