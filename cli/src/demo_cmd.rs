//! `croquis demo --out DIR`: the built-in demo character through the engine.
//!
//! Projects every controller at every frame of the walk cycle with the
//! projection kernel (frames × controllers in one batch, on whatever backend
//! the engine picked) and draws what a host would show.

use crate::pictures::{lines_picture, project, EditPicture, Paint, Picture};
use crate::{check_new, print_steps, write_new, CliError};
use croquis_engine::demo;
use croquis_engine::export::{self, AnimationSlot, ExportOptions, Format};
use croquis_engine::import::ImportedScene;
use croquis_engine::kernels::project::Project;
use croquis_engine::layout::{ProjectItem, ProjectParams, ScreenPoint};
use croquis_engine::tools::bodyline::Bodyline;
use croquis_engine::tools::loa::DEFAULT_ALPHA;
use croquis_engine::tools::surface::ActionSurface;
use croquis_engine::tools::surface_pose::key_loas_from_clip;
use croquis_engine::tools::trajectory::{edit_following, FollowOptions};
use croquis_engine::{Engine, Runner};
use glam::Vec2;
use std::path::Path;

/// Every file the demo writes, checked before the first is written.
const OUTPUTS: [&str; 34] = [
    "pose.svg",
    "pose.png",
    "rig.json",
    "projected.json",
    "surface.svg",
    "surface.png",
    "surface.json",
    "trajectory.svg",
    "trajectory.png",
    "arm_follow.svg",
    "arm_follow.png",
    "arm_follow.glb",
    "loa_pose.svg",
    "loa_pose.png",
    "loa_pose_camera.json",
    "pose_lines.svg",
    "pose_lines.png",
    "pose_lines_camera.json",
    "ghost_loop.svg",
    "ghost_loop.png",
    "ghost_loop_camera.json",
    "ghost_pose.svg",
    "ghost_pose.png",
    "ghost_pose_camera.json",
    "scene_pose_scene.json",
    "scene_pose.svg",
    "scene_pose.png",
    "scene_pose_camera.json",
    "scene_pose_d0.json",
    "scene_pose_d1.json",
    "scene_pose_d2.json",
    "select.svg",
    "select.png",
    "select_camera.json",
];

/// Runs the demo, writing its files into `out` (created if needed; files
/// already there are never overwritten).
pub(crate) fn run(engine: &mut Engine, out: &Path) -> Result<bool, CliError> {
    check_new(&OUTPUTS.map(|name| out.join(name)))?;
    std::fs::create_dir_all(out).map_err(|e| CliError::Io(out.display().to_string(), e))?;
    let (rig, clip) = demo::character();
    let camera = demo::camera();
    // Frame WALK_FRAMES closes the loop (equals frame 0).
    let frames = demo::WALK_FRAMES as usize + 1;
    let n = rig.len();
    let items: Vec<ProjectItem> = (0..frames)
        .flat_map(|f| {
            let pose = clip.sample(&rig, f as f32);
            pose.world_positions(&rig).into_iter().map(|p| ProjectItem {
                position: p.into(),
                camera: 0,
            })
        })
        .collect();
    let mut screen = vec![ScreenPoint::default(); items.len()];
    let params = ProjectParams {
        camera_count: 1,
        ..Default::default()
    };
    engine
        .run::<Project>(&params, &[camera.to_gpu()], &items, &mut screen)
        .map_err(CliError::Run)?;
    let at = |f: usize, c: usize| Vec2::from(screen[f * n + c].pixel);

    let mut picture = Picture::new(
        "Croquis demo: walk cycle at frame 0 (projection kernel), ghosts every 8 frames",
        demo::VIEWPORT,
    );
    picture
        .legend(Paint::After, "frame 0")
        .legend(Paint::Ghost, "ghosts")
        .legend(Paint::OldTrail, "hand and foot trails");
    for f in (0..frames).step_by(8).skip(1) {
        let ghost: Vec<Vec2> = (0..n).map(|c| at(f, c)).collect();
        picture.skeleton(rig.parents(), &ghost, Paint::Ghost);
    }
    for name in ["HandL", "HandR", "FootL", "FootR"] {
        let c = rig.require(name)?;
        let trail: Vec<Vec2> = (0..frames).map(|f| at(f, c)).collect();
        picture.line(&trail, Paint::OldTrail, false);
    }
    let pose: Vec<Vec2> = (0..n).map(|c| at(0, c)).collect();
    picture.skeleton(rig.parents(), &pose, Paint::After);
    // The ends first: they are what a stroke starts and ends on.
    for c in rig.leaves().into_iter().chain(0..n) {
        picture.label(pose[c], rig.name(c));
    }
    let pose_svg = out.join("pose.svg");
    picture.write(&pose_svg, true)?;
    write_new(&out.join("rig.json"), &rig.to_json())?;
    let projected: Vec<Vec<[f32; 2]>> = (0..frames)
        .map(|f| (0..n).map(|c| screen[f * n + c].pixel).collect())
        .collect();
    let json = serde_json::json!({ "controllers": rig.names(), "frames": projected });
    write_new(&out.join("projected.json"), &json.to_string())?;
    out!(
        "demo: {} controllers × {frames} frames projected; wrote {}",
        n,
        pose_svg.display()
    );
    print_steps("demo", engine);
    walk_surface(engine, out, &rig, &clip)?;
    hand_trajectory(engine, out, &rig, &clip)?;
    out!(
        "demo: {}; wrote loa_pose.svg",
        crate::pose_cmd::demo(engine, out)?
    );
    out!(
        "demo: {}; wrote pose_lines.svg",
        crate::pose_cmd::demo_lines(engine, out)?
    );
    out!(
        "demo: {}",
        crate::ghosts_cmd::demo(&out.join("ghost_loop.svg"))?
    );
    out!("demo: {}", crate::pose_cmd::demo_ghost(engine, out)?);
    out!("demo: {}", crate::pose_cmd::demo_scene(engine, out)?);
    print_steps("demo", engine);
    crate::select_cmd::run(
        engine,
        &crate::select_cmd::SelectArgs::builtin(out.join("select.svg")),
    )
}

/// Lines of action of the walk: at every 12th frame the bodyline HandL →
/// FootR is fitted by a key line of action (§2.6), and the action surface
/// through those keys (§4.3, kernel 4) gives the line at every frame.
fn walk_surface(
    engine: &mut Engine,
    out: &Path,
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
) -> Result<(), CliError> {
    let bodyline = Bodyline::between(rig, rig.require("HandL")?, rig.require("FootR")?)
        .map_err(|e| CliError::Usage(format!("demo surface: {e}")))?;
    let model =
        |e: croquis_engine::tools::loa::LoaError| CliError::Usage(format!("demo surface: {e}"));
    let key_frames: Vec<f32> = (0..=demo::WALK_FRAMES as usize)
        .step_by(12)
        .map(|f| f as f32)
        .collect();
    let keys = key_loas_from_clip(
        rig,
        clip,
        &demo::camera(),
        &bodyline,
        &key_frames,
        DEFAULT_ALPHA,
    )
    .map_err(model)?;
    let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).map_err(model)?;
    let last = surface.key_frames().last().copied().unwrap_or(0.0);
    let times: Vec<f32> = (0..=last as usize).map(|f| f as f32).collect();
    let lines = surface.evaluate(engine, &times, 32).map_err(model)?;
    lines_picture(
        "Action surface through the walk's key lines of action (HandL to FootR)",
        demo::VIEWPORT,
        &lines,
    )
    .write(&out.join("surface.svg"), true)?;
    let json = serde_json::json!({ "bodyline": bodyline.names(rig), "frames": lines });
    write_new(&out.join("surface.json"), &json.to_string())?;
    out!(
        "demo: {} key LOAs fitted to the walk, {} frames of action surface; wrote surface.svg",
        keys.len(),
        times.len(),
    );
    print_steps("demo", engine);
    Ok(())
}

/// The left hand's trail redrawn higher over frames 4–40 (§5, kernel 1),
/// then the arm carried along by FABRIK at every frame (§5.5, kernel 2),
/// its rotations re-keyed by RDP at 5 %.
fn hand_trajectory(
    engine: &mut Engine,
    out: &Path,
    rig: &croquis_engine::model::rig::Rig,
    clip: &croquis_engine::model::clip::Clip,
) -> Result<(), CliError> {
    let camera = demo::camera();
    let traj = |e: croquis_engine::tools::trajectory::TrajectoryError| {
        CliError::Usage(format!("demo trajectory: {e}"))
    };
    let request = demo::hand_request(rig, clip, &camera).map_err(traj)?;
    let options = FollowOptions {
        rdp_percent: 5.0,
        ..Default::default()
    };
    let done = edit_following(engine, rig, clip, &[], &request, &options).map_err(traj)?;
    let (edit, followed) = (&done.edit, &done.follow);
    let hand = &edit.controllers[0];
    let current = request.current_frame as f32;
    EditPicture {
        title: "Trajectory edit: HandL redrawn higher over frames 4 to 40 (skeletons at frame 4)",
        rig,
        camera: &camera,
        before: &clip.sample(rig, current),
        after: Some(&followed.clip.sample(rig, current)),
        old: &hand.old_trail.pixels(),
        stroke: &hand.stroke,
        new: &hand.new_trail.pixels(),
    }
    .picture()
    .write(&out.join("trajectory.svg"), true)?;
    let mut picture = Picture::new(
        "The arm carried along by FABRIK, every 6th frame: before (grey), after (colour)",
        camera.viewport,
    );
    picture
        .legend(Paint::Before, "before")
        .legend(Paint::After, "after")
        .legend(Paint::Stroke, "stroke");
    for k in (0..hand.targets.len()).step_by(6) {
        let frame = (edit.first_frame + k as i32) as f32;
        picture.skeleton(
            rig.parents(),
            &project(rig, &clip.sample(rig, frame), &camera),
            Paint::Before,
        );
        picture.skeleton(
            rig.parents(),
            &project(rig, &followed.clip.sample(rig, frame), &camera),
            Paint::After,
        );
    }
    picture.line(&hand.stroke, Paint::Stroke, true);
    picture.write(&out.join("arm_follow.svg"), true)?;
    // The edited walk as a glTF any viewer plays (a document built from
    // the demo rig).
    let scene = ImportedScene::generated(rig.clone(), vec![clip.clone()]);
    let options = ExportOptions {
        format: Format::Glb,
        source_clip: 0,
        slot: AnimationSlot::Replace,
    };
    export::write(
        &scene,
        &followed.clip,
        &[],
        &options,
        &out.join("arm_follow.glb"),
    )?;
    let keys: usize = followed.keys.iter().map(|k| k.1).sum();
    out!(
        "demo: HandL trajectory over {} frames; arm follows by FABRIK: hand within {:.2e} m of the stroke, {keys} rotation keys; wrote trajectory.svg, arm_follow.svg, arm_follow.glb",
        hand.targets.len(),
        followed.max_end_error
    );
    print_steps("demo", engine);
    Ok(())
}
