//! `croquis pose --scene SCENE.json`: one stroke poses the scene's
//! characters (§3.2.2–3.2.3), and the scene's contacts that are on at its
//! current frame hold their characters to the posed ones (§3.3,
//! [`hold_contacts_in_pose`]). Each character the pose or a contact moved
//! is keyed at that frame and written beside the picture.

use super::{claim_outputs, given_strokes, mapping, write_clip, PoseArgs, SceneMode};
use crate::pictures::{project, Paint, Picture};
use crate::scene_contacts::{characters, contacts_of, describe};
use crate::select_cmd::load_scene;
use crate::CliError;
use croquis_engine::export::OutputFormat;
use croquis_engine::model::pose::Pose;
use croquis_engine::tools::bodyline::EndSet;
use croquis_engine::tools::contact_pose::hold_contacts_in_pose;
use croquis_engine::tools::posing::{LoaPoseOptions, RootTranslation};
use croquis_engine::tools::scene_pose::{
    pose_scene, pose_scene_strokes, CharacterPose, ScenePoseMode,
};
use croquis_engine::tools::select::Scene;
use croquis_engine::Engine;
use glam::Vec2;
use std::path::{Path, PathBuf};

/// Runs the scene form of the subcommand.
pub(super) fn run(engine: &mut Engine, args: &PoseArgs, path: &Path) -> Result<String, CliError> {
    let (scene, json, sources) = load_scene(path)?;
    let frame = json.current_frame;
    let contacts = contacts_of(&scene, &json.contacts)?;
    let given = given_strokes(&args.stroke, &args.stroke_file)?;
    let strokes: Vec<Vec<Vec2>> = match given.as_slice() {
        [] => json
            .strokes
            .iter()
            .map(|s| s.iter().map(|&p| Vec2::from(p)).collect())
            .collect(),
        _ => given.clone(),
    };
    let points = match (given.as_slice(), json.strokes.first()) {
        ([one], _) => one.clone(),
        ([], Some(s)) => s.iter().map(|&p| Vec2::from(p)).collect(),
        ([], None) => {
            return Err(CliError::Usage(format!(
                "pose --scene: draw the line with --stroke or --stroke-file (or give {} `strokes`)",
                path.display()
            )))
        }
        _ if args.mode == SceneMode::Shared => strokes[0].clone(),
        _ => {
            return Err(CliError::Usage(
                "pose --scene --mode sync poses one line of action; give one --stroke \
                 (several strokes are pieces of a shared pose)"
                    .into(),
            ))
        }
    };
    let poses: Vec<Pose> = sources
        .iter()
        .map(|s| s.imported.clips[s.clip].sample(&s.imported.rig, frame))
        .collect();
    let mode = match args.mode {
        SceneMode::Sync => ScenePoseMode::Sync,
        SceneMode::Shared => ScenePoseMode::Shared,
    };
    let root = match (args.in_place, args.mode, args.snap) {
        (true, _, _) | (false, SceneMode::Sync, false) => RootTranslation::None,
        _ => RootTranslation::Starts,
    };
    let options = LoaPoseOptions {
        squash_stretch: args.stretch,
        root,
        mapping: mapping(args),
        ..LoaPoseOptions::default()
    };
    let ends = if args.all {
        EndSet::All
    } else {
        EndSet::Maximal
    };
    let posed = match (mode, strokes.len()) {
        (ScenePoseMode::Shared, n) if n > 1 => {
            pose_scene_strokes(engine, &scene, &poses, &strokes, ends, &options)
        }
        _ => pose_scene(engine, &scene, &poses, &points, mode, ends, &options),
    }
    .map_err(|e| CliError::Usage(format!("pose --scene: {e}")))?;

    let characters = characters(&scene, &sources);
    let mut now = poses;
    for p in &posed {
        now[p.character] = p.posed.pose.clone();
    }
    let held = hold_contacts_in_pose(engine, &characters, now, frame, &contacts)
        .map_err(|e| CliError::Usage(format!("pose --scene: {e}")))?;
    let written: Vec<usize> = (0..scene.characters.len())
        .filter(|&c| held.moved[c] || posed.iter().any(|p| p.character == c))
        .collect();

    let stem = args
        .svg
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("pose");
    let outputs: Vec<(usize, OutputFormat, PathBuf)> = written
        .iter()
        .map(|&c| {
            let source = &sources[c];
            let format = match &source.path {
                Some(file) => OutputFormat::resolve(args.format, file),
                None => args.format.unwrap_or(OutputFormat::Json),
            };
            let name = &scene.characters[c].name;
            let file = args
                .svg
                .with_file_name(format!("{stem}_{name}.{}", format.extension()));
            Ok((c, format, file))
        })
        .collect::<Result<_, CliError>>()?;
    let clip_files: Vec<&Path> = outputs.iter().map(|(_, _, f)| f.as_path()).collect();
    let camera_path = claim_outputs(args, &clip_files, &scene.camera)?;

    let mut lines = Vec::new();
    for (c, format, file) in &outputs {
        let source = &sources[*c];
        let mut clip = source.imported.clips[source.clip].clone();
        let keyed = clip
            .key_pose(&source.imported.rig, frame, &held.poses[*c])
            .map_err(|e| CliError::Usage(format!("pose --scene: {e}")))?;
        write_clip(&source.imported, &clip, source.clip, *format, file)?;
        let ch = &scene.characters[*c];
        let what = match posed.iter().find(|p| p.character == *c) {
            Some(p) => format!("bodyline {} posed", p.bodyline.names(&ch.rig).join(" -> ")),
            None => "held by its contacts".into(),
        };
        lines.push(format!(
            "{}: {what}, {keyed} channels keyed at frame {frame}: wrote {}",
            ch.name,
            file.display()
        ));
    }
    for (i, (k, error)) in contacts.iter().zip(&held.contact_error).enumerate() {
        lines.push(match error {
            Some(e) => format!("contact {i}: {}: {e:.3e} away", describe(&scene, k)),
            None => format!("contact {i}: {}: off at frame {frame}", describe(&scene, k)),
        });
    }
    for &(c, controller) in &held.out_of_reach {
        let ch = &scene.characters[c];
        eprintln!(
            "croquis: {} {}: its contact is out of its chain's reach (the chain lies stretched towards it)",
            ch.name,
            ch.rig.name(controller)
        );
    }
    let after: Vec<(usize, &Pose)> = written.iter().map(|&c| (c, &held.poses[c])).collect();
    scene_picture(&scene, &posed, &after, args.mode).write(&args.svg, args.png)?;
    lines.push(format!(
        "wrote {} and {}",
        args.svg.display(),
        camera_path.display()
    ));
    Ok(lines.join("\n"))
}

/// Every character before (grey) and, when posed or held, after
/// (colour), with each posed bodyline and the line (or piece) it was
/// posed with.
fn scene_picture(
    scene: &Scene,
    posed: &[CharacterPose],
    after: &[(usize, &Pose)],
    mode: SceneMode,
) -> Picture {
    let title = match mode {
        SceneMode::Sync => "pose --scene, sync: every character's bodyline on the line",
        SceneMode::Shared => "pose --scene, shared: each character on its piece of the line",
    };
    let mut p = Picture::new(title, scene.camera.viewport);
    p.legend(Paint::Before, "before")
        .legend(Paint::After, "after")
        .legend(Paint::Bodyline, "posed bodyline")
        .legend(Paint::Stroke, "line of action");
    let nan = Vec2::splat(f32::NAN);
    for ch in &scene.characters {
        let before: Vec<Vec2> = ch.instances[0]
            .screen(&scene.camera)
            .iter()
            .map(|q| q.unwrap_or(nan))
            .collect();
        p.skeleton(ch.rig.parents(), &before, Paint::Before);
        if let Some(&root) = ch.rig.roots().first() {
            p.label(before[root], &ch.name);
        }
    }
    for &(c, pose) in after {
        let rig = &scene.characters[c].rig;
        let now = project(rig, pose, &scene.camera);
        p.skeleton(rig.parents(), &now, Paint::After);
        if let Some(posed) = posed.iter().find(|q| q.character == c) {
            let line: Vec<Vec2> = posed
                .bodyline
                .controllers()
                .iter()
                .map(|&k| now[k])
                .collect();
            p.line(&line, Paint::Bodyline, false);
            p.line(&posed.loa, Paint::Stroke, true);
        }
    }
    p
}
