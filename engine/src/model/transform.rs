//! Local transforms as translation, rotation and scale.
//!
//! Controllers are animated per channel, so poses and rest
//! transforms keep the three parts apart rather than storing matrices.

use glam::{Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// A transform relative to the parent: `T * R * S` applied to column vectors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    /// Offset from the parent, in the parent's space (metres).
    pub translation: Vec3,
    /// Rotation relative to the parent (unit quaternion).
    pub rotation: Quat,
    /// Per-axis scale.
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, rotation or scale.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    };

    /// A pure translation, the usual rest transform of a joint.
    pub fn from_translation(translation: Vec3) -> Self {
        Self {
            translation,
            ..Self::IDENTITY
        }
    }

    /// The matrix `T * R * S`.
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// Decomposes an affine matrix without shear (as glTF node matrices are).
    pub fn from_mat4(m: &Mat4) -> Self {
        let (scale, rotation, translation) = m.to_scale_rotation_translation();
        Self {
            translation,
            rotation,
            scale,
        }
    }

    /// Whether this is the identity within `eps` per component (rotation
    /// compared up to sign, since `q` and `-q` are the same rotation).
    pub fn is_identity(&self, eps: f32) -> bool {
        self.translation.abs_diff_eq(Vec3::ZERO, eps)
            && self.scale.abs_diff_eq(Vec3::ONE, eps)
            && (self.rotation.abs_diff_eq(Quat::IDENTITY, eps)
                || self.rotation.abs_diff_eq(-Quat::IDENTITY, eps))
    }

    /// Whether every component is finite; rig and clip constructors refuse
    /// NaN/inf so that they never reach the kernels.
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite() && self.scale.is_finite()
    }
}
