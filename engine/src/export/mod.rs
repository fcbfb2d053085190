//! Exporters: an edited clip written back in the format it came from.
//!
//! - **glTF** (`.glb`, or `.gltf` + `.bin`): the source document with the
//!   edited animation in place of its source animation, or beside it
//!   ([`AnimationSlot::New`]); see [`gltf`] for what survives and how keys
//!   are written.
//! - **BVH**: the source's joints and channels, values recomputed from the
//!   clip; see [`bvh`].
//!
//! Either format is written from any scene: a BVH scene to glTF gets a
//! document built from its rig, a glTF scene to BVH gets a channel layout
//! built from its rig. Layers are baked onto the clip first (neither
//! format has layers); [`Exported::notes`] says so, and says what a format
//! could not hold.
//!
//! Files are written by [`write_new`]: never over an existing file, never
//! half-written.

pub mod bvh;
mod file;
pub mod gltf;

pub use file::{create_folders_inside, write_new};

use crate::import::ImportedScene;
use crate::model::clip::{Clip, Layer};
use crate::model::error::ModelError;
use std::path::{Path, PathBuf};

/// An output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Binary glTF: one file.
    Glb,
    /// glTF JSON with its buffer in a `.bin` beside it.
    Gltf,
    /// Biovision hierarchy.
    Bvh,
}

impl Format {
    /// The format a path's extension names (`.glb`, `.gltf`, `.bvh`).
    pub fn from_path(path: &Path) -> Option<Self> {
        OutputFormat::of_path(path)?.export()
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        OutputFormat::from(self).extension()
    }
}

/// What an edit writes: a file the exporters write, or the edited clip
/// as Croquis JSON. The CLI's `--format`, a manifest's `format` and the
/// hosts' exports all read it through [`EXTENSIONS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputFormat {
    /// Binary glTF: one file.
    Glb,
    /// glTF JSON with its buffer in a `.bin` beside it.
    Gltf,
    /// Biovision hierarchy.
    Bvh,
    /// Croquis JSON: the clip, its layers and the edit records, lossless.
    Json,
}

/// The one table from file extensions (lower case, no dot) to formats.
pub const EXTENSIONS: [(&str, OutputFormat); 4] = [
    ("glb", OutputFormat::Glb),
    ("gltf", OutputFormat::Gltf),
    ("bvh", OutputFormat::Bvh),
    ("json", OutputFormat::Json),
];

impl OutputFormat {
    /// The format a path's extension names (any case).
    pub fn of_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        EXTENSIONS.iter().find(|(e, _)| *e == ext).map(|&(_, f)| f)
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        EXTENSIONS
            .iter()
            .find(|(_, f)| *f == self)
            .map_or("json", |(e, _)| e)
    }

    /// The exporter's format (`None` for Croquis JSON).
    pub fn export(self) -> Option<Format> {
        match self {
            Self::Glb => Some(Format::Glb),
            Self::Gltf => Some(Format::Gltf),
            Self::Bvh => Some(Format::Bvh),
            Self::Json => None,
        }
    }

    /// `format`, else the format of `input`'s own file (Croquis JSON for
    /// an input the exporters do not write, such as a rig JSON).
    pub fn resolve(format: Option<Self>, input: &Path) -> Self {
        format
            .or_else(|| Format::from_path(input).map(Self::from))
            .unwrap_or(Self::Json)
    }
}

impl From<Format> for OutputFormat {
    fn from(format: Format) -> Self {
        match format {
            Format::Glb => Self::Glb,
            Format::Gltf => Self::Gltf,
            Format::Bvh => Self::Bvh,
        }
    }
}

impl std::str::FromStr for OutputFormat {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        EXTENSIONS
            .iter()
            .find(|(e, _)| *e == text)
            .map(|&(_, f)| f)
            .ok_or_else(|| format!("format `{text}` is not one of glb, gltf, bvh, json"))
    }
}

/// Where the edited animation goes in a glTF document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AnimationSlot {
    /// In place of the clip's source animation, under its name (a scene
    /// without one gets a new animation named after the clip).
    Replace,
    /// A new animation with this name, beside the original.
    New(String),
}

/// What an export needs besides the scene and the clip.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExportOptions {
    /// The output format.
    pub format: Format,
    /// Index of the clip's source animation in the scene (glTF: the
    /// animation it replaces).
    pub source_clip: usize,
    /// Where the edited animation goes (glTF only).
    pub slot: AnimationSlot,
}

/// An encoded export: the main file and, for `.gltf`, its buffer file.
#[derive(Clone, Debug)]
pub struct Encoded {
    /// The bytes of the main file.
    pub main: Vec<u8>,
    /// `(file name, bytes)` of the buffer file a `.gltf` refers to.
    pub companion: Option<(String, Vec<u8>)>,
    /// What the format could not hold, or what was done to fit it.
    pub notes: Vec<String>,
}

/// The files an export wrote.
#[derive(Clone, Debug)]
pub struct Exported {
    /// Paths written, main file first.
    pub files: Vec<PathBuf>,
    /// See [`Encoded::notes`].
    pub notes: Vec<String>,
}

/// What an export can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The clip is not for the scene's rig.
    #[error("the clip's rig is not the scene's: {0}")]
    RigMismatch(String),
    /// The scene or clip cannot be exported as asked.
    #[error("{0}")]
    Unsupported(String),
    /// Two keys land on the same time in seconds.
    #[error("controller `{controller}`: keys at frames {a} and {b} are the same time in seconds")]
    KeyTimes {
        /// Controller name.
        controller: String,
        /// First frame.
        a: f32,
        /// Second frame.
        b: f32,
    },
    /// The model refused a value (baking layers, a source check).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A file could not be written (or exists already).
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

/// Encodes `clip` (with `layers` baked on) for `scene` in memory;
/// `buffer_name` is the `.bin` file name a `.gltf` refers to.
pub fn encode(
    scene: &ImportedScene,
    clip: &Clip,
    layers: &[Layer],
    options: &ExportOptions,
    buffer_name: &str,
) -> Result<Encoded, ExportError> {
    if scene.rig.len()
        < clip
            .tracks
            .iter()
            .rposition(|t| !t.is_empty())
            .map_or(0, |i| i + 1)
    {
        return Err(ExportError::RigMismatch(format!(
            "the clip animates {} controllers, the rig has {}",
            clip.tracks.len(),
            scene.rig.len()
        )));
    }
    let mut notes = Vec::new();
    let baked;
    let clip = if layers.is_empty() {
        clip
    } else {
        baked = clip.baked(&scene.rig, layers)?;
        notes.push(format!(
            "baked {} additive layer(s) onto the clip ({} has no layers)",
            layers.len(),
            options.format.extension()
        ));
        &baked
    };
    match options.format {
        Format::Bvh => {
            let text = bvh::encode(scene, clip, &mut notes)?;
            Ok(Encoded {
                main: text.into_bytes(),
                companion: None,
                notes,
            })
        }
        Format::Glb | Format::Gltf => gltf::encode(scene, clip, options, buffer_name, notes),
    }
}

/// Encodes and writes the export to `path` (and, for `.gltf`, the `.bin`
/// beside it); nothing is written when any output exists already.
pub fn write(
    scene: &ImportedScene,
    clip: &Clip,
    layers: &[Layer],
    options: &ExportOptions,
    path: &Path,
) -> Result<Exported, ExportError> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("clip");
    let buffer_name = format!("{stem}.bin");
    let encoded = encode(scene, clip, layers, options, &buffer_name)?;
    let io = |path: &Path, source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut files = vec![path.to_path_buf()];
    if let Some((name, _)) = &encoded.companion {
        files.push(path.with_file_name(name));
    }
    if let Some(taken) = files.iter().find(|p| p.exists()) {
        return Err(io(taken, std::io::ErrorKind::AlreadyExists.into()));
    }
    if let (Some((_, bytes)), Some(bin)) = (&encoded.companion, files.get(1)) {
        write_new(bin, bytes).map_err(|e| io(bin, e))?;
    }
    if let Err(e) = write_new(path, &encoded.main) {
        // The buffer alone is of no use: take it back.
        if let Some(bin) = files.get(1) {
            let _ = std::fs::remove_file(bin);
        }
        return Err(io(path, e));
    }
    Ok(Exported {
        files,
        notes: encoded.notes,
    })
}
