//! `croquis select`: which character, ghost and bodyline a stroke means
//! (report §2.2, §3.1, §3.2.1, §6), printed, and drawn to an SVG with the
//! characters, their ghosts, the stroke(s) and each chosen bodyline with an
//! arrow giving its direction (§7.1). The scene format is in
//! `docs/select.md`; without `--scene` a built-in one is used (the demo
//! character three times, with two ghosts each).

use crate::bodyline_arg::{self, PickJson};
use crate::ghosts_cmd::GhostLayout;
use crate::input::{self, InputArgs};
use crate::pictures::{Paint, Picture};
use crate::strokes::{parse_points, stroke_file};
use crate::{check_new, write_new, CliError};
use clap::{Args, ValueEnum};
use croquis_engine::import::ImportedScene;
use croquis_engine::model::camera::Camera;
use croquis_engine::model::stroke::Stroke;
use croquis_engine::tools::bodyline::{EndSet, SelectError};
use croquis_engine::tools::ghost::{instances, instances_in, ScreenSpaceOffset};
use croquis_engine::tools::select::{self, Pick, Scene, SceneCharacter};
use croquis_engine::Engine;
use glam::{Mat4, Vec2, Vec3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// How the stroke(s) select.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub(crate) enum SelectMode {
    /// §3.1/§6: one stroke, the best character × ghost.
    #[default]
    Pick,
    /// §3.2.1: one stroke cut into one piece per character.
    Split,
    /// §3.2.1 multi-stroke: one bodyline per stroke.
    Strokes,
}

/// Arguments of `croquis select`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  croquis select --svg select.svg                  # the built-in three-character scene\n  \
croquis select walk.bvh --frame 40 --ghosts 60,80 --stroke-file s.json --svg sel.svg \\\n      --save-bodyline line.json                     # then: croquis pose walk.bvh --bodyline line.json ...\n  \
croquis select --scene scene.json --mode split --svg sel.svg\n\n\
Strokes are pixels in the camera written beside the picture (sel_camera.json); for\n\
FILE without --camera it is the one `croquis inspect FILE --json` prints."
)]
pub(crate) struct SelectArgs {
    /// A glTF, BVH or Croquis JSON character to select on (one character;
    /// several characters go in a --scene).
    #[arg(conflicts_with = "scene")]
    file: Option<PathBuf>,
    #[command(flatten)]
    input: InputArgs,
    /// The current frame of FILE (default: its first frame).
    #[arg(long, allow_negative_numbers = true)]
    frame: Option<f32>,
    /// Ghost (keyframe) frames of FILE shown beside it, e.g. `20,40`.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    ghosts: Vec<f32>,
    #[command(flatten)]
    layout: GhostLayout,
    /// Camera JSON the strokes are drawn in (FILE only; default: the file's
    /// framing camera).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Scene JSON (docs/select.md); default: the built-in scene.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// A stroke as `x,y x,y ...` pixels; repeat for several strokes.
    /// Overrides the scene's strokes.
    #[arg(long, allow_hyphen_values = true)]
    stroke: Vec<String>,
    /// A stroke from a JSON file, `[[x, y], ...]` pixels; repeatable.
    #[arg(long, conflicts_with = "stroke")]
    stroke_file: Vec<PathBuf>,
    /// Also write the selected bodylines to this JSON, for `pose`,
    /// `trajectory` and `surface --bodyline FILE` (never overwritten).
    #[arg(long)]
    save_bodyline: Option<PathBuf>,
    /// Selection mode (default: the scene's, else `pick`).
    #[arg(long, value_enum)]
    mode: Option<SelectMode>,
    /// Allow any bodyline (ends on any controller), not only maximal ones.
    #[arg(long)]
    all: bool,
    /// Where to write the picture (never overwritten).
    #[arg(long)]
    svg: PathBuf,
    /// Also write the picture as PNG (same name, .png).
    #[arg(long)]
    png: bool,
}

impl SelectArgs {
    /// The built-in scene and stroke, drawn to `svg` (used by `croquis demo`).
    pub(crate) fn builtin(svg: PathBuf) -> Self {
        Self {
            file: None,
            input: InputArgs::default(),
            frame: None,
            ghosts: Vec::new(),
            layout: GhostLayout::default(),
            camera: None,
            scene: None,
            stroke: Vec::new(),
            stroke_file: Vec::new(),
            save_bodyline: None,
            mode: None,
            all: false,
            svg,
            png: true,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraJson {
    eye: [f32; 3],
    target: [f32; 3],
    #[serde(default = "default_fov")]
    fov_y_deg: f32,
    #[serde(default = "default_viewport")]
    viewport: [f32; 2],
}

fn default_fov() -> f32 {
    40.0
}

fn default_viewport() -> [f32; 2] {
    croquis_engine::demo::VIEWPORT.to_array()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CharacterJson {
    name: String,
    /// `"demo"` or a `.glb`/`.gltf`/`.bvh` path (relative to the scene file).
    source: String,
    #[serde(default)]
    clip: usize,
    /// A rig JSON laid over the source's skeleton (relative to the scene file).
    rig: Option<String>,
    /// The source's up axis (`y` or `z`), as `--up`.
    #[serde(default)]
    up: croquis_engine::import::Up,
    #[serde(default)]
    translation: [f32; 3],
    #[serde(default = "one")]
    scale: f32,
}

fn one() -> f32 {
    1.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SceneJson {
    camera: Option<CameraJson>,
    #[serde(default)]
    pub(crate) current_frame: f32,
    #[serde(default)]
    ghost_frames: Vec<f32>,
    offset_per_frame: Option<[f32; 2]>,
    characters: Vec<CharacterJson>,
    #[serde(default)]
    pub(crate) strokes: Vec<Vec<[f32; 2]>>,
    mode: Option<SelectMode>,
    #[serde(default)]
    all: bool,
    /// Held by `trajectory --scene` (docs/contacts.md).
    #[serde(default)]
    pub(crate) contacts: Vec<croquis_engine::tools::contact_spec::ContactSpec<String>>,
}

impl SceneJson {
    /// Whether the file gives its camera (else the demo camera is used).
    pub(crate) fn has_camera(&self) -> bool {
        self.camera.is_some()
    }
}

fn select_error(e: SelectError) -> CliError {
    CliError::Usage(format!("selection failed: {e}"))
}

/// A character's file as loaded, before it is placed in the scene: what
/// a tool keys and writes back.
pub(crate) struct SourceFile {
    /// The imported file (the demo's for `"demo"`).
    pub imported: ImportedScene,
    /// Which animation the scene shows.
    pub clip: usize,
    /// The file (`None` for the demo).
    pub path: Option<PathBuf>,
}

/// Reads a scene file: the scene, its JSON, and each character's source.
pub(crate) fn load_scene(path: &Path) -> Result<(Scene, SceneJson, Vec<SourceFile>), CliError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| CliError::Io(path.display().to_string(), e))?;
    let json: SceneJson =
        serde_json::from_str(&text).map_err(|e| CliError::Json(path.display().to_string(), e))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let offset = json
        .offset_per_frame
        .map_or_else(ScreenSpaceOffset::default, |o| ScreenSpaceOffset {
            per_frame: Vec2::from(o),
        });
    let mut characters = Vec::new();
    let mut sources = Vec::new();
    for c in &json.characters {
        let source = if c.source == "demo" {
            let (rig, clip) = croquis_engine::demo::character();
            SourceFile {
                imported: ImportedScene::generated(rig, vec![clip]),
                clip: 0,
                path: None,
            }
        } else {
            let input = InputArgs {
                clip: c.clip,
                rig: c.rig.as_ref().map(|r| base.join(r)),
                up: c.up,
            };
            let file = base.join(&c.source);
            let imported = input::open(&file, &input)
                .map_err(|e| CliError::Usage(format!("character `{}`: {e}", c.name)))?;
            SourceFile {
                imported,
                clip: c.clip,
                path: Some(file),
            }
        };
        let mut rig = source.imported.rig.clone();
        let clip = &source.imported.clips[source.clip];
        let place = Mat4::from_translation(Vec3::from(c.translation))
            * Mat4::from_scale(Vec3::splat(c.scale));
        rig.set_root_parent(place * rig.root_parent());
        let instances = instances(&rig, clip, json.current_frame, &json.ghost_frames, offset);
        characters.push(SceneCharacter {
            name: c.name.clone(),
            rig,
            instances,
        });
        sources.push(source);
    }
    let camera = match &json.camera {
        Some(c) => Camera::look_at(
            Vec3::from(c.eye),
            Vec3::from(c.target),
            c.fov_y_deg.to_radians(),
            Vec2::from(c.viewport),
        ),
        None => croquis_engine::demo::camera(),
    };
    Ok((Scene { camera, characters }, json, sources))
}

/// One character from a user's file at `--frame`, with its `--ghosts`.
fn file_scene(file: &Path, args: &SelectArgs) -> Result<Scene, CliError> {
    let scene = input::open(file, &args.input)?;
    let clip = &scene.clips[args.input.clip];
    let current = match args.frame {
        Some(f) if !f.is_finite() => {
            return Err(CliError::Usage(format!("--frame {f} is not a number")))
        }
        Some(f) => f,
        None => clip.frame_range().map_or(0.0, |r| r.0),
    };
    if let Some(g) = args.ghosts.iter().find(|g| !g.is_finite()) {
        return Err(CliError::Usage(format!("--ghosts: {g} is not a frame")));
    }
    let camera = input::camera(args.camera.as_deref(), &scene, args.input.clip)?;
    let instances = instances_in(
        args.layout.mode(),
        &scene.rig,
        clip,
        current,
        &args.ghosts,
        args.layout.offset(),
    );
    let name = file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("character")
        .to_string();
    Ok(Scene {
        camera,
        characters: vec![SceneCharacter {
            name,
            rig: scene.rig,
            instances,
        }],
    })
}

/// The built-in scene: three demo characters, ghosts at frames 12 and 24,
/// and a stroke from the middle character's frame-12 ghost's left foot to
/// its right hand.
fn builtin() -> (Scene, Vec<Vec<Vec2>>) {
    let scene =
        croquis_engine::demo::scene(3, 1.2, 0.0, &[12.0, 24.0], ScreenSpaceOffset::default());
    let ch = &scene.characters[1];
    let drawn = ch.instances[1].screen(&scene.camera);
    let at = |n: &str| {
        ch.rig
            .index_of(n)
            .and_then(|i| drawn[i])
            .unwrap_or(Vec2::ZERO)
    };
    let (a, b) = (
        at("FootL") + Vec2::new(6.0, 4.0),
        at("HandR") + Vec2::new(-5.0, 3.0),
    );
    let bend = 0.5 * (a + b) + (b - a).perp() * 0.15;
    let stroke = (0..=16)
        .map(|i| {
            let t = i as f32 / 16.0;
            a.lerp(bend, t).lerp(bend.lerp(b, t), t)
        })
        .collect();
    (scene, vec![stroke])
}

/// Runs `croquis select`; returns whether something was selected.
pub(crate) fn run(engine: &mut Engine, args: &SelectArgs) -> Result<bool, CliError> {
    let (scene, file_strokes, file_mode, file_all) = match &args.scene {
        Some(path) => {
            let (scene, json, _) = load_scene(path)?;
            let strokes = json
                .strokes
                .iter()
                .map(|s| s.iter().map(|&p| Vec2::from(p)).collect())
                .collect();
            (scene, strokes, json.mode, json.all)
        }
        None => match &args.file {
            Some(file) => (file_scene(file, args)?, Vec::new(), None, false),
            None => {
                let (scene, strokes) = builtin();
                (scene, strokes, None, false)
            }
        },
    };
    let points: Vec<Vec<Vec2>> = if !args.stroke.is_empty() {
        args.stroke
            .iter()
            .map(|s| parse_points(s))
            .collect::<Result<_, _>>()?
    } else if !args.stroke_file.is_empty() {
        args.stroke_file
            .iter()
            .map(|p| stroke_file(p))
            .collect::<Result<_, _>>()?
    } else {
        file_strokes
    };
    let strokes: Vec<Stroke> = points
        .iter()
        .map(|p| Stroke::from_points(p).map_err(|e| select_error(e.into())))
        .collect::<Result<_, _>>()?;
    let mode = args.mode.or(file_mode).unwrap_or_default();
    let set = if args.all || file_all {
        EndSet::All
    } else {
        EndSet::Maximal
    };
    let first = strokes.first().ok_or_else(|| {
        CliError::Usage("no stroke: give --stroke or a scene with strokes".into())
    })?;
    let picks = match mode {
        SelectMode::Pick => {
            vec![select::pick(engine, &scene, first, set).map_err(select_error)?]
        }
        SelectMode::Split => {
            select::select_one_stroke(engine, &scene, first, set).map_err(select_error)?
        }
        SelectMode::Strokes => {
            select::select_strokes(engine, &scene, &strokes, set).map_err(select_error)?
        }
    };
    crate::print_steps("select", engine);
    out!(
        "{} characters, {} instances each at most, mode {mode:?}, {set:?} bodylines",
        scene.characters.len(),
        scene
            .characters
            .iter()
            .map(|c| c.instances.len())
            .max()
            .unwrap_or(0)
    );
    for p in &picks {
        let ch = &scene.characters[p.character];
        let inst = &ch.instances[p.ghost];
        let what = if p.ghost == 0 {
            format!("current frame {}", inst.frame)
        } else {
            format!(
                "ghost #{} (frame {}, offset {:?} px)",
                p.ghost,
                inst.frame,
                inst.offset.to_array()
            )
        };
        out!(
            "piece {}: character `{}` (#{}), {what}, score {:.2} px",
            p.piece,
            ch.name,
            p.character,
            p.selection.score
        );
        let names = p.selection.bodyline.names(&ch.rig);
        out!("  bodyline: {}", names.join(" -> "));
        if let (Some(a), Some(b)) = (names.first(), names.last()) {
            out!("  for pose/trajectory/surface: --bodyline {a}..{b}");
        }
        for (k, s) in p.selection.bodyline.sub_bodylines().iter().enumerate() {
            let names: Vec<&str> = s.controllers.iter().map(|&c| ch.rig.name(c)).collect();
            out!(
                "  sub-bodyline {k} ({:?}): {}",
                s.direction,
                names.join(" -> ")
            );
        }
    }
    if picks.is_empty() {
        out!("nothing selected: no character shows a controller in front of the camera");
    }
    let camera_path = input::camera_path(&args.svg);
    let mut outputs = vec![args.svg.clone(), camera_path.clone()];
    outputs.extend(args.save_bodyline.clone());
    if args.png {
        outputs.push(args.svg.with_extension("png"));
    }
    check_new(&outputs)?;
    draw(&scene, &points, &picks).write(&args.svg, args.png)?;
    write_new(
        &camera_path,
        &serde_json::to_string_pretty(&scene.camera).unwrap_or_default(),
    )?;
    out!("wrote {} and {}", args.svg.display(), camera_path.display());
    if let Some(path) = &args.save_bodyline {
        let saved = picks
            .iter()
            .map(|p| {
                let ch = &scene.characters[p.character];
                PickJson {
                    character: ch.name.clone(),
                    frame: ch.instances[p.ghost].frame,
                    ghost: p.ghost,
                    score: p.selection.score,
                    bodyline: p
                        .selection
                        .bodyline
                        .names(&ch.rig)
                        .iter()
                        .map(|n| n.to_string())
                        .collect(),
                }
            })
            .collect();
        bodyline_arg::save(path, saved)?;
        out!("wrote {}", path.display());
    }
    Ok(!picks.is_empty())
}

/// The characters (current frame dark, ghosts light), the strokes, and
/// each chosen bodyline in red with an arrow giving its direction (§7.1).
fn draw(scene: &Scene, strokes: &[Vec<Vec2>], picks: &[Pick]) -> Picture {
    let mut p = Picture::new("select: what each stroke picks", scene.camera.viewport);
    p.legend(Paint::After, "character (current frame)")
        .legend(Paint::Ghost, "ghost")
        .legend(Paint::Stroke, "stroke")
        .legend(Paint::Bodyline, "selected bodyline (arrow: its direction)");
    let nan = Vec2::splat(f32::NAN);
    for ch in &scene.characters {
        // Ghosts first, the current frame on top.
        for (g, inst) in ch.instances.iter().enumerate().rev() {
            let pts: Vec<Vec2> = inst
                .screen(&scene.camera)
                .iter()
                .map(|p| p.unwrap_or(nan))
                .collect();
            let paint = if g == 0 { Paint::After } else { Paint::Ghost };
            p.skeleton(ch.rig.parents(), &pts, paint);
            if let Some(&root) = ch.rig.roots().first() {
                let name = match g {
                    0 => ch.name.clone(),
                    _ => format!("{} @{}", ch.name, inst.frame),
                };
                p.label(pts[root], &name);
            }
        }
    }
    for s in strokes {
        p.line(s, Paint::Stroke, false);
    }
    for pick in picks {
        let ch = &scene.characters[pick.character];
        let pts = ch.instances[pick.ghost].screen(&scene.camera);
        let line: Vec<Vec2> = pick
            .selection
            .bodyline
            .controllers()
            .iter()
            .filter_map(|&c| pts[c])
            .collect();
        p.line(&line, Paint::Bodyline, true);
        p.dots(&line[..line.len().min(1)], Paint::Bodyline);
    }
    p
}
