//! The file every editing command opens: a glTF, BVH, rig or Croquis clip
//! JSON, one of its animations, and an optional rig JSON laid over its
//! skeleton ([`Rig::overlay`]), the same way for every command.

use crate::CliError;
use clap::Args;
use croquis_engine::batch::spec::VIEWPORT;
use croquis_engine::import::{self, ImportOptions, ImportedScene, Up};
use croquis_engine::model::camera::{framing_camera, Camera};
use croquis_engine::model::rig::Rig;
use std::path::{Path, PathBuf};

/// `--clip` and `--rig`, shared by the commands that open a file.
#[derive(Args, Clone, Debug, Default)]
pub(crate) struct InputArgs {
    /// Which animation of the file (0 = the first; `croquis inspect` lists them).
    #[arg(long, default_value_t = 0)]
    pub clip: usize,
    /// A rig JSON whose limbs, separators, flags and FABRIK effectors are
    /// laid over the file's skeleton (`croquis rig export FILE` writes one
    /// to edit).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// The file's up axis, `y` or `z` (a Z-up BVH): turned onto Croquis's
    /// Y up on reading, the file's own axes kept on writing.
    #[arg(long, default_value = "y")]
    pub up: Up,
}

/// Loads `file` with `args.rig` laid over it, and checks `args.clip`.
pub(crate) fn open(file: &Path, args: &InputArgs) -> Result<ImportedScene, CliError> {
    let mut scene = crate::progress::step(&format!("reading {}", file.display()), || {
        import::load(
            file,
            &ImportOptions {
                up: args.up,
                ..ImportOptions::default()
            },
        )
    })?;
    for warning in &scene.warnings {
        eprintln!("warning: {}: {warning}", file.display());
    }
    if let Some(path) = &args.rig {
        let metadata = Rig::from_json_file(path)
            .map_err(|e| CliError::Usage(format!("--rig {}: {e}", path.display())))?;
        scene.rig = scene
            .rig
            .overlay(&metadata)
            .map_err(|e| CliError::Usage(format!("--rig {}: {e}", path.display())))?;
    }
    if args.clip >= scene.clips.len() {
        return Err(CliError::Usage(format!(
            "animation {} of {} does not exist: it has {} animation(s){}",
            args.clip,
            file.display(),
            scene.clips.len(),
            match scene.clips.len() {
                0 => String::new(),
                n => format!(" (0 to {})", n - 1),
            }
        )));
    }
    Ok(scene)
}

/// The camera a stroke on `file` is drawn in when no `--camera` is given:
/// 1280×720 framing the whole animation, the one `croquis inspect FILE
/// --json` prints, so every command reads a stroke the same way.
pub(crate) fn camera(
    camera_file: Option<&Path>,
    scene: &ImportedScene,
    clip: usize,
) -> Result<Camera, CliError> {
    if let Some(path) = camera_file {
        return Camera::from_file(path).map_err(CliError::Usage);
    }
    let clip = &scene.clips[clip];
    let (first, last) = clip.frame_range().unwrap_or((0.0, 0.0));
    Ok(framing_camera(
        &scene.rig,
        clip,
        (first.floor() as i32, last.ceil() as i32),
        VIEWPORT,
    ))
}

/// Writes `camera` as a camera file beside a picture (`X.svg` →
/// `X_camera.json`), so the strokes of a next command can be drawn in it.
pub(crate) fn camera_path(picture: &Path) -> PathBuf {
    let stem = picture
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("picture");
    picture.with_file_name(format!("{stem}_camera.json"))
}
