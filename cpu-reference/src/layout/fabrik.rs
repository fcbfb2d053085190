//! Mirrors `shaders/common/fabrik.glsl`: the Pod rows of the FABRIK kernel.
//!
//! One work item is one chain (or one chain tree) at one frame: `joints`
//! consecutive [`FabrikJoint`] rows in, as many [`FabrikOut`] rows out. The
//! chain's shape (parents, effectors, pole joints) is the same for every
//! item of a batch and lives in the resident table, one [`FabrikLink`] per
//! joint: a batch is every frame of an edit interval × every chain of one
//! shape, so control flow is uniform across items (SIMD lanes and GPU
//! invocations never diverge on topology).

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

/// `FabrikLink::parent` of a root joint: it stays where its input puts it.
pub const FABRIK_ROOT: u32 = u32::MAX;
/// `FabrikLink::flags`: the joint is an end effector; its row's `target`
/// is where it should go.
pub const LINK_EFFECTOR: u32 = 1;
/// `FabrikLink::flags`: keep the joint's bend plane; its row's `target` is
/// the pole point the joint bends towards (the joint must have a parent and
/// exactly one child, otherwise the flag is ignored).
pub const LINK_POLE: u32 = 2;
/// Most joints one work item may have (the shader's private arrays).
pub const FABRIK_MAX_JOINTS: u32 = 32;
/// Segments shorter than this have no direction of their own: +Y is used.
pub const MIN_SEGMENT: f32 = 1e-12;
/// `FabrikParams::flags`: fast mode. Each normalisation takes a
/// reciprocal square root estimate refined by one Newton step instead of a
/// square root and a division: results within 1e-4 of the chain's reach of
/// exact mode (measured ~1e-6), not bit-identical to it, and the CPU and
/// the device estimate differently. Exact stays the default.
pub const FABRIK_FAST: u32 = 1;
/// `FabrikOut::iterations` when the batch is malformed (joint count over
/// [`FABRIK_MAX_JOINTS`], table shorter than `joints`, joint 0 not a root,
/// or a parent not before its child); positions are then copied through.
pub const FABRIK_BAD_BATCH: u32 = u32::MAX;

/// Push constants of the FABRIK kernel. Mirrors `shaders/common/fabrik.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikParams {
    /// Joints per work item (rows in and out); the table holds as many links.
    pub joints: u32,
    /// Most forward + backward passes per item.
    pub max_iterations: u32,
    /// Stop when every effector is within `tolerance × reach` of its target
    /// (reach: the item's summed bone lengths), so it is unit-free.
    pub tolerance: f32,
    /// [`FABRIK_FAST`] or 0 (exact, the default).
    #[serde(default)]
    pub flags: u32,
}
field_layout!(FabrikParams {
    joints,
    max_iterations,
    tolerance,
    flags
});

/// `FabrikLink::flags`: a hinge (knee, elbow). The bone from this joint
/// to its one child turns only about the axis of the joint's frame row,
/// between two angles measured from the frame's rest direction; `limit` is
/// `[cos min, sin min, cos max, sin max]`, the arc running counter-clockwise
/// about the axis from min to max.
pub const LINK_HINGE: u32 = 4;
/// `FabrikLink::flags`: a ball joint with a cone (shoulder, hip). The bone
/// from this joint to its one child stays within an angle of the frame
/// row's rest direction; `limit` is `[cos angle, sin angle, 1 − cos twist,
/// sin twist]`: when the joint's child is a hinge, the solve may roll that
/// hinge's frame about the bone by up to `twist` (0 to π) either way (the
/// bone's twist, the report's arm turning in its shoulder); `[.., 0, 0]`
/// is no twist.
pub const LINK_CONE: u32 = 8;

/// One joint of the batch's chain shape (table row). Mirrors
/// `shaders/common/fabrik.glsl`.
///
/// A limited joint ([`LINK_HINGE`] or [`LINK_CONE`]) names a *frame row*:
/// another row of the item, a root with no flags that the solve leaves in
/// place, whose `position` is the rest direction of the limited bone and
/// whose `target` is the hinge axis (for a cone, a direction across the
/// rest direction, used when the bone points straight against it), both
/// in world space at that frame. While the solve turns the bone into the
/// limited joint, the frame turns with it (the minimal rotation taking the
/// input direction of that bone onto its current one), so limits stay
/// relative to the parent bone. The cosines and sines are given, not
/// angles, so every backend reads the same bits.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikLink {
    /// Index of the parent joint (smaller than this joint's), or
    /// [`FABRIK_ROOT`]. Joint 0 must be a root; several roots make a forest.
    pub parent: u32,
    /// [`LINK_EFFECTOR`], [`LINK_POLE`], [`LINK_HINGE`] or [`LINK_CONE`]
    /// (a limit excludes a pole here, on its parent and on its child), or 0.
    pub flags: u32,
    /// A limited joint's frame row; else unused.
    #[serde(default)]
    pub frame: u32,
    /// A limited joint's cosines and sines (see the flags); else unused.
    #[serde(default)]
    pub limit: [f32; 4],
}
field_layout!(FabrikLink {
    parent,
    flags,
    frame,
    limit
});

impl FabrikLink {
    /// A joint with `parent` and `flags` and no limit.
    pub fn new(parent: u32, flags: u32) -> Self {
        Self {
            parent,
            flags,
            ..Self::default()
        }
    }

    /// A hinge joint turning its bone between `min` and `max` radians
    /// (`min <= max < min + 2π`) about the axis of row `frame`.
    pub fn hinge(parent: u32, frame: u32, min: f64, max: f64) -> Self {
        let (smin, cmin) = min.sin_cos();
        let (smax, cmax) = max.sin_cos();
        Self {
            parent,
            flags: LINK_HINGE,
            frame,
            limit: [cmin as f32, smin as f32, cmax as f32, smax as f32],
        }
    }

    /// A ball joint keeping its bone within `angle` radians of the rest
    /// direction of row `frame`.
    pub fn cone(parent: u32, frame: u32, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self {
            parent,
            flags: LINK_CONE,
            frame,
            limit: [c as f32, s as f32, 0.0, 0.0],
        }
    }

    /// This cone letting the hinge after it roll by up to `twist` radians
    /// (0 to π) either way about the bone ([`LINK_CONE`]).
    pub fn with_twist(mut self, twist: f64) -> Self {
        let (s, c) = twist.sin_cos();
        self.limit[2] = (1.0 - c) as f32;
        self.limit[3] = s as f32;
        self
    }
}

/// One joint of one work item (input row). Mirrors
/// `shaders/common/fabrik.glsl` (`float[3]` members: 24-byte rows, which
/// also keeps the item stride off powers of two).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikJoint {
    /// World position before solving; bone lengths are measured from these.
    pub position: [f32; 3],
    /// Effector target or pole point (see the link's flags); else unused.
    pub target: [f32; 3],
}
field_layout!(FabrikJoint { position, target });

/// One solved joint (output row). Mirrors `shaders/common/fabrik.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikOut {
    /// Solved world position.
    pub position: [f32; 3],
    /// Forward + backward passes the item ran (same in all its rows): 0 when
    /// already within tolerance or stretched straight towards an
    /// unreachable target; [`FABRIK_BAD_BATCH`] for a malformed batch.
    pub iterations: u32,
}
field_layout!(FabrikOut {
    position,
    iterations
});
