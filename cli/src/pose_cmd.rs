//! `croquis pose`: pose the demo character (or a rig) with a drawn line of
//! action (§2): the stroke's ends select the bodyline (§2.2), the stroke
//! (optionally replaced by its §2.3.1 cubic fit) poses it in the plane of
//! action, and a picture shows the pose before and after.

mod scene;

use crate::bodyline_arg;
use crate::ghosts_cmd::GhostLayout;
use crate::input::{self, InputArgs};
use crate::pictures::{project, Paint, Picture};
use crate::strokes::{parse_points, stroke_file};
use crate::{check_new, write_new, CliError};
use clap::Args;
use croquis_engine::demo;
use croquis_engine::export::OutputFormat;
use croquis_engine::export::{self, AnimationSlot, ExportOptions};
use croquis_engine::import::{croquis_json, ImportedScene};
use croquis_engine::kernels::project::project_point;
use croquis_engine::model::camera::Camera;
use croquis_engine::model::clip::Clip;
use croquis_engine::model::pose::Pose;
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::bodyline::EndSet;
use croquis_engine::tools::ghost::instances_in;
use croquis_engine::tools::ghost_pose::{pose_ghost, GhostView};
use croquis_engine::tools::hold::Holds;
use croquis_engine::tools::loa::CubicBez2;
use croquis_engine::tools::pose_steps::{PoseSteps, Step};
use croquis_engine::tools::posing::{LoaPoseOptions, Mapping, RootTranslation};
use croquis_engine::tools::sketch_pose::SketchOptions;
use croquis_engine::Engine;
use glam::Vec2;
use std::path::{Path, PathBuf};

/// Arguments of `croquis pose`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  croquis pose --svg pose.svg                      # the demo walk\n  \
croquis pose walk.bvh --frame 100 --stroke-file loa.json --svg pose.svg\n                                                   # writes pose.bvh, keyed at 100\n  \
croquis pose walk.bvh --frame 100 --bodyline line.json --stroke-file loa.json --svg pose.svg\n                                                   # the bodyline `croquis select --save-bodyline` chose\n  \
croquis pose --scene dance.json --mode sync --stroke-file loa.json --svg dance.svg\n                                                   # every character of the scene on one line\n\n\
Strokes are pixels in the camera (--camera, else the framing camera that\n`croquis inspect FILE --json` prints); it is written beside the picture (pose_camera.json)."
)]
pub(crate) struct PoseArgs {
    /// A glTF, BVH or Croquis JSON file to pose (default: the demo walk).
    file: Option<PathBuf>,
    #[command(flatten)]
    input: InputArgs,
    /// The bodyline to pose, `START..END` or a file from `croquis select
    /// --save-bodyline` (default: the one the stroke's ends select, §2.2).
    #[arg(long)]
    bodyline: Option<String>,
    /// The line of action as `x,y x,y ...` pixels in the camera's view
    /// (default for the demo: a C-curve from the left foot, leaning right).
    /// Give it again for a second line posed after the first (§8: what the
    /// first posed stays posed, see --no-keep).
    #[arg(long, allow_hyphen_values = true)]
    stroke: Vec<String>,
    /// The line of action from a JSON file: `[[x, y], ...]` pixels; again
    /// for each further line.
    #[arg(long, conflicts_with = "stroke")]
    stroke_file: Vec<PathBuf>,
    /// Controllers to keep where they are, e.g. `HandR,Head` (§8); none may
    /// be on a bodyline being posed.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["scene", "ghosts"])]
    pin: Vec<String>,
    /// Limbs whose IK constraint is on (§2.4.2), `fabrik_effectors` names
    /// or `all`: each keeps its hand or foot where it was (a planted foot),
    /// a posed limb bending in the line's plane.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["scene", "ghosts"])]
    ik: Vec<String>,
    /// With several lines: pose each one freely instead of keeping what the
    /// earlier lines posed.
    #[arg(long)]
    no_keep: bool,
    /// Camera JSON the stroke was drawn through (default: the demo's, or
    /// for FILE the one `croquis inspect FILE --json` prints).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Replace the stroke by the cubic Bézier that fits it (§2.3.1).
    #[arg(long)]
    fit: bool,
    /// Squash & stretch (controllers whose `stretch` flag is set).
    #[arg(long)]
    stretch: bool,
    /// Keep the root in place.
    #[arg(long)]
    in_place: bool,
    /// Lay the bodyline on the line itself: controllers spaced along it by
    /// their bones' lengths, from its start (default: at the same fraction
    /// of its length, the report's mapping, which matches the shape).
    #[arg(long)]
    on_line: bool,
    /// Ghost (keyframe) frames drawn beside --frame, e.g. `8,16,24` (§6):
    /// the stroke poses the ghost it is drawn on (or --ghost), keyed at that
    /// ghost's frame only.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, conflicts_with_all = ["scene", "bodyline"])]
    ghosts: Vec<f32>,
    /// Which ghost to pose: 1 = the first of --ghosts (default: the one the
    /// stroke is drawn on).
    #[arg(long, requires = "ghosts")]
    ghost: Option<usize>,
    /// Also key the posed bodyline at every later ghost (§6 propagation).
    #[arg(long, requires = "ghosts")]
    propagate: bool,
    #[command(flatten)]
    layout: GhostLayout,
    /// A scene JSON of several characters (docs/select.md) posed together
    /// by one stroke, at the scene's current frame (see --mode); its
    /// `contacts` on at that frame hold (docs/contacts.md).
    #[arg(long, conflicts_with_all = ["file", "bodyline"])]
    scene: Option<PathBuf>,
    /// With --scene: `sync`, every character's same bodyline follows the
    /// whole line moved to that character (a dance); `shared`, the line is
    /// cut and each character follows its own piece (several --stroke:
    /// each stroke is a piece).
    #[arg(long, value_enum, requires = "scene", default_value_t = SceneMode::Sync)]
    mode: SceneMode,
    /// With --mode sync: use the line where it was drawn for every
    /// character, the roots carrying each bodyline onto it (they snap
    /// together), instead of moving the line to each character.
    #[arg(long, requires = "scene")]
    snap: bool,
    /// Two-cans twist: start and end angles in degrees, e.g. `0,45`.
    #[arg(long, allow_hyphen_values = true)]
    twist: Option<String>,
    /// Any controller may end the bodyline, not only maximal ends.
    #[arg(long)]
    all: bool,
    /// Frame to pose (and key).
    #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
    frame: f32,
    /// Where to write the picture (never overwritten).
    #[arg(long)]
    svg: PathBuf,
    /// Also write the picture as PNG (same name, .png).
    #[arg(long)]
    png: bool,
    /// Also write the clip with the pose keyed at --frame, next to the
    /// picture (same name, this format's extension); for FILE, always
    /// written, by default in FILE's format: glb, gltf, bvh or json.
    #[arg(long)]
    format: Option<OutputFormat>,
}

/// `--mode` of `pose --scene`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum SceneMode {
    /// One bodyline per character, each on the whole line (§3.2.2).
    Sync,
    /// One piece of the line per character (§3.2.3).
    Shared,
}

/// The default stroke: a "C" from the left foot leaning right, as long as
/// the projected foot-to-head bodyline, so the whole body arches.
fn default_stroke(rig: &Rig, pose: &Pose, camera: &Camera) -> Result<Vec<Vec2>, CliError> {
    let cam = camera.to_gpu();
    let w = pose.world_positions(rig);
    let px = |c: usize| Vec2::from(project_point(&cam, w[c]).pixel);
    let (foot, head) = (rig.require("FootL")?, rig.require("Head")?);
    let path = rig.path(foot, head).unwrap_or_default();
    let length: f32 = path.windows(2).map(|p| px(p[0]).distance(px(p[1]))).sum();
    let a = px(foot);
    let up = Vec2::new(0.3, -1.0).normalize();
    let b = a + up * length * 0.9;
    let side = up.perp() * length * 0.2;
    let c = CubicBez2 {
        p0: a,
        p1: a.lerp(b, 0.33) + side,
        p2: a.lerp(b, 0.66) + side,
        p3: b,
    };
    Ok(c.flatten(32))
}

/// What is posed: the scene, its animation, the camera, and where the
/// keyed clip goes (format) when it is written.
struct Subject {
    scene: ImportedScene,
    clip: usize,
    camera: Camera,
    format: Option<OutputFormat>,
}

fn subject(args: &PoseArgs) -> Result<Subject, CliError> {
    let Some(file) = &args.file else {
        let (rig, clip) = demo::character();
        let camera = match &args.camera {
            Some(path) => Camera::from_file(path).map_err(CliError::Usage)?,
            None => demo::camera(),
        };
        return Ok(Subject {
            scene: ImportedScene::generated(rig, vec![clip]),
            clip: 0,
            camera,
            format: args.format,
        });
    };
    let scene = input::open(file, &args.input)?;
    let camera = input::camera(args.camera.as_deref(), &scene, args.input.clip)?;
    Ok(Subject {
        clip: args.input.clip,
        camera,
        format: Some(OutputFormat::resolve(args.format, file)),
        scene,
    })
}

/// Runs the tool; returns the printed summary.
pub(crate) fn run(engine: &mut Engine, args: &PoseArgs) -> Result<String, CliError> {
    if let Some(path) = &args.scene {
        return scene::run(engine, args, path);
    }
    if !args.frame.is_finite() {
        return Err(CliError::Usage(format!(
            "--frame {} is not a number",
            args.frame
        )));
    }
    let Subject {
        scene,
        clip: clip_index,
        camera,
        format,
    } = subject(args)?;
    let (rig, clip) = (&scene.rig, &scene.clips[clip_index]);
    let pose = clip.sample(rig, args.frame);
    let mut lines = given_strokes(&args.stroke, &args.stroke_file)?;
    if lines.is_empty() {
        if args.file.is_some() {
            return Err(CliError::Usage(
                "pose FILE: draw the line of action with --stroke \"x,y x,y ...\" or --stroke-file S.json \
                 (pixels in the camera `croquis inspect FILE --json` prints)"
                    .into(),
            ));
        }
        lines.push(default_stroke(rig, &pose, &camera)?);
    }
    let usage = |e: &dyn std::fmt::Display| CliError::Usage(format!("pose: {e}"));
    let ends = if args.all {
        EndSet::All
    } else {
        EndSet::Maximal
    };
    let twist = match &args.twist {
        Some(t) => {
            let usage = || {
                CliError::Usage(format!(
                    "--twist {t}: give `start,end` in degrees, e.g. `--twist 0,45`"
                ))
            };
            let p = parse_points(t).map_err(|_| usage())?;
            let [a] = p.as_slice() else {
                return Err(usage());
            };
            Some([a.x.to_radians(), a.y.to_radians()])
        }
        None => None,
    };
    let options = SketchOptions {
        fit: args.fit,
        ends,
        pose: LoaPoseOptions {
            squash_stretch: args.stretch,
            root: if args.in_place {
                RootTranslation::None
            } else {
                RootTranslation::Starts
            },
            lock_axis: None,
            twist,
            mapping: mapping(args),
        },
    };
    if !args.ghosts.is_empty() {
        let view = GhostView {
            rig,
            clip,
            camera: &camera,
            current: args.frame,
            ghost_frames: &args.ghosts,
            offset: args.layout.offset(),
            mode: args.layout.mode(),
        };
        let [points] = lines.as_slice() else {
            return Err(CliError::Usage(
                "pose --ghosts poses one line of action; give one --stroke".into(),
            ));
        };
        return ghost_run(
            engine, args, &scene, clip_index, &view, points, &options, format,
        );
    }
    let holds = holds(rig, args)?;
    let first_bodyline = match &args.bodyline {
        Some(spec) => Some(bodyline_arg::parse(rig, spec)?),
        None => None,
    };
    let mut steps = PoseSteps::new(pose.clone());
    steps.keep_posed = !args.no_keep;
    let mut done = Vec::with_capacity(lines.len());
    for (k, points) in lines.iter().enumerate() {
        let bodyline = if k == 0 {
            first_bodyline.as_ref()
        } else {
            None
        };
        let step = steps
            .step(engine, rig, &camera, points, bodyline, &options, &holds)
            .map_err(|e| usage(&format!("line {}: {e}", k + 1)))?;
        done.push(step);
    }
    let clip_path = format.map(|f| (f, args.svg.with_extension(f.extension())));
    let clip_files: Vec<&Path> = clip_path.iter().map(|(_, p)| p.as_path()).collect();
    claim_outputs(args, &clip_files, &camera)?;
    steps_picture(
        &format!("pose: line of action at frame {}", args.frame),
        rig,
        &pose,
        steps.pose(),
        &camera,
        &done,
    )
    .write(&args.svg, args.png)?;
    let mut report: Vec<String> = done.iter().map(|s| step_summary(rig, s)).collect();
    if let Some((format, path)) = clip_path {
        let mut walk = clip.clone();
        let channels = walk
            .key_pose(rig, args.frame, steps.pose())
            .map_err(|e| usage(&e))?;
        write_clip(&scene, &walk, clip_index, format, &path)?;
        report.push(format!(
            "keyed {channels} channels at frame {}: wrote {}",
            args.frame,
            path.display()
        ));
    }
    Ok(report.join("\n"))
}

/// `--on-line` as the pose tool's mapping.
fn mapping(args: &PoseArgs) -> Mapping {
    if args.on_line {
        Mapping::OnLine
    } else {
        Mapping::ArcLength
    }
}

/// The lines of action given, in order.
fn given_strokes(texts: &[String], files: &[PathBuf]) -> Result<Vec<Vec<Vec2>>, CliError> {
    let from_text = texts.iter().map(|t| parse_points(t));
    let from_files = files.iter().map(|f| stroke_file(f));
    from_text.chain(from_files).collect()
}

/// `--pin` and `--ik` read against the rig.
fn holds(rig: &Rig, args: &PoseArgs) -> Result<Holds, CliError> {
    let pins = args
        .pin
        .iter()
        .map(|name| rig.require(name).map_err(CliError::from))
        .collect::<Result<Vec<_>, _>>()?;
    let ik_limbs = match args.ik.as_slice() {
        [all] if all == "all" => Holds::all_ik(rig),
        limbs => limbs.to_vec(),
    };
    if !args.ik.is_empty() && ik_limbs.is_empty() {
        return Err(CliError::Usage(
            "--ik all: the rig declares no limb with an ik_controller; give --rig R.json \
             with fabrik_effectors (`croquis rig export FILE` writes one to edit)"
                .into(),
        ));
    }
    Ok(Holds {
        pins,
        ik_limbs,
        soft_pins: Vec::new(),
    })
}

/// One printed line per posed line of action.
fn step_summary(rig: &Rig, step: &Step) -> String {
    let posed: Vec<String> = step
        .posed
        .iter()
        .map(|b| b.names(rig).join(" -> "))
        .collect();
    let mut line = format!(
        "posed bodyline {} ({} sub-bodylines) with a {}-point line of action",
        step.bodyline.names(rig).join(" -> "),
        step.bodyline.sub_bodylines().len(),
        step.loa.len(),
    );
    if step.posed.len() != 1 || step.posed[0] != step.bodyline {
        line += &format!(
            " (posed only {}: the rest was posed by an earlier line)",
            posed.join(" and ")
        );
    }
    for h in step.held.iter().filter(|h| h.moved()) {
        let why = match &h.limb {
            Some(limb) => format!("{limb} IK"),
            None => "pin".to_string(),
        };
        let name = rig.name(h.controller);
        line += &match (h.kept, h.reached) {
            (true, true) => format!("; held {name} ({why}) within {:.1e}", h.distance),
            (true, false) => format!(
                "; {name} ({why}) out of its chain's reach: left {:.3} away",
                h.distance
            ),
            (false, _) => format!(
                "; could not hold {name} ({why}): {:.3} away, its parent is posed",
                h.distance
            ),
        };
    }
    line += "; IK handles: ";
    line += &match step.ik.is_empty() {
        true => "none (the rig JSON declares no fabrik_effectors)".to_string(),
        false => step
            .ik
            .iter()
            .map(|h| h.ik_controller.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    };
    line
}

/// Checks that none of the files a pose writes exists (the picture, its
/// PNG with `--png`, its camera, each clip and a glTF clip's `.bin`), so
/// nothing is written when one would be refused, then writes the camera;
/// returns the camera's path.
fn claim_outputs(args: &PoseArgs, clips: &[&Path], camera: &Camera) -> Result<PathBuf, CliError> {
    let camera_path = input::camera_path(&args.svg);
    let mut all = vec![args.svg.clone(), camera_path.clone()];
    if args.png {
        all.push(args.svg.with_extension("png"));
    }
    all.extend(
        clips
            .iter()
            .flat_map(|f| [f.to_path_buf(), f.with_extension("bin")]),
    );
    check_new(&all)?;
    // The picture's folder may be new, as `trajectory --out` may.
    if let Some(dir) = args.svg.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError::Io(dir.display().to_string(), e))?;
    }
    write_new(
        &camera_path,
        &serde_json::to_string_pretty(camera).unwrap_or_default(),
    )?;
    Ok(camera_path)
}

/// Writes `clip` (an edit of animation `source_clip` of `scene`) to `path`
/// in `format`: into the source file's glTF or BVH, or as a Croquis clip.
pub(crate) fn write_clip(
    scene: &ImportedScene,
    clip: &Clip,
    source_clip: usize,
    format: OutputFormat,
    path: &Path,
) -> Result<(), CliError> {
    match format.export() {
        Some(format) => {
            let options = ExportOptions {
                format,
                source_clip,
                slot: AnimationSlot::Replace,
            };
            export::write(scene, clip, &[], &options, path)?;
            Ok(())
        }
        None => write_new(path, &croquis_json::clip_file(&scene.rig, clip)),
    }
}

/// [`picture`] for every line posed, with the held controllers marked.
fn steps_picture(
    title: &str,
    rig: &Rig,
    before: &Pose,
    after: &Pose,
    camera: &Camera,
    steps: &[Step],
) -> Picture {
    let Some((first, rest)) = steps.split_first() else {
        return picture(title, rig, before, after, camera, &[], &[]);
    };
    let chain = |s: &Step| -> Vec<usize> {
        s.posed
            .iter()
            .flat_map(|b| b.controllers().iter().copied())
            .collect()
    };
    let mut p = picture(title, rig, before, after, camera, &first.loa, &chain(first));
    let now = project(rig, after, camera);
    for s in rest {
        for b in &s.posed {
            let line: Vec<Vec2> = b.controllers().iter().map(|&c| now[c]).collect();
            p.line(&line, Paint::Bodyline, false);
        }
        p.line(&s.loa, Paint::Stroke, true);
    }
    let held: Vec<Vec2> = steps
        .iter()
        .flat_map(|s| {
            s.held
                .iter()
                .filter(|h| h.kept && h.reached)
                .map(|h| now[h.controller])
        })
        .collect();
    if !held.is_empty() {
        p.legend(Paint::Key, "held (pin, IK constraint)");
        p.dots(&held, Paint::Key);
    }
    p
}

/// Before (grey), after (colour, bodyline in red) and the line of action.
pub(crate) fn picture(
    title: &str,
    rig: &Rig,
    before: &Pose,
    after: &Pose,
    camera: &Camera,
    loa: &[Vec2],
    chain: &[usize],
) -> Picture {
    let mut p = Picture::new(title, camera.viewport);
    p.legend(Paint::Before, "before")
        .legend(Paint::After, "after")
        .legend(Paint::Bodyline, "posed bodyline")
        .legend(Paint::Stroke, "line of action (drawn start to end)");
    p.skeleton(rig.parents(), &project(rig, before, camera), Paint::Before);
    let now = project(rig, after, camera);
    p.skeleton(rig.parents(), &now, Paint::After);
    let line: Vec<Vec2> = chain.iter().map(|&c| now[c]).collect();
    p.line(&line, Paint::Bodyline, false);
    p.line(loa, Paint::Stroke, true);
    for &c in [chain.first(), chain.last()].into_iter().flatten() {
        p.label(now[c], rig.name(c));
    }
    p
}

/// `croquis demo`'s posing step.
pub(crate) fn demo(engine: &mut Engine, out: &Path) -> Result<String, CliError> {
    run(engine, &demo_args(out.join("loa_pose.svg")))
}

/// `croquis demo`'s two-line pose (§2.4.2, §8): the spine first, then the
/// left arm from the hand to the head; the right foot's IK constraint on
/// and the root in place, so the right foot stays planted, the spine stays
/// as the first line left it and the arm follows the second line.
pub(crate) fn demo_lines(engine: &mut Engine, out: &Path) -> Result<String, CliError> {
    let (rig, clip) = demo::character();
    let pose = clip.sample(&rig, 6.0);
    let camera = demo::camera();
    let cam = camera.to_gpu();
    let w = pose.world_positions(&rig);
    let px = |name: &str| -> Result<Vec2, CliError> {
        Ok(Vec2::from(project_point(&cam, w[rig.require(name)?]).pixel))
    };
    let mut args = demo_args(out.join("pose_lines.svg"));
    args.fit = false;
    args.in_place = true;
    args.ik = vec!["LegR".into()];
    args.stroke = vec![
        bowed(px("FootL")?, px("Head")?, 0.15),
        bowed(px("HandL")?, px("Head")?, -0.2),
    ];
    run(engine, &args)
}

/// `croquis demo`'s ghost pose (§6): ghosts every 12 frames beside frame
/// 0, a foot-to-head line drawn on the second ghost poses it at frame 24.
pub(crate) fn demo_ghost(engine: &mut Engine, out: &Path) -> Result<String, CliError> {
    let (rig, clip) = demo::character();
    let camera = demo::camera();
    let mut args = demo_args(out.join("ghost_pose.svg"));
    args.frame = 0.0;
    args.ghosts = vec![12.0, 24.0, 36.0];
    let shown = instances_in(
        args.layout.mode(),
        &rig,
        &clip,
        0.0,
        &args.ghosts,
        args.layout.offset(),
    );
    let drawn = shown[2].screen(&camera);
    let at = |name: &str| -> Result<Vec2, CliError> {
        drawn[rig.require(name)?]
            .ok_or_else(|| CliError::Usage(format!("{name} is behind the camera")))
    };
    args.stroke = vec![bowed(at("FootL")?, at("Head")?, 0.15)];
    run(engine, &args)
}

/// `croquis demo`'s sync scene pose (§3.2.2): three demo characters, one
/// line drawn on the middle one's left arm poses every left arm, each on
/// the line itself (`--on-line`).
pub(crate) fn demo_scene(engine: &mut Engine, out: &Path) -> Result<String, CliError> {
    let places = [-1.2f32, 0.0, 1.2];
    let scene = serde_json::json!({"characters": places.iter().enumerate().map(|(k, x)| serde_json::json!(
        {"name": format!("d{k}"), "source": "demo", "translation": [x, 0, 0]})).collect::<Vec<_>>()});
    let path = out.join("scene_pose_scene.json");
    write_new(&path, &scene.to_string())?;
    // The middle character stands at the origin, as `demo::character`.
    let (rig, clip) = demo::character();
    let cam = demo::camera().to_gpu();
    let w = clip.sample(&rig, 0.0).world_positions(&rig);
    let px = |name: &str| -> Result<Vec2, CliError> {
        Ok(Vec2::from(project_point(&cam, w[rig.require(name)?]).pixel))
    };
    let mut args = demo_args(out.join("scene_pose.svg"));
    args.scene = Some(path);
    args.all = true;
    args.on_line = true;
    args.stroke = vec![bowed(px("ShoulderL")?, px("HandL")?, 0.15)];
    run(engine, &args)
}

/// `x,y x,y …` of a line from `a` to `b` bowed sideways by `bow` of its
/// length at the middle: the demo's drawn strokes.
fn bowed(a: Vec2, b: Vec2, bow: f32) -> String {
    (0..=20)
        .map(|i| {
            let t = i as f32 / 20.0;
            let p = a.lerp(b, t) + (b - a).perp() * bow * 4.0 * t * (1.0 - t);
            format!("{:.2},{:.2}", p.x, p.y)
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The demo's pose arguments, writing the picture to `svg`.
fn demo_args(svg: PathBuf) -> PoseArgs {
    PoseArgs {
        file: None,
        input: InputArgs::default(),
        bodyline: None,
        stroke: Vec::new(),
        stroke_file: Vec::new(),
        pin: Vec::new(),
        ik: Vec::new(),
        no_keep: false,
        camera: None,
        fit: true,
        stretch: false,
        in_place: false,
        on_line: false,
        ghosts: Vec::new(),
        ghost: None,
        propagate: false,
        layout: GhostLayout::default(),
        scene: None,
        mode: SceneMode::Sync,
        snap: false,
        twist: None,
        all: false,
        frame: 6.0,
        svg,
        png: true,
        format: None,
    }
}

/// `pose FILE --ghosts`: the stroke poses a ghost (§6), keyed at its frame
/// (and, with --propagate, at the later ghosts).
#[allow(clippy::too_many_arguments)]
fn ghost_run(
    engine: &mut Engine,
    args: &PoseArgs,
    scene: &ImportedScene,
    clip_index: usize,
    view: &GhostView<'_>,
    points: &[Vec2],
    options: &SketchOptions,
    format: Option<OutputFormat>,
) -> Result<String, CliError> {
    if let Some(f) = args.ghosts.iter().find(|f| !f.is_finite()) {
        return Err(CliError::Usage(format!("--ghosts: {f} is not a frame")));
    }
    let done = pose_ghost(engine, view, args.ghost, points, options, args.propagate)
        .map_err(|e| CliError::Usage(format!("pose: {e}")))?;
    let clip_path = format.map(|f| (f, args.svg.with_extension(f.extension())));
    let clip_files: Vec<&Path> = clip_path.iter().map(|(_, p)| p.as_path()).collect();
    claim_outputs(args, &clip_files, view.camera)?;
    let rig = view.rig;
    let mut p = Picture::new(
        &format!(
            "pose: ghost {} (frame {}) posed by drawing on it",
            done.ghost, done.frame
        ),
        view.camera.viewport,
    );
    p.legend(Paint::Ghost, "ghosts and the current frame")
        .legend(Paint::After, "the posed ghost, after")
        .legend(Paint::Bodyline, "posed bodyline")
        .legend(Paint::Stroke, "line of action");
    let all = instances_in(
        view.mode,
        rig,
        view.clip,
        view.current,
        view.ghost_frames,
        view.offset,
    );
    let nan = Vec2::splat(f32::NAN);
    for g in &all {
        let pts: Vec<Vec2> = g
            .screen(view.camera)
            .iter()
            .map(|q| q.unwrap_or(nan))
            .collect();
        p.skeleton(rig.parents(), &pts, Paint::Ghost);
        if let Some(&root) = rig.roots().first() {
            p.label(pts[root], &format!("{}", g.frame));
        }
    }
    let offset = all[done.ghost].offset;
    let now: Vec<Vec2> = project(rig, &done.posed.pose, view.camera)
        .iter()
        .map(|q| *q + offset)
        .collect();
    p.skeleton(rig.parents(), &now, Paint::After);
    let line: Vec<Vec2> = done
        .bodyline
        .controllers()
        .iter()
        .map(|&c| now[c])
        .collect();
    p.line(&line, Paint::Bodyline, false);
    p.line(&done.loa, Paint::Stroke, true);
    p.write(&args.svg, args.png)?;
    let mut wrote = String::new();
    if let Some((format, path)) = clip_path {
        write_clip(scene, &done.clip, clip_index, format, &path)?;
        wrote = format!(": wrote {}", path.display());
    }
    Ok(format!(
        "posed ghost {} (frame {}), bodyline {}; keyed at frame(s) {:?}{wrote}",
        done.ghost,
        done.frame,
        done.bodyline.names(rig).join(" -> "),
        done.keyed_frames
    ))
}
