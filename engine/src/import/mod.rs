//! Importers: rigs and clips from glTF 2.0 and BVH files.
//!
//! Both produce an [`ImportedScene`]: a [`Rig`] generated from the file's
//! skeleton (controllers = joints) and one [`Clip`] per
//! animation, indexed by that rig's controller indices.

pub mod bvh;
pub mod croquis_json;
pub mod gltf;
pub mod samples;
pub mod uri;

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
    /// What the reader let pass in the file (docs/errors.md's lenient
    /// rules), one line each naming where: hosts print them.
    pub warnings: Vec<String>,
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
            warnings: Vec::new(),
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

/// Settings for reading a file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportOptions {
    /// Frames per second used to turn key times (seconds) into frames
    /// (files that carry time in seconds).
    pub frame_rate: f32,
    /// The up axis the file was written with.
    pub up: Up,
}

/// A file's up axis. Croquis works Y up; a Z-up file is turned onto it by
/// [`Rig::root_parent`] (above its skeleton), so its joints, keys and
/// channels keep the file's own axes and are written back in them.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Up {
    /// Y up (glTF, most BVH).
    #[default]
    Y,
    /// Z up (Blender's and several exporters' BVH): read as Blender's
    /// importers read it with forward −Y, `(x, y, z)` → `(x, z, −y)`.
    Z,
}

impl Up {
    /// Whether this is Croquis's own Y up.
    pub fn is_y(&self) -> bool {
        *self == Self::Y
    }

    /// The turn from the file's axes to Croquis's.
    pub fn to_y_up(self) -> glam::Mat4 {
        match self {
            Self::Y => glam::Mat4::IDENTITY,
            Self::Z => glam::Mat4::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        }
    }

    /// The up axis a rest pose looks like it has: Z when the figure is
    /// tallest along Z and flat along Y (a Y-up file stands along Y). A
    /// hint for standing figures: a quadruped, longer than it is tall,
    /// reads as Z up whatever its axes.
    pub fn guess(rig: &Rig) -> Self {
        let pose = crate::model::pose::Pose::rest(rig).world_positions(rig);
        let (lo, hi) = pose.iter().fold(
            (
                glam::Vec3::splat(f32::INFINITY),
                glam::Vec3::splat(f32::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let size = hi - lo;
        if size.z > 1.5 * size.y && size.z >= size.x {
            Self::Z
        } else {
            Self::Y
        }
    }
}

impl std::str::FromStr for Up {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "y" | "Y" => Ok(Self::Y),
            "z" | "Z" => Ok(Self::Z),
            other => Err(format!("up axis `{other}` is not y or z")),
        }
    }
}

/// 24 fps: the rate of the glTF samples we test with and of film, so their
/// keys land on whole frames.
pub const DEFAULT_FRAME_RATE: f32 = 24.0;

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            frame_rate: DEFAULT_FRAME_RATE,
            up: Up::Y,
        }
    }
}

/// Loads a `.glb`, `.gltf`, `.bvh` or `.json` (rig or Croquis clip,
/// [`croquis_json`]) file, chosen by extension, turned onto Y up from
/// `options.up`.
pub fn load(path: &Path, options: &ImportOptions) -> Result<ImportedScene, ModelError> {
    let mut scene = load_as_written(path, options)?;
    if options.up != Up::Y {
        let turned = options.up.to_y_up() * scene.rig.root_parent();
        scene.rig.set_root_parent(turned);
    }
    Ok(scene)
}

fn load_as_written(path: &Path, options: &ImportOptions) -> Result<ImportedScene, ModelError> {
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
