//! Anatomical joint limits (report §7.2.4 and §8: knees and elbows must not
//! bend backwards), read from the rig JSON's optional `limits` and proposed
//! by [`crate::tools::limits::propose`] for common skeletons.
//!
//! A limit belongs to a controller and bounds the bone from it to its child
//! in a chain, relative to the controller's rest rotation under its parent
//! (so the angles are anatomical, whatever the parent does):
//! - `{"hinge": {"axis": [x, y, z], "min": a, "max": b}}`: the bone turns
//!   only about `axis` (in the controller's rest frame), from `min` to `max`
//!   degrees about it, 0 being the rest direction (knee, elbow);
//! - `{"cone": {"angle": a, "direction"?: [x, y, z], "twist"?: t}}`: the
//!   bone stays within `a` degrees of `direction` (in the controller's rest
//!   frame; default: the child's rest offset), for hips and shoulders; with
//!   `twist`, the bone may also roll about itself by up to `t` degrees
//!   either way from the roll the input pose gives it, which turns the
//!   plane of a hinge below it (an arm rolling in its shoulder to reach
//!   with a bent elbow). A twist has no effect without a hinge child.
//!
//! The FABRIK kernel keeps them in both passes ([`FabrikLink::hinge`],
//! [`FabrikLink::cone`], [`FabrikLink::with_twist`]); the roll it gives a
//! hinge is written back to the cone's rotation
//! ([`crate::tools::fabrik::pose_from_positions`]).
//!
//! [`FabrikLink::hinge`]: croquis_reference::layout::FabrikLink::hinge
//! [`FabrikLink::cone`]: croquis_reference::layout::FabrikLink::cone

use glam::{Mat4, Vec3};
use serde::{Deserialize, Serialize};

/// One controller's limit (angles in degrees).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum JointLimit {
    /// Rotation about one axis of the controller's rest frame.
    Hinge {
        /// The hinge axis, in the controller's rest frame.
        axis: [f32; 3],
        /// Smallest angle about the axis, from the rest direction.
        min: f32,
        /// Largest angle (`min <= max < min + 360`).
        max: f32,
    },
    /// The bone within a cone.
    Cone {
        /// Half-angle of the cone (0 to 180).
        angle: f32,
        /// The cone's axis in the controller's rest frame (default: the
        /// child's rest offset).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        direction: Option<[f32; 3]>,
        /// How far the bone may roll about itself either way (0 to 180
        /// degrees; default none), turning the hinge after it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        twist: Option<f32>,
    },
}

impl JointLimit {
    /// Why the values cannot be a limit, if they cannot.
    pub fn problem(&self) -> Option<&'static str> {
        let usable = |v: [f32; 3]| {
            let v = Vec3::from(v);
            v.is_finite() && v.length() > 1e-6
        };
        match *self {
            Self::Hinge { axis, min, max } => {
                if !usable(axis) {
                    Some("hinge axis must be a finite non-zero vector")
                } else if !(min.is_finite() && max.is_finite() && min <= max && max - min < 360.0) {
                    Some("hinge angles need min <= max < min + 360 (degrees)")
                } else {
                    None
                }
            }
            Self::Cone {
                angle,
                direction,
                twist,
            } => {
                if !(angle > 0.0 && angle <= 180.0) {
                    Some("cone angle must be in (0, 180] degrees")
                } else if direction.is_some_and(|d| !usable(d)) {
                    Some("cone direction must be a finite non-zero vector")
                } else if twist.is_some_and(|t| !(0.0..=180.0).contains(&t)) {
                    Some("cone twist must be in [0, 180] degrees")
                } else {
                    None
                }
            }
        }
    }

    /// The world frame of the limit for a pose: the rest direction of the
    /// bone to `child_offset` (the child's local translation) and the hinge
    /// axis (for a cone, a direction across the rest direction), with
    /// `rest_world` the controller's rest rotation under its posed parent.
    pub fn world_frame(&self, rest_world: &Mat4, child_offset: Vec3) -> (Vec3, Vec3) {
        let to_world = |v: Vec3| rest_world.transform_vector3(v);
        match *self {
            Self::Hinge { axis, .. } => (to_world(child_offset), to_world(Vec3::from(axis))),
            Self::Cone { direction, .. } => {
                let d = to_world(direction.map_or(child_offset, Vec3::from));
                (d, d.any_orthonormal_vector())
            }
        }
    }
}
