//! `croquis trajectory --scene SCENE.json --character NAME`: the edit made
//! on one character of a scene file while the scene's `contacts` hold the
//! others to it (§3.3, [`edit_with_contacts`]). Writes each character the
//! edit moved as `DIR/<name>_trajectory.<ext>` (its source's format, or
//! `--format`), the camera, and one picture of the whole scene.

use super::{edit_error, edited_of, spec_of, TrajectoryArgs};
use crate::pictures::{project, EditPicture, Paint};
use crate::pose_cmd::write_clip;
use crate::scene_contacts::{character_index, characters, contacts_of, describe};
use crate::select_cmd::load_scene;
use crate::{check_new, print_steps, write_new, CliError};
use croquis_engine::batch::spec::{read_files, EditSpec};
use croquis_engine::export::OutputFormat;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::tools::contact::edit_with_contacts;
use croquis_engine::Engine;
use glam::Vec2;
use std::path::{Path, PathBuf};

/// Runs the scene form of the subcommand.
pub(super) fn run(
    engine: &mut Engine,
    args: &TrajectoryArgs,
    path: &Path,
) -> Result<bool, CliError> {
    let (scene, json, sources) = load_scene(path)?;
    let edited = character_index(&scene, args.character.as_deref().unwrap_or_default())?;
    if args.layer || args.no_follow {
        return Err(CliError::Usage(
            "trajectory --scene carries chains and holds contacts: --layer and --no-follow do not apply"
                .into(),
        ));
    }
    let rig = &scene.characters[edited].rig;
    let clip = &sources[edited].imported.clips[sources[edited].clip];
    let (controllers, chain_base) = edited_of(rig, args)?;
    let spec = spec_of(args, controllers, chain_base)?;
    let mut files =
        read_files(&EditSpec::Trajectory(spec.clone()), Path::new("")).map_err(CliError::Usage)?;
    // The scene's camera is the view the scene is drawn in; without one (and
    // without --camera) the camera frames the edited character.
    if files.camera.is_none() && json.has_camera() {
        files.camera = Some(scene.camera);
    }
    let (request, follow) = spec
        .request(rig, clip, &files)
        .map_err(|e| CliError::Usage(format!("trajectory edit: {e}")))?;
    let follow = follow.unwrap_or_default();
    let contacts = contacts_of(&scene, &json.contacts)?;

    let mut moved = vec![edited];
    moved.extend(contacts.iter().map(|c| c.character));
    moved.sort_unstable();
    moved.dedup();
    let mut clip_paths = Vec::new();
    for &c in &moved {
        let source = &sources[c];
        source.imported.check_editable(source.clip)?;
        let format = match &source.path {
            Some(file) => OutputFormat::resolve(args.format, file),
            None => args.format.unwrap_or(OutputFormat::Json),
        };
        let name = &scene.characters[c].name;
        let file = args
            .out
            .join(format!("{name}_trajectory.{}", format.extension()));
        clip_paths.push((c, format, file));
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
    let camera_path = args.out.join(format!("{stem}_trajectory_camera.json"));
    let svg_path = args.out.join(format!("{stem}_trajectory.svg"));
    let mut outputs: Vec<PathBuf> = clip_paths.iter().map(|(_, _, f)| f.clone()).collect();
    for (_, format, file) in &clip_paths {
        if *format == OutputFormat::Gltf {
            outputs.push(file.with_extension("bin"));
        }
    }
    outputs.extend([camera_path.clone(), svg_path.clone()]);
    if args.png {
        outputs.push(svg_path.with_extension("png"));
    }
    check_new(&outputs)?;

    let characters = characters(&scene, &sources);
    let done = crate::progress::step("solving the edit and its contacts", || {
        edit_with_contacts(engine, &characters, edited, &request, &follow, &contacts)
    })
    .map_err(|e| match e {
        croquis_engine::tools::contact::ContactError::Edit(e) => edit_error(e),
        e => CliError::Usage(format!("trajectory --scene: {e}")),
    })?;
    print_steps("trajectory", engine);

    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Io(args.out.display().to_string(), e))?;
    for (c, format, file) in &clip_paths {
        let Some(solved) = &done.solved[*c] else {
            continue;
        };
        let source = &sources[*c];
        write_clip(&source.imported, &solved.clip, source.clip, *format, file)?;
        let keys: Vec<String> = solved
            .keys
            .iter()
            .map(|&(k, n)| format!("{} {n}", characters[*c].rig.name(k)))
            .collect();
        out!(
            "{}: chain ends within {:.3e} of their targets; rotation keys: {}; wrote {}",
            scene.characters[*c].name,
            solved.max_end_error,
            keys.join(", "),
            file.display()
        );
        if solved.unreached_frames > 0 {
            eprintln!(
                "croquis: {}: at {} frames a target was out of its chain's reach (the chain lies stretched towards it)",
                scene.characters[*c].name, solved.unreached_frames
            );
        }
    }
    for (i, (k, error)) in contacts.iter().zip(&done.contact_error).enumerate() {
        out!(
            "contact {i}: {}: at most {error:.3e} away",
            describe(&scene, k)
        );
    }
    let current = request.current_frame;
    let (lo, hi) = (
        done.edit.first_frame,
        done.edit.first_frame + done.edit.frame_count() as i32 - 1,
    );
    let camera = request.camera.at(current);
    write_new(
        &camera_path,
        &serde_json::to_string_pretty(camera).unwrap_or_default(),
    )?;
    let Some(first) = done.edit.controllers.first() else {
        return Err(CliError::Usage(
            "trajectory --scene: no controller was edited".into(),
        ));
    };
    let stroke_px: Vec<Vec2> = request.stroke.iter().map(StrokeSample::pos).collect();
    let after = |c: usize| {
        let clip = done.solved[c]
            .as_ref()
            .map_or(characters[c].clip, |s| &s.clip);
        clip.sample(characters[c].rig, current as f32)
    };
    let title = format!(
        "trajectory --scene: {} {} redrawn over frames {}..={}, {} contact(s) held (skeletons at frame {current})",
        scene.characters[edited].name,
        rig.name(first.controller),
        lo,
        hi,
        contacts.len()
    );
    let mut picture = EditPicture {
        title: &title,
        rig,
        camera,
        before: &clip.sample(rig, current as f32),
        after: Some(&after(edited)),
        old: &first.old_trail.pixels(),
        stroke: &stroke_px,
        new: &first.new_trail.pixels(),
    }
    .picture();
    for (c, ch) in characters.iter().enumerate().filter(|&(c, _)| c != edited) {
        let parents = ch.rig.parents();
        let before = ch.clip.sample(ch.rig, current as f32);
        picture.skeleton(parents, &project(ch.rig, &before, camera), Paint::Before);
        if done.solved[c].is_some() {
            picture.skeleton(parents, &project(ch.rig, &after(c), camera), Paint::After);
        }
    }
    for k in &contacts {
        let ch = characters[k.character];
        let clip = done.solved[k.character]
            .as_ref()
            .map_or(ch.clip, |s| &s.clip);
        let trail: Vec<Vec2> = (lo..=hi)
            .map(|f| project(ch.rig, &clip.sample(ch.rig, f as f32), camera)[k.controller])
            .collect();
        picture.line(&trail, Paint::NewTrail, true);
    }
    picture.write(&svg_path, args.png)?;
    out!("wrote {} and {}", camera_path.display(), svg_path.display());
    Ok(true)
}
