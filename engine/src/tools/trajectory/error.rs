//! Why a trajectory edit (report §5) cannot be made.
//!
//! Every variant is something a host or the CLI can show the animator: a
//! bad stroke, an impossible interval, a name that is not in the rig, or
//! options that contradict each other.

use crate::model::camera::CameraError;
use crate::model::error::ModelError;
use crate::model::stroke::StrokeError;
use crate::tools::fabrik::FabrikError;
use croquis_reference::kernel::RunError;

/// A rejected trajectory edit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// The stroke is unusable: empty, a single sample, a NaN or infinite
    /// sample, time going backwards, or zero length.
    #[error("stroke: {0}")]
    Stroke(#[from] StrokeError),
    /// Keep-keys without key addition, on a controller with no
    /// translation key in the interval: the stroke would be ignored.
    #[error("keep existing keyframes: `{controller}` has no translation key in frames {first}..={last}, so the stroke would be ignored; allow key addition (--add-keys) or do not keep keys")]
    NoKeyToKeep {
        /// The controller.
        controller: String,
        /// First frame of the interval.
        first: i32,
        /// Last frame of the interval.
        last: i32,
    },
    /// The edit interval is reversed.
    #[error("edit interval [{first}, {last}] is reversed (first frame after last)")]
    IntervalReversed {
        /// First frame asked for.
        first: i32,
        /// Last frame asked for.
        last: i32,
    },
    /// The edit interval holds one frame: a trajectory needs two at least.
    #[error("edit interval [{frame}, {frame}] is one frame; a trajectory spans two frames or more (raise the last frame)")]
    SingleFrame {
        /// The interval's only frame.
        frame: i32,
    },
    /// The edit interval leaves the frames the clip animates.
    #[error(
        "edit interval [{first}, {last}] is outside the clip's frames [{clip_first}, {clip_last}]"
    )]
    IntervalOutsideClip {
        /// First frame of the edit.
        first: i32,
        /// Last frame of the edit.
        last: i32,
        /// First key frame of the clip.
        clip_first: f32,
        /// Last key frame of the clip.
        clip_last: f32,
    },
    /// The clip has no keys, so it has no frame range to edit.
    #[error("the clip has no keys")]
    EmptyClip,
    /// The request names no controller to edit.
    #[error("no controller to edit")]
    NoController,
    /// A controller name is not in the rig.
    #[error("unknown controller `{name}`{hint}")]
    UnknownController {
        /// The name looked up.
        name: String,
        /// The nearest valid names ([`crate::model::rig::Rig::hint_for`]).
        hint: String,
    },
    /// The same controller is listed twice.
    #[error("controller `{name}` is listed twice")]
    DuplicateController {
        /// The repeated name.
        name: String,
    },
    /// A separator has no transform of its own, so it cannot be moved.
    #[error("`{name}` is a separator and has no transform to edit")]
    SeparatorNotEditable {
        /// The separator's name.
        name: String,
    },
    /// Two edited controllers are ancestor and descendant: the descendant's
    /// parent-local constraints would be computed against a parent that
    /// the same edit moves.
    #[error("`{controller}` and its ancestor `{ancestor}` cannot be edited together")]
    NestedControllers {
        /// The descendant.
        controller: String,
        /// Its edited ancestor.
        ancestor: String,
    },
    /// The local space's reference controller is held fixed, so it cannot
    /// also be edited or be moved by an edited ancestor.
    #[error("local-space reference `{name}` is edited or moved by an edited controller")]
    ReferenceEdited {
        /// The reference controller.
        name: String,
    },
    /// All three axes are locked: the controller could not move at all.
    #[error("all three axes are locked")]
    AllAxesLocked,
    /// The RDP tolerance is not a percentage.
    #[error("RDP tolerance {value} is not in [0, 100] %")]
    InvalidTolerance {
        /// The value given.
        value: f32,
    },
    /// The dynamic-space screen offset is not finite.
    #[error("dynamic-space offset ({x}, {y}) px is not finite")]
    InvalidOffset {
        /// Offset x in pixels per frame.
        x: f32,
        /// Offset y in pixels per frame.
        y: f32,
    },
    /// A record-mode stroke (§5.2) sample carries no frame number.
    #[error("record mode: stroke sample {index} has no frame")]
    RecordFrameMissing {
        /// Index of the sample.
        index: usize,
    },
    /// Record-mode frames go backwards.
    #[error("record mode: stroke sample {index} has an earlier frame than the one before")]
    RecordFramesDecreasing {
        /// Index of the sample.
        index: usize,
    },
    /// A record-mode stroke given to an edit set up for other frames.
    #[error(
        "record mode: the stroke does not record frames {first}..={last}, the interval set up"
    )]
    RecordIntervalChanged {
        /// First frame set up.
        first: i32,
        /// Last frame set up.
        last: i32,
    },
    /// Drawing rhythm needs time to pass between the first and last sample.
    #[error("keep drawing rhythm: every stroke sample has the same time")]
    StrokeWithoutDuration,
    /// The outputs given to `EditPlan::finish` do not match its items.
    #[error("{got} kernel outputs for {expected} items")]
    OutputCount {
        /// Items in the plan.
        expected: usize,
        /// Outputs given.
        got: usize,
    },
    /// Building the edited curves failed (a non-finite value reached them).
    #[error("building the edited curves: {0}")]
    Model(#[from] ModelError),
    /// A kernel run failed (inconsistent batch or backend failure).
    #[error("kernel run: {0}")]
    Run(#[from] RunError),
    /// The chain follow writes rotation keys into a new clip; an additive
    /// layer of them is not offered.
    #[error(
        "the chain follow writes a new clip, not a layer (use the translation edit for a layer)"
    )]
    FollowNeedsClip,
    /// A camera of the edit cannot project.
    #[error("frame {frame}: {source}")]
    Camera {
        /// First frame the camera covers.
        frame: i32,
        /// What is wrong with it.
        source: CameraError,
    },
    /// The chain of an FK end could not follow its trajectory (§5.5).
    #[error("chain follow: {0}")]
    ChainFollow(#[from] FabrikError),
}
