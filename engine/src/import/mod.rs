//! Importers: rigs and clips from glTF 2.0 and BVH files.
//!
//! Both produce an [`ImportedScene`]: a [`Rig`] generated from the file's
//! skeleton (controllers = joints, DESIGN §3) and one [`Clip`] per
//! animation, indexed by that rig's controller indices.

pub mod bvh;
pub mod croquis_json;
pub mod gltf;
pub mod samples;

use crate::model::clip::Clip;
use crate::model::error::ModelError;
use crate::model::rig::Rig;
use std::path::Path;

/// A rig and its animations, as read from one file.
#[derive(Clone, Debug)]
pub struct ImportedScene {
    /// The skeleton as a rig.
    pub rig: Rig,
    /// The file's animations, for `rig`.
    pub clips: Vec<Clip>,
    /// What the exporters need to write the file back (`crate::export`).
    pub source: Source,
}

/// The parts of the source file that the rig and clips do not hold, kept
/// so that an edited clip is written back into the file it came from.
#[derive(Clone, Debug)]
pub enum Source {
    /// The whole glTF document and its buffers.
    Gltf(Box<gltf::GltfSource>),
    /// The BVH channel layout and motion values.
    Bvh(Box<bvh::BvhLayout>),
    /// Built in code (the demo, a rig JSON): exporters start from the rig.
    Generated,
}

impl ImportedScene {
    /// A scene built in code, with no source file.
    pub fn generated(rig: Rig, clips: Vec<Clip>) -> Self {
        Self {
            rig,
            clips,
            source: Source::Generated,
        }
    }

    /// Fails when an edit of clip `clip` could not be right: a glTF
    /// animation that moves a node above the skeleton, which the rig holds
    /// still ([`Rig::root_parent`]).
    pub fn check_editable(&self, clip: usize) -> Result<(), ModelError> {
        match &self.source {
            Source::Gltf(g) => g.check_editable(clip),
            Source::Bvh(_) | Source::Generated => Ok(()),
        }
    }
}

/// Settings for importers whose files carry time in seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportOptions {
    /// Frames per second used to turn key times (seconds) into frames.
    pub frame_rate: f32,
}

/// 24 fps: the rate of the glTF samples we test with and of film, so their
/// keys land on whole frames.
pub const DEFAULT_FRAME_RATE: f32 = 24.0;

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            frame_rate: DEFAULT_FRAME_RATE,
        }
    }
}

/// Loads a `.glb`, `.gltf`, `.bvh` or `.json` (rig or Croquis clip,
/// [`croquis_json`]) file, chosen by extension.
pub fn load(path: &Path, options: &ImportOptions) -> Result<ImportedScene, ModelError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("bvh") => bvh::load(path),
        Some("glb" | "gltf") => gltf::load(path, options),
        Some("json") => croquis_json::load(path),
        _ => Err(ModelError::GltfContent {
            path: path.to_path_buf(),
            message:
                "unknown extension (expected .glb, .gltf, .bvh, or .json: a rig or a Croquis clip)"
                    .into(),
        }),
    }
}
