//! `croquis demo --out DIR`: the built-in demo character through the engine.
//!
//! Projects every controller at every frame of the walk cycle with the
//! projection kernel (frames × controllers in one batch, on whatever backend
//! the engine picked) and draws what a host would show.

use crate::pictures::{edit_svg, figure_svg};
use crate::svg::{Style, Svg};
use crate::{check_new, print_steps, write_new, CliError};
use croquis_engine::demo;
use croquis_engine::export::{self, AnimationSlot, ExportOptions, Format};
use croquis_engine::import::ImportedScene;
use croquis_engine::kernels::project::Project;
use croquis_engine::layout::{ProjectItem, ProjectParams, ScreenPoint};
use croquis_engine::model::stroke::Stroke;
use croquis_engine::tools::loa::{CubicBez2, KeyCurve, KeyLoa, DEFAULT_ALPHA};
use croquis_engine::tools::surface::ActionSurface;
use croquis_engine::tools::trajectory::{edit_following, FollowOptions};
use croquis_engine::{Engine, Runner};
use glam::Vec2;
use std::path::Path;

/// Every file the demo writes, checked before the first is written.
const OUTPUTS: [&str; 10] = [
    "pose.svg",
    "rig.json",
    "projected.json",
    "surface.svg",
    "surface.json",
    "trajectory.svg",
    "arm_follow.svg",
    "arm_follow.glb",
    "loa_pose.svg",
    "select.svg",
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

    let mut svg = Svg::new(demo::VIEWPORT.x, demo::VIEWPORT.y);
    svg.background("#fbfaf7");
    for f in (0..frames).step_by(8).skip(1) {
        let ghost: Vec<Vec2> = (0..n).map(|c| at(f, c)).collect();
        svg.skeleton(
            rig.parents(),
            &ghost,
            &Style::stroke("#c8c3b8", 1.5),
            &Style::fill("#c8c3b8"),
            2.0,
        );
    }
    for name in ["HandL", "HandR", "FootL", "FootR"] {
        let c = rig.require(name)?;
        let trail: Vec<Vec2> = (0..frames).map(|f| at(f, c)).collect();
        svg.polyline(&trail, &Style::stroke("#e07a5f", 1.5));
    }
    let pose: Vec<Vec2> = (0..n).map(|c| at(0, c)).collect();
    svg.skeleton(
        rig.parents(),
        &pose,
        &Style::stroke("#3d405b", 3.0),
        &Style::fill("#3d405b"),
        4.0,
    );
    for (c, p) in pose.iter().enumerate() {
        svg.text(*p + Vec2::new(6.0, -6.0), rig.name(c), 10.0, "#3d405b");
    }
    svg.text(
        Vec2::new(12.0, 24.0),
        "Croquis demo: walk cycle, frame 0, ghosts every 8 frames, hand/foot trails",
        14.0,
        "#3d405b",
    );
    let pose_svg = out.join("pose.svg");
    write_new(&pose_svg, &svg.finish())?;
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
    walk_surface(engine, out, &rig, frames, &at)?;
    hand_trajectory(engine, out, &rig, &clip)?;
    out!(
        "demo: {}; wrote loa_pose.svg",
        crate::pose_cmd::demo(engine, out)?
    );
    print_steps("demo", engine);
    crate::select_cmd::run(
        engine,
        &crate::select_cmd::SelectArgs::builtin(out.join("select.svg")),
    )
}

/// Lines of action of the walk: at every 12th frame the projected bodyline
/// HandL → FootR is turned into a key LOA (§2.6), and the action surface
/// through those keys (§4.3, kernel 4) gives the line at every frame.
fn walk_surface(
    engine: &mut Engine,
    out: &Path,
    rig: &croquis_engine::model::rig::Rig,
    frames: usize,
    at: &dyn Fn(usize, usize) -> Vec2,
) -> Result<(), CliError> {
    let bodyline = rig
        .path(rig.require("HandL")?, rig.require("FootR")?)
        .unwrap_or_default();
    let model =
        |e: croquis_engine::tools::loa::LoaError| CliError::Usage(format!("demo surface: {e}"));
    let mut keys = Vec::new();
    let mut worst = 0.0f32;
    for f in (0..frames).step_by(12) {
        let points: Vec<Vec2> = bodyline.iter().map(|&c| at(f, c)).collect();
        let fit = CubicBez2::fit(&points, DEFAULT_ALPHA).map_err(model)?;
        if let Ok(stroke) = Stroke::from_points(&points) {
            worst = worst.max(fit.max_deviation(&stroke));
        }
        keys.push(KeyLoa {
            frame: f as f32,
            curve: KeyCurve::Bezier(fit),
            intermediate: None,
        });
    }
    let surface = ActionSurface::new(&keys, DEFAULT_ALPHA).map_err(model)?;
    let last = surface.key_frames().last().copied().unwrap_or(0.0);
    let times: Vec<f32> = (0..=last as usize).map(|f| f as f32).collect();
    let lines = surface.evaluate(engine, &times, 32).map_err(model)?;
    write_new(&out.join("surface.svg"), &figure_svg(&lines))?;
    let json = serde_json::json!({ "bodyline": bodyline.iter().map(|&c| rig.name(c)).collect::<Vec<_>>(), "frames": lines });
    write_new(&out.join("surface.json"), &json.to_string())?;
    out!(
        "demo: {} key LOAs fitted to the walk (max deviation {worst:.1} px), {} frames of action surface; wrote surface.svg",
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
    write_new(
        &out.join("trajectory.svg"),
        &edit_svg(
            camera.viewport,
            &hand.old_trail.pixels(),
            &hand.stroke,
            &hand.new_trail.pixels(),
        ),
    )?;
    let mut svg = Svg::new(demo::VIEWPORT.x, demo::VIEWPORT.y);
    svg.background("#fbfaf7");
    for (k, target) in hand.targets.iter().enumerate().step_by(6) {
        let world = followed
            .clip
            .sample(rig, (edit.first_frame + k as i32) as f32)
            .world_positions(rig);
        let px: Vec<Vec2> = world
            .iter()
            .map(|p| Vec2::from(camera.world_to_screen(*p).pixel))
            .collect();
        svg.skeleton(
            rig.parents(),
            &px,
            &Style::stroke("#3d405b", 1.5),
            &Style::fill("#3d405b"),
            2.5,
        );
        let t = Vec2::from(camera.world_to_screen(*target).pixel);
        svg.circle(t, 5.0, &Style::stroke("#e07a5f", 1.5));
    }
    svg.polyline(&hand.stroke, &Style::stroke("#e07a5f", 2.0));
    svg.text(
        Vec2::new(12.0, 24.0),
        "Trajectory edit of HandL, arm carried by FABRIK (every 6th frame)",
        14.0,
        "#3d405b",
    );
    write_new(&out.join("arm_follow.svg"), &svg.finish())?;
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
