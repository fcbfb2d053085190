//! `croquis ghosts`: how a character's keyframes are laid out on screen
//! (§6) in either mode, pictured: Rumba's scroll mode (offsets from the
//! current frame) or the loop mode of §8 (keyframes held still, the
//! character looping across them). `--ghost-mode` and `--ghost-offset`
//! are shared with `select FILE` and `pose FILE --ghosts`, so a stroke is
//! read in the layout the picture shows.

use crate::input::{self, InputArgs};
use crate::pictures::{Paint, Picture};
use crate::{check_new, write_new, CliError};
use clap::Args;
use croquis_engine::demo;
use croquis_engine::import::ImportedScene;
use croquis_engine::model::camera::Camera;
use croquis_engine::tools::ghost::{instances_in, Ghost, GhostMode, ScreenSpaceOffset};
use glam::Vec2;
use std::path::{Path, PathBuf};

/// Most flipbook pages one run writes.
const MAX_PAGES: usize = 1000;

/// How ghosts are laid out: shared by `ghosts`, `select` and `pose`.
#[derive(Args, Clone, Debug)]
pub(crate) struct GhostLayout {
    /// Screen offset per frame the ghosts are drawn with, `DX,DY` pixels.
    #[arg(long, value_delimiter = ',', num_args = 2, allow_negative_numbers = true, default_values_t = [4.0, 0.0])]
    pub(crate) ghost_offset: Vec<f32>,
    /// `scroll`: offsets from the current frame, the keyframes move as it
    /// plays (Rumba's); `loop`: keyframes held still, the character (at
    /// the current frame wrapped between the first and last ghost) walks
    /// across them (§8).
    #[arg(long, value_enum, default_value_t = ModeArg::Scroll)]
    pub(crate) ghost_mode: ModeArg,
}

impl Default for GhostLayout {
    fn default() -> Self {
        Self {
            ghost_offset: vec![4.0, 0.0],
            ghost_mode: ModeArg::Scroll,
        }
    }
}

impl GhostLayout {
    /// The offset as the engine takes it.
    pub(crate) fn offset(&self) -> ScreenSpaceOffset {
        ScreenSpaceOffset {
            per_frame: Vec2::new(self.ghost_offset[0], self.ghost_offset[1]),
        }
    }

    /// The mode as the engine takes it.
    pub(crate) fn mode(&self) -> GhostMode {
        match self.ghost_mode {
            ModeArg::Scroll => GhostMode::Scroll,
            ModeArg::Loop => GhostMode::Loop,
        }
    }
}

/// `--ghost-mode` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ModeArg {
    /// Offsets from the current frame.
    Scroll,
    /// Keyframes held still, the character looping across them.
    Loop,
}

/// Arguments of `croquis ghosts`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  croquis ghosts --ghost-mode loop --svg loop.svg         # the demo walk, keys 0,12,24,36,48\n  \
croquis ghosts walk.bvh --ghosts 20,40,60 --ghost-mode loop --at 20,30,50 --svg g.svg --flipbook pages/\n\n\
In loop mode --at are display times: the character shows each wrapped between the\n\
first and last ghost, drawn at its own offset from the first ghost."
)]
pub(crate) struct GhostsArgs {
    /// A glTF, BVH or Croquis JSON file (default: the demo walk).
    file: Option<PathBuf>,
    #[command(flatten)]
    input: InputArgs,
    /// Ghost (keyframe) frames, e.g. `20,40,60` (default for the demo:
    /// 0,12,24,36,48).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    ghosts: Vec<f32>,
    #[command(flatten)]
    layout: GhostLayout,
    /// Current frames (display times in loop mode) the character is drawn
    /// at, e.g. `4,10,16` (default: four spread over the ghosts' span).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    at: Vec<f32>,
    /// Camera JSON (default: the demo's, or FILE's framing camera).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Where to write the picture (never overwritten).
    #[arg(long)]
    svg: PathBuf,
    /// Also write the picture as PNG (same name, .png).
    #[arg(long)]
    png: bool,
    /// Also write one page per whole frame of the loop (first ghost to
    /// last) into this folder, `ghosts_0000.svg`, …: a flipbook of what a
    /// host shows as the character plays.
    #[arg(long)]
    flipbook: Option<PathBuf>,
}

/// Runs the tool; returns the printed summary.
pub(crate) fn run(args: &GhostsArgs) -> Result<String, CliError> {
    let (scene, camera, ghosts) = subject(args)?;
    if let Some(f) = ghosts.iter().chain(&args.at).find(|f| !f.is_finite()) {
        return Err(CliError::Usage(format!("ghosts: {f} is not a frame")));
    }
    let first = ghosts.iter().copied().fold(f32::INFINITY, f32::min);
    let last = ghosts.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let (rig, clip) = (&scene.rig, &scene.clips[args.input.clip]);
    let (mode, offset) = (args.layout.mode(), args.layout.offset());
    // Scroll mode draws the character in place whatever the frame: one
    // current frame by default; loop mode walks it across the ghosts.
    let spread = if mode == GhostMode::Loop { 4 } else { 1 };
    let at = match args.at.as_slice() {
        [] => (0..spread)
            .map(|k| first + (last - first) * (k as f32 + 0.5) / 4.0)
            .collect(),
        given => given.to_vec(),
    };
    // Counted before anything is allocated: huge frames would ask for
    // billions of pages.
    let count = (f64::from(last.floor()) - f64::from(first.ceil())).max(0.0);
    if args.flipbook.is_some() && count > MAX_PAGES as f64 {
        return Err(CliError::Usage(format!(
            "--flipbook: {count} pages (the ghosts span {first}..{last}); at most {MAX_PAGES}"
        )));
    }
    let pages: Vec<f32> = match &args.flipbook {
        Some(_) => (0..count as usize)
            .map(|k| first.ceil() + k as f32)
            .collect(),
        None => Vec::new(),
    };
    let page_path = |k: usize| {
        args.flipbook
            .as_ref()
            .map(|d| d.join(format!("ghosts_{k:04}.svg")))
    };
    let mut outputs = vec![args.svg.clone(), input::camera_path(&args.svg)];
    if args.png {
        outputs.push(args.svg.with_extension("png"));
    }
    outputs.extend((0..pages.len()).filter_map(page_path));
    check_new(&outputs)?;

    let title = match mode {
        GhostMode::Scroll => "ghosts, scroll mode: offsets from the current frame",
        GhostMode::Loop => "ghosts, loop mode: keyframes held, the character loops across them",
    };
    let mut picture = Picture::new(title, camera.viewport);
    picture
        .legend(Paint::Ghost, "ghosts (keyframes)")
        .legend(Paint::After, "the character at each current frame");
    let views: Vec<Vec<Ghost>> = at
        .iter()
        .map(|&t| instances_in(mode, rig, clip, t, &ghosts, offset))
        .collect();
    // In scroll mode each current frame moves the ghosts: draw those of
    // the first only, so the picture shows one layout.
    for g in views.first().into_iter().flat_map(|v| v.iter().skip(1)) {
        draw(
            &mut picture,
            rig.parents(),
            &camera,
            g,
            Paint::Ghost,
            &format!("{}", g.frame),
        );
    }
    for (t, v) in at.iter().zip(&views) {
        let label = match mode {
            GhostMode::Scroll => format!("current {t}"),
            GhostMode::Loop => format!("t {t}: frame {}", v[0].frame),
        };
        draw(
            &mut picture,
            rig.parents(),
            &camera,
            &v[0],
            Paint::After,
            &label,
        );
    }
    picture.write(&args.svg, args.png)?;
    write_new(
        &input::camera_path(&args.svg),
        &serde_json::to_string_pretty(&camera).unwrap_or_default(),
    )?;
    if let Some(dir) = &args.flipbook {
        std::fs::create_dir_all(dir).map_err(|e| CliError::Io(dir.display().to_string(), e))?;
        for (k, &t) in pages.iter().enumerate() {
            let v = instances_in(mode, rig, clip, t, &ghosts, offset);
            let mut page = Picture::new(&format!("{title} (t {t})"), camera.viewport);
            for g in v.iter().skip(1) {
                draw(
                    &mut page,
                    rig.parents(),
                    &camera,
                    g,
                    Paint::Ghost,
                    &format!("{}", g.frame),
                );
            }
            draw(
                &mut page,
                rig.parents(),
                &camera,
                &v[0],
                Paint::After,
                &format!("frame {}", v[0].frame),
            );
            if let Some(path) = page_path(k) {
                page.write(&path, false)?;
            }
        }
    }
    let shown: Vec<String> = at
        .iter()
        .zip(&views)
        .map(|(t, v)| {
            format!(
                "{t} -> frame {} at {:?} px",
                v[0].frame,
                v[0].offset.to_array()
            )
        })
        .collect();
    let mut summary = format!(
        "{} ghosts ({}), {mode:?} mode; the character: {}; wrote {}",
        ghosts.len(),
        ghosts
            .iter()
            .map(|g| g.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        shown.join(", "),
        args.svg.display()
    );
    if let Some(dir) = &args.flipbook {
        summary += &format!(" and {} pages in {}", pages.len(), dir.display());
    }
    if mode == GhostMode::Loop {
        summary += &format!(
            " (loop: display time t shows frame {}+((t-{first}) mod {}))",
            first,
            last - first
        );
    }
    Ok(summary)
}

/// `croquis demo`'s loop-mode picture: the walk's keys every 12 frames
/// held still, the character at four display times.
pub(crate) fn demo(svg: &Path) -> Result<String, CliError> {
    run(&GhostsArgs {
        file: None,
        input: InputArgs::default(),
        ghosts: Vec::new(),
        layout: GhostLayout {
            ghost_mode: ModeArg::Loop,
            ..GhostLayout::default()
        },
        at: Vec::new(),
        camera: None,
        svg: svg.to_path_buf(),
        png: true,
        flipbook: None,
    })
}

/// The file (or the demo), its camera and the ghost frames.
fn subject(args: &GhostsArgs) -> Result<(ImportedScene, Camera, Vec<f32>), CliError> {
    let Some(file) = &args.file else {
        let (rig, clip) = demo::character();
        let camera = match &args.camera {
            Some(path) => Camera::from_file(path).map_err(CliError::Usage)?,
            None => demo::camera(),
        };
        let ghosts = match args.ghosts.as_slice() {
            [] => vec![0.0, 12.0, 24.0, 36.0, 48.0],
            given => given.to_vec(),
        };
        return Ok((ImportedScene::generated(rig, vec![clip]), camera, ghosts));
    };
    if args.ghosts.is_empty() {
        return Err(CliError::Usage(
            "ghosts FILE: give the keyframes to show, e.g. --ghosts 20,40,60".into(),
        ));
    }
    let scene = input::open(file, &args.input)?;
    let camera = input::camera(args.camera.as_deref(), &scene, args.input.clip)?;
    Ok((scene, camera, args.ghosts.clone()))
}

/// One instance as drawn (projection + its offset), labelled at its root.
fn draw(
    picture: &mut Picture,
    parents: &[Option<usize>],
    camera: &Camera,
    g: &Ghost,
    paint: Paint,
    label: &str,
) {
    let nan = Vec2::splat(f32::NAN);
    let pts: Vec<Vec2> = g.screen(camera).iter().map(|q| q.unwrap_or(nan)).collect();
    picture.skeleton(parents, &pts, paint);
    if let Some(root) = parents.iter().position(Option::is_none) {
        picture.label(pts[root], label);
    }
}
