//! A rig JSON laid over a file's skeleton (`--rig R.json` on every
//! command): glTF and BVH carry bones only, so the limbs, separators,
//! posing flags and FABRIK effectors of annex B come from a rig file
//! while the rest transforms stay the file's, and the controller order
//! (which every clip is indexed by) is kept.

use super::Rig;
use crate::model::error::ModelError;

impl Rig {
    /// This skeleton with the annex-B metadata of `metadata`. Every
    /// controller `metadata` names must be one of this rig's with the same
    /// parent; controllers it leaves out keep theirs, and its effectors
    /// replace this rig's, and so do its joint limits.
    pub fn overlay(&self, metadata: &Rig) -> Result<Rig, ModelError> {
        let mut rig = self.clone();
        for (m, name) in metadata.names.iter().enumerate() {
            let i = self.require(name)?;
            let parent_name = |r: &Rig, c: usize| r.parent(c).map(|p| r.name(p).to_string());
            let (ours, theirs) = (parent_name(self, i), parent_name(metadata, m));
            if ours != theirs {
                return Err(ModelError::RigMismatch {
                    controller: name.clone(),
                    reason: format!(
                        "its parent is {} in the file, {} in the rig JSON",
                        describe(ours.as_deref()),
                        describe(theirs.as_deref())
                    ),
                });
            }
            if metadata.separators[m] && !self.rest[i].is_identity(super::SEPARATOR_EPS) {
                return Err(ModelError::SeparatorWithTransform { name: name.clone() });
            }
            rig.limbs[i].clone_from(&metadata.limbs[m]);
            rig.separators[i] = metadata.separators[m];
            rig.flags[i] = metadata.flags[m];
        }
        rig.fabrik_effectors.clone_from(&metadata.fabrik_effectors);
        rig.limits.clone_from(&metadata.limits);
        Ok(rig)
    }
}

fn describe(parent: Option<&str>) -> String {
    parent.map_or_else(|| "none (a root)".into(), |p| format!("`{p}`"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use crate::model::error::ModelError;
    use crate::model::rig::{ControllerSpec, Rig};
    use crate::model::transform::Transform;
    use glam::Vec3;
    use std::collections::BTreeMap;

    fn skeleton() -> Rig {
        let t = Transform {
            translation: Vec3::Y,
            ..Transform::IDENTITY
        };
        Rig::from_controllers(
            vec![
                ControllerSpec::bone("Hips", None, t),
                ControllerSpec::bone("Spine", Some(0), Transform::IDENTITY),
                ControllerSpec::bone("Head", Some(1), t),
            ],
            BTreeMap::new(),
        )
        .expect("skeleton")
    }

    #[test]
    fn metadata_lands_on_the_files_controllers_and_rest_stays() {
        let file = skeleton();
        let meta = Rig::from_json(
            r#"{"root": {"name": "Hips", "children": [{"name": "Spine", "separator": true,
                "children": [{"name": "Head", "limb": "head", "flags": {"stretch": true}}]}]},
                "fabrik_effectors": {"head": {"fk_controller": "Head"}}}"#,
        )
        .expect("metadata");
        let rig = file.overlay(&meta).expect("overlay");
        assert_eq!(rig.names(), file.names(), "order kept");
        assert_eq!(rig.rest_transforms(), file.rest_transforms(), "rest kept");
        assert!(rig.is_separator(1), "separator from the JSON");
        assert_eq!(rig.limb(2), Some("head"));
        assert!(rig.flags(2).stretch, "flags from the JSON");
        assert_eq!(rig.fabrik_effectors().len(), 1, "effectors from the JSON");
    }

    #[test]
    fn mismatched_metadata_is_a_typed_error() {
        let file = skeleton();
        let wrong_parent =
            Rig::from_json(r#"{"root": {"name": "Hips", "children": [{"name": "Head"}]}}"#)
                .expect("json");
        assert!(
            matches!(file.overlay(&wrong_parent), Err(ModelError::RigMismatch { ref controller, .. }) if controller == "Head"),
            "{:?}",
            file.overlay(&wrong_parent)
        );
        let unknown = Rig::from_json(r#"{"root": {"name": "Hipz"}}"#).expect("json");
        let e = file.overlay(&unknown).expect_err("unknown name");
        assert!(e.to_string().contains("did you mean `Hips`"), "{e}");
        let separator_with_rest =
            Rig::from_json(r#"{"root": {"name": "Hips", "separator": true}}"#).expect("json");
        assert!(matches!(
            file.overlay(&separator_with_rest),
            Err(ModelError::SeparatorWithTransform { .. })
        ));
    }
}
