//! Errors raised while building or loading rigs, clips and imported scenes.
//!
//! One enum for the whole data model so a host (CLI, embedding API) can
//! report any load failure the same way; every variant names what went wrong
//! and where (controller, limb, line, path), because rig files are written by
//! hand or by third-party exporters and the user has to fix them.

use std::path::PathBuf;

/// Why a rig, clip or imported file was rejected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The text is not valid JSON, or does not have the rig file's shape.
    /// `line` and `column` are 1-based, as serde_json reports them.
    #[error("malformed rig JSON at line {line}, column {column}: {message}")]
    Json {
        /// 1-based line of the offending character.
        line: usize,
        /// 1-based column of the offending character.
        column: usize,
        /// serde_json's description of the problem.
        message: String,
    },
    /// A rig file must hold exactly one of `root` (tree form) and
    /// `controllers` (flat form).
    #[error("a rig file needs exactly one of \"root\" (tree form) or \"controllers\" (flat form)")]
    RigForm,
    /// Two controllers share a name; names are how rigs, clips and edits
    /// refer to controllers, so they must be unique.
    #[error("duplicate controller name `{name}`")]
    DuplicateController {
        /// The repeated name.
        name: String,
    },
    /// Following parents from this controller comes back to it.
    #[error("the controller hierarchy has a cycle through `{name}`")]
    Cycle {
        /// A controller on the cycle.
        name: String,
    },
    /// A controller's parent is not a controller of the rig.
    #[error("controller `{controller}` has an unknown parent `{parent}`")]
    UnknownParent {
        /// The controller whose parent is missing.
        controller: String,
        /// The parent as written (a name, or an index for skeletons).
        parent: String,
    },
    /// A `fabrik_effectors` entry names an FK controller the rig lacks.
    #[error("fabrik effector of limb `{limb}` names unknown controller `{controller}`")]
    UnknownEffectorController {
        /// The limb whose entry is wrong.
        limb: String,
        /// The missing controller name.
        controller: String,
    },
    /// A joint limit of the rig JSON cannot be a limit.
    #[error("limit of `{controller}`: {why}")]
    BadLimit {
        /// The limited controller.
        controller: String,
        /// The rule its values break.
        why: &'static str,
    },
    /// A name that should be a controller of the rig is not.
    #[error("unknown controller `{name}`{hint}")]
    UnknownController {
        /// The name looked up.
        name: String,
        /// The nearest valid names ([`crate::model::rig::Rig::hint_for`]).
        hint: String,
    },
    /// A rig JSON laid over a file's skeleton disagrees with it.
    #[error("rig JSON controller `{controller}` does not match the file: {reason}")]
    RigMismatch {
        /// The controller named in the rig JSON.
        controller: String,
        /// What differs.
        reason: String,
    },
    /// A separator is a fictitious node with no transform of its own, yet
    /// the file gives it a non-identity rest transform.
    #[error("separator `{name}` has a rest transform; separators have none")]
    SeparatorWithTransform {
        /// The separator's name.
        name: String,
    },
    /// The rig would have no controllers.
    #[error("the rig has no controllers")]
    EmptyRig,
    /// Parallel arrays given to a constructor differ in length.
    #[error("{what}: expected {expected} entries, found {found}")]
    LengthMismatch {
        /// Which array is wrong.
        what: &'static str,
        /// The length it should have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// A number that must be finite (key frame, value, transform) is not.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where the value was found.
        what: String,
    },
    /// Animation keys that cannot form a curve (unsorted or repeated frames).
    #[error("invalid animation keys: {reason}")]
    InvalidKeys {
        /// What is wrong with them.
        reason: String,
    },
    /// The glTF file could not be read or decoded by the `gltf` crate.
    #[error("glTF file {path}: {source}")]
    Gltf {
        /// The file (or `<memory>` for slices).
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: gltf::Error,
    },
    /// The glTF file decodes but does not hold what Croquis needs.
    #[error("glTF file {path}: {message}")]
    GltfContent {
        /// The file (or `<memory>` for slices).
        path: PathBuf,
        /// What is missing or inconsistent.
        message: String,
    },
    /// A glTF buffer or image URI names a file outside the glTF's folder
    /// tree (docs/errors.md): nothing is read from it.
    #[error("glTF file {path}: {what} has the URI `{uri}`, which {why}: a glTF may only name files inside its own folder")]
    OutsideFolder {
        /// The glTF file.
        path: PathBuf,
        /// `buffer N` or `image N`.
        what: String,
        /// The URI as written.
        uri: String,
        /// Why it is refused.
        why: UriRefusal,
    },
    /// The BVH text is malformed; `line` is 1-based.
    #[error("BVH line {line}: {message}")]
    Bvh {
        /// 1-based line where the problem was found.
        line: usize,
        /// What was expected or found.
        message: String,
    },
    /// Reading a file failed.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

impl ModelError {
    /// The located JSON error for a serde_json failure.
    pub(crate) fn from_json(err: &serde_json::Error) -> Self {
        // serde_json appends " at line L column C" to its Display; keep the
        // bare message since the location has its own fields.
        let full = err.to_string();
        let message = match full.rfind(" at line ") {
            Some(pos) => full[..pos].to_owned(),
            None => full,
        };
        Self::Json {
            line: err.line(),
            column: err.column(),
            message,
        }
    }
}

/// Why a URI names no file Croquis will read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UriRefusal {
    /// `/…`, `\…` or a drive letter: a file anywhere on the machine.
    Absolute,
    /// `file:`, `http:`…: Croquis reads only relative paths and `data:`.
    Scheme,
    /// A `..` segment: the path climbs out of (or back into) the folder.
    ClimbsOut,
    /// The file, or a folder on its way, is a symbolic link, which could
    /// point anywhere.
    SymbolicLink,
    /// A backslash: URIs separate folders with `/`, and a Windows reader
    /// would take it as a separator the checks here did not see.
    Backslash,
    /// `%` escapes that do not decode to UTF-8 (the `gltf` crate's own
    /// decoder would panic on them).
    NotUtf8,
    /// A file URI in a glTF read from memory, which has no folder.
    NoFolder,
}

impl std::fmt::Display for UriRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Absolute => "is an absolute path",
            Self::Scheme => "has a scheme (only data: URIs and relative paths are read)",
            Self::ClimbsOut => "climbs out of the glTF's folder (a `..` segment)",
            Self::SymbolicLink => "goes through a symbolic link",
            Self::Backslash => "has a backslash (URIs separate folders with /)",
            Self::NotUtf8 => "has %-escapes that are not UTF-8",
            Self::NoFolder => "names a file, and the glTF was read from memory (only data: URIs)",
        })
    }
}
