//! A pose: one local transform per controller, and forward kinematics.

use crate::model::rig::Rig;
use crate::model::transform::Transform;
use glam::{Mat3, Mat4, Quat, Vec3};

/// Local transforms of a rig's controllers at one instant, by controller
/// index (relative to each parent, as animation curves are).
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Local transform per controller.
    pub local: Vec<Transform>,
}

impl Pose {
    /// The rig's rest pose.
    pub fn rest(rig: &Rig) -> Self {
        Self {
            local: rig.rest_transforms().to_vec(),
        }
    }

    /// Number of controllers in the pose.
    pub fn len(&self) -> usize {
        self.local.len()
    }

    /// Whether the pose is empty.
    pub fn is_empty(&self) -> bool {
        self.local.is_empty()
    }

    /// The local transform used for controller `i`: separators are always
    /// the identity (they have no transform of their own), and controllers
    /// the pose does not cover fall back to the rig's rest transform.
    pub fn local_of(&self, rig: &Rig, i: usize) -> Transform {
        if rig.is_separator(i) {
            Transform::IDENTITY
        } else {
            self.local.get(i).copied().unwrap_or(*rig.rest(i))
        }
    }

    /// World matrix of every controller (including [`Rig::root_parent`]),
    /// by controller index. One parents-first pass.
    pub fn world_matrices(&self, rig: &Rig) -> Vec<Mat4> {
        let mut world = vec![Mat4::IDENTITY; rig.len()];
        self.world_matrices_into(rig, &mut world);
        world
    }

    /// [`Pose::world_matrices`] into `world`, one matrix per controller
    /// (a caller-owned buffer: a host's, or storage reused between calls).
    /// Only the first `rig.len()` entries are written; a shorter buffer
    /// gets the first controllers.
    pub fn world_matrices_into(&self, rig: &Rig, world: &mut [Mat4]) {
        for i in rig.topological_order().take(world.len()) {
            let parent = match rig.parent(i) {
                Some(p) => world[p],
                None => rig.root_parent(),
            };
            world[i] = parent * self.local_of(rig, i).to_mat4();
        }
    }

    /// World matrix of controller `i` alone: the product of its
    /// ancestors' local matrices (depth-many products, for a caller that
    /// needs a few controllers rather than all of them).
    pub fn world_of(&self, rig: &Rig, i: usize) -> Mat4 {
        let mut m = self.local_of(rig, i).to_mat4();
        for a in rig.ancestors(i) {
            m = self.local_of(rig, a).to_mat4() * m;
        }
        rig.root_parent() * m
    }

    /// The matrix above controller `c`: its parent's world matrix, or the
    /// rig's root parent.
    pub fn parent_world(&self, rig: &Rig, c: usize) -> Mat4 {
        match rig.parent(c) {
            Some(p) => self.world_of(rig, p),
            None => rig.root_parent(),
        }
    }

    /// Turns controller `c` by `delta`, a world-space rotation about the
    /// controller's own origin (what posing tools apply), by changing its
    /// local rotation; `world` is this pose's [`Pose::world_matrices`].
    pub fn rotate_world(&mut self, rig: &Rig, world: &[Mat4], c: usize, delta: Quat) {
        let parent = match rig.parent(c) {
            Some(p) => world[p],
            None => rig.root_parent(),
        };
        self.rotate_under(rig, &parent, c, delta);
    }

    /// [`Pose::rotate_world`] given only the matrix above `c`
    /// ([`Pose::parent_world`]).
    pub fn rotate_under(&mut self, rig: &Rig, parent_world: &Mat4, c: usize, delta: Quat) {
        let parent = rotation_of(parent_world);
        let mut local = self.local_of(rig, c);
        local.rotation = (parent.inverse() * delta * parent * local.rotation).normalize();
        if let Some(slot) = self.local.get_mut(c) {
            *slot = local;
        }
    }

    /// World position of every controller.
    pub fn world_positions(&self, rig: &Rig) -> Vec<Vec3> {
        self.world_matrices(rig)
            .iter()
            .map(|m| m.w_axis.truncate())
            .collect()
    }
}

/// The rotation part of a world matrix (rigid or uniformly scaled).
pub fn rotation_of(m: &Mat4) -> Quat {
    let cols = [m.x_axis, m.y_axis, m.z_axis].map(|c| c.truncate().normalize_or_zero());
    Quat::from_mat3(&Mat3::from_cols(cols[0], cols[1], cols[2])).normalize()
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;
    use crate::model::rig::ControllerSpec;
    use glam::Quat;
    use std::collections::BTreeMap;

    #[test]
    fn chain_fk() {
        let specs = vec![
            ControllerSpec::bone("a", None, Transform::from_translation(Vec3::X)),
            ControllerSpec::bone("b", Some(0), Transform::from_translation(Vec3::X)),
            ControllerSpec {
                separator: true,
                ..ControllerSpec::bone("s", Some(1), Transform::IDENTITY)
            },
            ControllerSpec::bone("c", Some(2), Transform::from_translation(Vec3::X)),
        ];
        let rig = Rig::from_controllers(specs, BTreeMap::new()).expect("valid");
        let mut pose = Pose::rest(&rig);
        pose.local[1].rotation = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        // A separator's transform is ignored even if a pose sets one.
        pose.local[2].translation = Vec3::splat(100.0);
        let p = pose.world_positions(&rig);
        let expect = [
            Vec3::X,
            2.0 * Vec3::X,
            2.0 * Vec3::X,
            Vec3::new(2.0, 1.0, 0.0),
        ];
        for (got, want) in p.iter().zip(expect) {
            assert!(got.abs_diff_eq(want, 1e-6), "{got} != {want}");
        }
    }
}
