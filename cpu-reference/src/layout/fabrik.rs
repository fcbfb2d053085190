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

/// One joint of the batch's chain shape (table row). Mirrors
/// `shaders/common/fabrik.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikLink {
    /// Index of the parent joint (smaller than this joint's), or
    /// [`FABRIK_ROOT`]. Joint 0 must be a root; several roots make a forest.
    pub parent: u32,
    /// [`LINK_EFFECTOR`] and/or [`LINK_POLE`], or 0.
    pub flags: u32,
}
field_layout!(FabrikLink { parent, flags });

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
