//! FABRIK chains read from a rig (report §5.5, annex B).
//!
//! A chain runs from an FK end controller up to where it stops: the nearest
//! separator (the chain's base is the controller just below it), the root,
//! or a named ancestor. Its *joints* are the controllers on that path,
//! except:
//! - separators (no transform of their own: a segment spans them);
//! - interior controllers flagged `fabrik_fix_to_child`: they stay rigid to
//!   their child, so the segment runs from their parent joint straight to
//!   their child (the report's finger → elbow example). The end and the
//!   base are always joints.
//!
//! Several ends make one [`ChainTree`]: the union of their joints, each
//! joint's parent being its nearest ancestor joint. Shared ancestors become
//! the paper's sub-bases and the chains are solved together, so a second
//! trajectory does not undo the first. Only the tree's roots stay put: a
//! chain that stops below another chain's joint hangs from it (its base
//! would move with that joint under forward kinematics anyway).

use crate::model::rig::Rig;
use croquis_reference::layout::{
    FabrikLink, FABRIK_MAX_JOINTS, FABRIK_ROOT, LINK_EFFECTOR, LINK_POLE,
};

/// Where a chain stops going up from its end controller.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ChainStop {
    /// Below the nearest separator (e.g. the shoulder for a hand), or at the
    /// root when there is none: the report's default.
    #[default]
    Separator,
    /// Below the nearest separator or the nearest *branching* ancestor
    /// (one with several children: the chest for a hand, the pelvis for a
    /// foot), whichever is nearer: the limb alone, for imported skeletons
    /// that have no separators (BVH, glTF). A controller whose own parent
    /// branches (a shoulder) takes that parent as its base.
    Branch,
    /// At the root of the hierarchy (a hand then carries the torso too).
    Root,
    /// At this controller (included, as the base); it must be an ancestor
    /// of the end.
    At(usize),
}

/// How chains are read from the rig.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChainOptions {
    /// Where each chain stops.
    pub stop: ChainStop,
}

/// Why a chain cannot be built.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum ChainError {
    /// A controller index past the rig's controllers.
    #[error("controller #{index} is not in the rig ({len} controllers)")]
    NoSuchController {
        /// The index given.
        index: usize,
        /// Controllers in the rig.
        len: usize,
    },
    /// A separator has no transform, so it cannot be an end effector.
    #[error("`{name}` is a separator and cannot end a chain")]
    SeparatorEnd {
        /// The separator's name.
        name: String,
    },
    /// [`ChainStop::At`] names a controller that is not above the end.
    #[error("`{stop}` is not an ancestor of `{end}`")]
    StopNotAncestor {
        /// The end controller.
        end: String,
        /// The requested stop.
        stop: String,
    },
    /// The chain has a single joint: there is nothing to bend.
    #[error("the chain of `{end}` has no segment (it starts at its own base)")]
    NoSegment {
        /// The end controller.
        end: String,
    },
    /// More joints than one kernel work item holds.
    #[error("the chain tree has {joints} joints; the kernel holds at most {max}")]
    TooManyJoints {
        /// Joints the tree would have.
        joints: usize,
        /// [`FABRIK_MAX_JOINTS`].
        max: usize,
    },
    /// No end controller was given.
    #[error("a chain tree needs at least one end controller")]
    NoEnds,
    /// The same end controller was given twice.
    #[error("end controller `{name}` is given twice")]
    DuplicateEnd {
        /// Its name.
        name: String,
    },
    /// A limb with no `fabrik_effectors` entry.
    #[error("limb `{limb}` has no fabrik_effectors entry")]
    UnknownLimb {
        /// The limb asked for.
        limb: String,
    },
}

/// One or more FABRIK chains of a rig, solved together.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChainTree {
    controllers: Vec<usize>,
    parents: Vec<Option<usize>>,
    ends: Vec<usize>,
}

impl ChainTree {
    /// The chain of one end controller.
    pub fn single(rig: &Rig, end: usize, options: &ChainOptions) -> Result<Self, ChainError> {
        Self::new(rig, &[end], options)
    }

    /// The chains of several end controllers, merged (see the module docs).
    pub fn new(rig: &Rig, ends: &[usize], options: &ChainOptions) -> Result<Self, ChainError> {
        if ends.is_empty() {
            return Err(ChainError::NoEnds);
        }
        let check = |i: usize| {
            if i < rig.len() {
                Ok(i)
            } else {
                Err(ChainError::NoSuchController {
                    index: i,
                    len: rig.len(),
                })
            }
        };
        let mut member = vec![false; rig.len()];
        for (k, &end) in ends.iter().enumerate() {
            check(end)?;
            if ends[..k].contains(&end) {
                return Err(ChainError::DuplicateEnd {
                    name: rig.name(end).into(),
                });
            }
            if rig.is_separator(end) {
                return Err(ChainError::SeparatorEnd {
                    name: rig.name(end).into(),
                });
            }
            let path = path_up(rig, end, options.stop)?;
            if path.len() < 2 {
                return Err(ChainError::NoSegment {
                    end: rig.name(end).into(),
                });
            }
            let last = path.len() - 1;
            for (n, &c) in path.iter().enumerate() {
                let interior = n != 0 && n != last;
                let skip = rig.is_separator(c) || (interior && rig.flags(c).fabrik_fix_to_child);
                member[c] |= !skip;
            }
        }
        // Controller indices are parents-first, so ascending order is too.
        let controllers: Vec<usize> = (0..rig.len()).filter(|&c| member[c]).collect();
        if controllers.len() > FABRIK_MAX_JOINTS as usize {
            return Err(ChainError::TooManyJoints {
                joints: controllers.len(),
                max: FABRIK_MAX_JOINTS as usize,
            });
        }
        let joint_of = |c: usize| controllers.binary_search(&c).ok();
        let parents = controllers
            .iter()
            .map(|&c| rig.ancestors(c).find_map(joint_of))
            .collect();
        let ends = ends.iter().filter_map(|&e| joint_of(e)).collect();
        Ok(Self {
            controllers,
            parents,
            ends,
        })
    }

    /// The chains of the given limbs' `fabrik_effectors` FK controllers.
    pub fn from_limbs(
        rig: &Rig,
        limbs: &[&str],
        options: &ChainOptions,
    ) -> Result<Self, ChainError> {
        let ends = limbs
            .iter()
            .map(|&limb| {
                let eff = rig
                    .fabrik_effectors()
                    .get(limb)
                    .ok_or_else(|| ChainError::UnknownLimb { limb: limb.into() })?;
                // The rig checked every fk_controller when it was built.
                rig.index_of(&eff.fk_controller)
                    .ok_or_else(|| ChainError::UnknownLimb { limb: limb.into() })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(rig, &ends, options)
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.controllers.len()
    }

    /// Whether the tree has no joints (never true for a built tree).
    pub fn is_empty(&self) -> bool {
        self.controllers.is_empty()
    }

    /// The controller of each joint, parents first.
    pub fn controllers(&self) -> &[usize] {
        &self.controllers
    }

    /// Each joint's parent joint; `None` for the tree's roots (which stay put).
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// The joint of each end controller, in the order they were given.
    pub fn ends(&self) -> &[usize] {
        &self.ends
    }

    /// The joint of controller `c`, if it is one.
    pub fn joint_of(&self, c: usize) -> Option<usize> {
        self.controllers.binary_search(&c).ok()
    }

    /// Child joints of joint `j`.
    pub fn children(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        (j + 1..self.len()).filter(move |&k| self.parents[k] == Some(j))
    }

    /// Whether joint `j` keeps its bend plane when `bend_plane` is asked
    /// for: it has a parent joint and exactly one child joint (an elbow, a
    /// knee).
    pub fn bends(&self, j: usize) -> bool {
        self.parents[j].is_some() && self.children(j).count() == 1
    }

    /// The kernel's table for this shape: one link per joint, ends flagged
    /// as effectors and, with `bend_plane`, bending joints as pole joints.
    pub fn links(&self, bend_plane: bool) -> Vec<FabrikLink> {
        (0..self.len())
            .map(|j| {
                let mut flags = 0;
                if self.ends.contains(&j) {
                    flags |= LINK_EFFECTOR;
                } else if bend_plane && self.bends(j) {
                    flags |= LINK_POLE;
                }
                FabrikLink::new(self.parents[j].map_or(FABRIK_ROOT, |p| p as u32), flags)
            })
            .collect()
    }
}

/// Controllers from `end` up to the stop, end first.
fn path_up(rig: &Rig, end: usize, stop: ChainStop) -> Result<Vec<usize>, ChainError> {
    let mut path = vec![end];
    match stop {
        ChainStop::Root => path.extend(rig.ancestors(end)),
        ChainStop::Separator => {
            for a in rig.ancestors(end) {
                if rig.is_separator(a) {
                    break;
                }
                path.push(a);
            }
        }
        ChainStop::Branch => {
            for a in rig.ancestors(end) {
                let branches = rig.children(a).len() > 1;
                // A controller just below the branch (a shoulder under the
                // chest) still bends: the branching ancestor is its base.
                if rig.is_separator(a) || (branches && path.len() > 1) {
                    break;
                }
                path.push(a);
                if branches {
                    break;
                }
            }
        }
        ChainStop::At(s) => {
            if s >= rig.len() {
                return Err(ChainError::NoSuchController {
                    index: s,
                    len: rig.len(),
                });
            }
            if s != end {
                let mut found = false;
                for a in rig.ancestors(end) {
                    path.push(a);
                    if a == s {
                        found = true;
                        break;
                    }
                }
                if !found {
                    return Err(ChainError::StopNotAncestor {
                        end: rig.name(end).into(),
                        stop: rig.name(s).into(),
                    });
                }
            }
        }
    }
    // A stop that is a separator (At, or a root separator) is not a joint:
    // the base is the controller below it.
    while path.len() > 1 && path.last().is_some_and(|&c| rig.is_separator(c)) {
        path.pop();
    }
    Ok(path)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const ARMS: &str = r#"{"root": {"name": "COG", "children": [
        {"name": "Spine", "rest": {"translation": [0, 1, 0]}, "children": [
            {"name": "sep", "separator": true, "children": [
                {"name": "ShoulderL", "rest": {"translation": [1, 0, 0]}, "children": [
                    {"name": "ElbowL", "rest": {"translation": [1, 0, 0]}, "children": [
                        {"name": "WristL", "flags": {"fabrik_fix_to_child": true},
                         "rest": {"translation": [1, 0, 0]}, "children": [
                            {"name": "FingerL", "rest": {"translation": [0.2, 0, 0]}}
                        ]}
                    ]}
                ]},
                {"name": "ShoulderR", "rest": {"translation": [-1, 0, 0]}, "children": [
                    {"name": "HandR", "rest": {"translation": [-1, 0, 0]}}
                ]}
            ]}
        ]}
    ]},
    "fabrik_effectors": {"ArmL": {"fk_controller": "FingerL"}, "ArmR": {"fk_controller": "HandR"}}}"#;

    fn names(rig: &Rig, t: &ChainTree) -> Vec<String> {
        t.controllers()
            .iter()
            .map(|&c| rig.name(c).to_string())
            .collect()
    }

    #[test]
    fn stops_below_the_separator_and_skips_fixed_controllers() {
        let rig = Rig::from_json(ARMS).unwrap();
        let t = ChainTree::from_limbs(&rig, &["ArmL"], &ChainOptions::default()).unwrap();
        assert_eq!(
            names(&rig, &t),
            ["ShoulderL", "ElbowL", "FingerL"],
            "wrist fixed to finger"
        );
        assert_eq!(t.parents(), [None, Some(0), Some(1)], "simple chain");
        let links = t.links(true);
        assert_eq!(links[1].flags, LINK_POLE, "the elbow keeps its plane");
        assert_eq!(links[2].flags, LINK_EFFECTOR, "the finger is the end");
    }

    #[test]
    fn root_stop_merges_both_arms_with_a_sub_base() {
        let rig = Rig::from_json(ARMS).unwrap();
        let opts = ChainOptions {
            stop: ChainStop::Root,
        };
        let t = ChainTree::from_limbs(&rig, &["ArmL", "ArmR"], &opts).unwrap();
        assert_eq!(
            names(&rig, &t),
            [
                "COG",
                "Spine",
                "ShoulderL",
                "ElbowL",
                "FingerL",
                "ShoulderR",
                "HandR"
            ],
            "union of both paths without the separator"
        );
        assert_eq!(t.children(1).count(), 2, "Spine is the sub-base");
        assert_eq!(t.ends(), [4, 6], "ends in the given order");
    }

    #[test]
    fn branch_stop_keeps_the_limb_without_separators() {
        let plain = ARMS.replace(r#""separator": true, "#, "");
        let rig = Rig::from_json(&plain).unwrap();
        let branch = ChainOptions {
            stop: ChainStop::Branch,
        };
        let t = ChainTree::from_limbs(&rig, &["ArmL", "ArmR"], &branch).unwrap();
        assert_eq!(
            names(&rig, &t),
            ["ShoulderL", "ElbowL", "FingerL", "ShoulderR", "HandR"],
            "each arm stops below `sep`, where the hierarchy branches"
        );
        let shoulder = ChainTree::single(&rig, rig.require("ShoulderL").unwrap(), &branch).unwrap();
        assert_eq!(
            names(&rig, &shoulder),
            ["sep", "ShoulderL"],
            "a controller right below the branch bends from it"
        );
        let separator = ChainTree::from_limbs(&rig, &["ArmL"], &ChainOptions::default()).unwrap();
        assert_eq!(
            names(&rig, &separator)[0],
            "COG",
            "without separators the default stop runs to the root"
        );
    }

    #[test]
    fn bad_requests_are_typed_errors() {
        let rig = Rig::from_json(ARMS).unwrap();
        let o = ChainOptions::default();
        let sep = rig.index_of("sep").unwrap();
        let shoulder = rig.index_of("ShoulderL").unwrap();
        let hand = rig.index_of("HandR").unwrap();
        assert!(
            matches!(
                ChainTree::single(&rig, sep, &o),
                Err(ChainError::SeparatorEnd { .. })
            ),
            "separator end"
        );
        assert!(
            matches!(
                ChainTree::single(&rig, shoulder, &o),
                Err(ChainError::NoSegment { .. })
            ),
            "base only"
        );
        let at = ChainOptions {
            stop: ChainStop::At(shoulder),
        };
        assert!(
            matches!(
                ChainTree::single(&rig, hand, &at),
                Err(ChainError::StopNotAncestor { .. })
            ),
            "stop on another branch"
        );
        assert!(
            matches!(
                ChainTree::new(&rig, &[hand, hand], &o),
                Err(ChainError::DuplicateEnd { .. })
            ),
            "duplicate"
        );
        assert!(
            matches!(
                ChainTree::single(&rig, 99, &o),
                Err(ChainError::NoSuchController { .. })
            ),
            "index"
        );
        assert!(
            matches!(
                ChainTree::from_limbs(&rig, &["Tail"], &o),
                Err(ChainError::UnknownLimb { .. })
            ),
            "limb"
        );
    }
}
