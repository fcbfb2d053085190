//! Why a session call failed.

use crate::export::ExportError;
use crate::model::error::ModelError;
use crate::tools::bodyline::SelectError;
use crate::tools::trajectory::TrajectoryError;
use crate::EngineError;

/// A session call's error; the session is left as it was before the call
/// (a failed preview also drops the preview shown).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The engine could not open.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The file or bytes could not be read as a scene.
    #[error(transparent)]
    Import(#[from] ModelError),
    /// The scene has no animation at the index asked for.
    #[error("the scene has {clips} animation(s); there is no animation {index}")]
    NoSuchClip {
        /// Index asked for.
        index: usize,
        /// Animations in the scene.
        clips: usize,
    },
    /// No character has this handle.
    #[error("no character {index} in this session ({count} loaded)")]
    UnknownCharacter {
        /// Handle given.
        index: usize,
        /// Characters loaded.
        count: usize,
    },
    /// No controller has this index.
    #[error("no controller {index} in this character ({count} controllers)")]
    UnknownController {
        /// Index given.
        index: usize,
        /// Controllers of the rig.
        count: usize,
    },
    /// A trajectory preview or commit failed (unknown controller, bad
    /// stroke, interval outside the clip, kernel error, ...).
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// Contacts as a host wrote them could not be read: not a JSON list of
    /// contacts, an unknown key, character or controller.
    #[error("contacts: {0}")]
    ContactSpec(String),
    /// Contacts could not be held (docs/contacts.md).
    #[error(transparent)]
    Contact(#[from] crate::tools::contact::ContactError),
    /// A selection failed (bad stroke, nothing visible, degenerate camera).
    #[error(transparent)]
    Select(#[from] SelectError),
    /// A line of action could not pose (stroke, selection, posing, holds).
    #[error(transparent)]
    Pose(#[from] crate::tools::pose_steps::StepError),
    /// The edit could not be set up from its description.
    #[error("edit setup: {0}")]
    Setup(String),
    /// A session edits clips; an additive layer output is not offered.
    #[error("a session writes edits into its clip; `output: layer` is not offered here")]
    LayerOutput,
    /// A caller's buffer does not hold one entry per controller.
    #[error("buffer holds {got} entries; the rig has {expected} controllers")]
    BufferSize {
        /// Entries needed.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// The frame asked for is NaN or infinite.
    #[error("frame {0} is not finite")]
    Frame(f32),
    /// `commit` without a successful preview of that character.
    #[error("nothing to commit: preview an edit of this character first")]
    NothingToCommit,
    /// Writing the character failed.
    #[error(transparent)]
    Export(#[from] ExportError),
}
