//! Bodyline selection (report §2.2, §2.3.2, §7.1).
//!
//! A bodyline is a chain of controllers *directed* from the controller the
//! stroke starts on to the one it ends on: the same controllers selected
//! the other way round make a different bodyline (§2.2), which is why the
//! CLI draws it with an arrow (§7.1).
//!
//! - The two ends are the controllers nearest (screen space) to the
//!   stroke's two ends, searched among [`EndSet::Maximal`] ends (leaves of
//!   the hierarchy, honouring the `maximal_bodylines` flag) or among
//!   [`EndSet::All`] controllers. The search itself is the scoring kernel's
//!   per-candidate function ([`croquis_reference::kernels::score`]), run here for one
//!   candidate, so a one-character selection and a many-character one
//!   cannot disagree.
//! - The chain is the hierarchy path between the ends ([`Rig::path`]).
//!   Separators are left out: they have no transform of their own (they
//!   project onto their parent) and cannot be posed.
//! - Sub-bodylines (§2.3.2): the path goes up from the first end to the
//!   common ancestor, then down; it is cut only there, where the
//!   parent→child direction changes. Both parts keep the common ancestor
//!   (their join) when it is a controller, so each is a connected chain.
//! - When both stroke ends fall on the same controller, the selection is
//!   the "one limb" bodyline ending there ([`Bodyline::from_end`]): the
//!   non-maximal selection by its extremity the animators asked for (§7.1).

use crate::model::camera::{Camera, CameraError};
use crate::model::rig::Rig;
use crate::model::stroke::{Stroke, StrokeError};
use croquis_reference::kernel::{RunError, Runner};
use croquis_reference::kernels::score::Score;
use croquis_reference::layout::{ScoreCandidate, ScoreItem, ScoreOut, ScoreParams, SCORE_SKIP};
use glam::{Vec2, Vec3};

/// Which controllers may be the ends of a selected bodyline (§2.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EndSet {
    /// Maximal bodylines only: ends are the leaves of the hierarchy made
    /// of the controllers flagged `maximal_bodylines` (so unflagged
    /// fingers make the wrist an end).
    #[default]
    Maximal,
    /// Any controller may be an end (any bodyline).
    All,
}

/// Why a selection could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SelectError {
    /// The scene has no character to select on.
    #[error("the scene has no characters")]
    NoCharacters,
    /// The stroke is unusable (fewer than two samples, zero length…).
    #[error("bad stroke: {0}")]
    Stroke(#[from] StrokeError),
    /// No stroke was given (multi-stroke mode).
    #[error("no strokes were given")]
    NoStrokes,
    /// No candidate had an end controller in front of the camera.
    #[error("no controller of any candidate is in front of the camera")]
    NothingVisible,
    /// The rig has no controller that may end a bodyline of this kind.
    #[error("the rig has no controller that may end a {0:?} bodyline")]
    NoEnds(EndSet),
    /// The two ends lie in different trees of a forest.
    #[error("no hierarchy path between `{from}` and `{to}`")]
    NoPath {
        /// First end.
        from: String,
        /// Second end.
        to: String,
    },
    /// A controller index is outside the rig.
    #[error("controller #{0} is not in the rig")]
    NoController(usize),
    /// A root with no child makes no chain.
    #[error("controller `{0}` has no parent or child to make a bodyline with")]
    Isolated(String),
    /// No controller belongs to the named limb.
    #[error("the rig has no limb `{0}`")]
    UnknownLimb(String),
    /// A pose does not have one position per controller.
    #[error("{what}: {found} positions for {expected} controllers")]
    PoseSize {
        /// Which pose.
        what: String,
        /// Controllers in the rig.
        expected: usize,
        /// Positions given.
        found: usize,
    },
    /// The scoring kernel's run failed.
    #[error("scoring kernel: {0}")]
    Run(#[from] RunError),
    /// The camera cannot project.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

/// The way a sub-bodyline runs in the hierarchy, read along the bodyline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// From child to parent (towards the root).
    Up,
    /// From parent to child (away from the root).
    Down,
}

/// A part of a bodyline whose controllers all run the same way (§2.3.2).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SubBodyline {
    /// Controllers in bodyline order.
    pub controllers: Vec<usize>,
    /// How they run in the hierarchy.
    pub direction: Direction,
}

/// A directed chain of controllers (separators left out).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Bodyline {
    controllers: Vec<usize>,
    parts: Vec<SubBodyline>,
}

/// The common ancestor's position in `path` (the turning point).
fn turn_of(rig: &Rig, path: &[usize]) -> usize {
    path.iter()
        .enumerate()
        .min_by_key(|&(k, &c)| (rig.depth(c), k))
        .map_or(0, |(k, _)| k)
}

impl Bodyline {
    /// The bodyline from `from` to `to` along the hierarchy, directed.
    pub fn between(rig: &Rig, from: usize, to: usize) -> Result<Self, SelectError> {
        for c in [from, to] {
            if c >= rig.len() {
                return Err(SelectError::NoController(c));
            }
        }
        let path = rig.path(from, to).ok_or_else(|| SelectError::NoPath {
            from: rig.name(from).into(),
            to: rig.name(to).into(),
        })?;
        let turn = turn_of(rig, &path);
        let keep = |s: &[usize]| -> Vec<usize> {
            s.iter()
                .copied()
                .filter(|&c| !rig.is_separator(c))
                .collect()
        };
        let (up, down) = (keep(&path[..=turn]), keep(&path[turn..]));
        let mut parts = Vec::new();
        // A part made only of the join adds nothing to the other part.
        if up.iter().any(|c| !down.contains(c)) {
            parts.push(SubBodyline {
                controllers: up,
                direction: Direction::Up,
            });
        }
        if down
            .iter()
            .any(|c| !parts.iter().any(|p| p.controllers.contains(c)))
            || parts.is_empty()
        {
            parts.push(SubBodyline {
                controllers: down,
                direction: Direction::Down,
            });
        }
        Ok(Self {
            controllers: keep(&path),
            parts,
        })
    }

    /// The "one limb" bodyline ending at `end` (§7.1: a non-maximal
    /// bodyline selected by its extremity), directed towards `end`. It
    /// starts at the first controller of `end`'s limb when the rig names
    /// limbs; otherwise at the branching controller the unbranched chain
    /// ending at `end` hangs from (e.g. the chest for a wrist). A chain of
    /// one controller is extended to its parent.
    pub fn from_end(rig: &Rig, end: usize) -> Result<Self, SelectError> {
        if end >= rig.len() {
            return Err(SelectError::NoController(end));
        }
        let real_parent = |c: usize| rig.ancestors(c).find(|&a| !rig.is_separator(a));
        let mut start = end;
        match rig.limb(end) {
            Some(limb) => {
                while let Some(p) = real_parent(start).filter(|&p| rig.limb(p) == Some(limb)) {
                    start = p;
                }
            }
            None => {
                while let Some(p) = rig.parent(start) {
                    let branching = rig.children(p).len() > 1 || rig.is_separator(p);
                    start = p;
                    if branching {
                        break;
                    }
                }
                if rig.is_separator(start) {
                    start = real_parent(start).unwrap_or(end);
                }
            }
        }
        if start == end {
            start = real_parent(end).ok_or_else(|| SelectError::Isolated(rig.name(end).into()))?;
        }
        Self::between(rig, start, end)
    }

    /// A whole limb, from its first controller to its end (the limb's FABRIK
    /// `fk_controller` when it has one, else its deepest controller).
    pub fn limb(rig: &Rig, limb: &str) -> Result<Self, SelectError> {
        let members = rig.limb_controllers(limb);
        let end = rig
            .fabrik_effectors()
            .get(limb)
            .and_then(|e| rig.index_of(&e.fk_controller))
            .filter(|c| members.contains(c))
            .or_else(|| {
                members
                    .iter()
                    .copied()
                    .max_by_key(|&c| (rig.depth(c), usize::MAX - c))
            })
            .ok_or_else(|| SelectError::UnknownLimb(limb.into()))?;
        Self::from_end(rig, end)
    }

    /// Controllers from the first end to the second.
    pub fn controllers(&self) -> &[usize] {
        &self.controllers
    }

    /// The first end (where the stroke started).
    pub fn start(&self) -> usize {
        self.controllers.first().copied().unwrap_or_default()
    }

    /// The second end (where the stroke ended).
    pub fn end(&self) -> usize {
        self.controllers.last().copied().unwrap_or_default()
    }

    /// The sub-bodylines (§2.3.2), in bodyline order: one when the path
    /// only goes up or only down, two when it turns at a common ancestor.
    pub fn sub_bodylines(&self) -> &[SubBodyline] {
        &self.parts
    }

    /// The same controllers selected the other way round.
    pub fn reversed(&self) -> Self {
        let mut controllers = self.controllers.clone();
        controllers.reverse();
        let parts = self
            .parts
            .iter()
            .rev()
            .map(|p| SubBodyline {
                controllers: p.controllers.iter().rev().copied().collect(),
                direction: match p.direction {
                    Direction::Up => Direction::Down,
                    Direction::Down => Direction::Up,
                },
            })
            .collect();
        Self { controllers, parts }
    }

    /// Controller names, in bodyline order.
    pub fn names<'a>(&self, rig: &'a Rig) -> Vec<&'a str> {
        self.controllers.iter().map(|&c| rig.name(c)).collect()
    }
}

/// Controllers that may end a bodyline of the given kind, ascending.
/// Separators never are (they have no position of their own).
pub fn end_controllers(rig: &Rig, set: EndSet) -> Vec<usize> {
    let real = |c: usize| !rig.is_separator(c);
    match set {
        EndSet::All => (0..rig.len()).filter(|&c| real(c)).collect(),
        EndSet::Maximal => {
            // In the maximal hierarchy: flagged, and every ancestor too.
            let mut inside = vec![false; rig.len()];
            for c in rig.topological_order() {
                let parent_in = rig.parent(c).is_none_or(|p| inside[p]);
                inside[c] = parent_in && rig.flags(c).maximal_bodylines;
            }
            // A leaf of it: no real descendant inside (children come later).
            let mut below = vec![false; rig.len()];
            for c in rig.topological_order().rev() {
                if let Some(p) = rig.parent(c) {
                    below[p] |= below[c] || (inside[c] && real(c));
                }
            }
            (0..rig.len())
                .filter(|&c| inside[c] && real(c) && !below[c])
                .collect()
        }
    }
}

/// A bodyline chosen by a stroke, with the scoring that chose it.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The directed bodyline.
    pub bodyline: Bodyline,
    /// §3.1 score: `start_distance + end_distance` (pixels).
    pub score: f32,
    /// Pixels from the stroke start to the first end.
    pub start_distance: f32,
    /// Pixels from the stroke end to the second end.
    pub end_distance: f32,
}

/// Item rows of one candidate: `ends`' world positions, padded to `rows`.
pub fn candidate_rows(
    world: &[Vec3],
    ends: &[usize],
    candidate: u32,
    rows: usize,
) -> Vec<ScoreItem> {
    let mut out: Vec<ScoreItem> = ends
        .iter()
        .map(|&c| ScoreItem {
            position: world[c].to_array(),
            candidate,
        })
        .collect();
    out.resize(
        rows.max(ends.len()),
        ScoreItem {
            position: [0.0; 3],
            candidate: SCORE_SKIP,
        },
    );
    out
}

/// Parameters for a scoring batch seen by `camera`.
pub fn score_params(
    camera: &Camera,
    controllers: usize,
    tile: usize,
    candidates: usize,
) -> ScoreParams {
    ScoreParams {
        view_proj: camera.to_gpu().view_proj,
        viewport: camera.viewport.to_array(),
        controllers: controllers as u32,
        tile: tile as u32,
        candidate_count: candidates as u32,
        pad: [0; 3],
    }
}

/// Turns a kernel result for one candidate into its bodyline: `ends` is the
/// candidate's row → controller map.
pub fn selection_from(rig: &Rig, ends: &[usize], out: &ScoreOut) -> Result<Selection, SelectError> {
    let end_of = |row: u32| {
        ends.get(row as usize)
            .copied()
            .ok_or(SelectError::NothingVisible)
    };
    let (a, b) = (end_of(out.start)?, end_of(out.end)?);
    let bodyline = if a == b {
        Bodyline::from_end(rig, a)?
    } else {
        Bodyline::between(rig, a, b)?
    };
    Ok(Selection {
        bodyline,
        score: out.score,
        start_distance: out.start_distance,
        end_distance: out.end_distance,
    })
}

/// Selects the bodyline a stroke means on one character (§2.2): `world`
/// holds one position per controller, `offset` is the screen-space offset
/// it is drawn with (zero for the character itself, see
/// [`crate::tools::ghost`]). Runs the scoring kernel on one candidate
/// through `runner`.
pub fn select<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    world: &[Vec3],
    camera: &Camera,
    offset: Vec2,
    stroke: &Stroke,
    set: EndSet,
) -> Result<Selection, SelectError> {
    camera.check()?;
    if world.len() != rig.len() {
        return Err(SelectError::PoseSize {
            what: "character pose".into(),
            expected: rig.len(),
            found: world.len(),
        });
    }
    let ends = end_controllers(rig, set);
    if ends.is_empty() {
        return Err(SelectError::NoEnds(set));
    }
    let pts = stroke.points();
    let (first, last) = (pts[0], pts[pts.len() - 1]);
    let table = [ScoreCandidate {
        start: first.to_array(),
        end: last.to_array(),
        offset: offset.to_array(),
        pad: [0; 2],
    }];
    let items = candidate_rows(world, &ends, 0, ends.len());
    let params = score_params(camera, ends.len(), 1, 1);
    let mut out = [ScoreOut::default()];
    runner.run::<Score>(&params, &table, &items, &mut out)?;
    if out[0].scored == 0 {
        return Err(SelectError::NothingVisible);
    }
    selection_from(rig, &ends, &out[0])
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;
    use crate::model::pose::Pose;
    use croquis_reference::kernel::CpuRunner;

    fn names(rig: &Rig, c: &[usize]) -> Vec<String> {
        c.iter().map(|&i| rig.name(i).to_owned()).collect()
    }

    #[test]
    fn foot_to_hand_splits_at_the_cog() {
        let rig = demo::rig().unwrap();
        let (f, h) = (
            rig.index_of("FootL").unwrap(),
            rig.index_of("HandR").unwrap(),
        );
        let b = Bodyline::between(&rig, f, h).unwrap();
        assert_eq!(
            b.names(&rig),
            [
                "FootL",
                "KneeL",
                "HipL",
                "COG",
                "Pelvis",
                "Spine",
                "Chest",
                "ShoulderR",
                "ElbowR",
                "HandR"
            ],
            "path without the separator"
        );
        let parts = b.sub_bodylines();
        assert_eq!(parts.len(), 2, "leg + bust-arm");
        assert_eq!(
            names(&rig, &parts[0].controllers),
            ["FootL", "KneeL", "HipL", "COG"],
            "leg"
        );
        assert_eq!(parts[0].direction, Direction::Up, "leg runs up");
        assert_eq!(
            parts[1].controllers[0],
            rig.index_of("COG").unwrap(),
            "join shared"
        );
        assert_eq!(parts[1].direction, Direction::Down, "bust-arm runs down");
        let r = b.reversed();
        assert_eq!(r.start(), h, "reversed start");
        assert_eq!(
            r,
            Bodyline::between(&rig, h, f).unwrap(),
            "reversed = selected backwards"
        );
    }

    #[test]
    fn straight_paths_have_one_part_and_limbs_work() {
        let rig = demo::rig().unwrap();
        let cog = rig.index_of("COG").unwrap();
        let head = rig.index_of("Head").unwrap();
        let b = Bodyline::between(&rig, cog, head).unwrap();
        assert_eq!(b.sub_bodylines().len(), 1, "only down");
        let arm = Bodyline::limb(&rig, "ArmL").unwrap();
        assert_eq!(arm.names(&rig), ["ShoulderL", "ElbowL", "HandL"], "one arm");
        let hand = rig.index_of("HandL").unwrap();
        assert_eq!(
            Bodyline::from_end(&rig, hand).unwrap(),
            arm,
            "by its extremity"
        );
        assert!(
            matches!(
                Bodyline::limb(&rig, "Tail"),
                Err(SelectError::UnknownLimb(_))
            ),
            "no tail"
        );
        assert!(
            matches!(
                Bodyline::between(&rig, 0, 99),
                Err(SelectError::NoController(99))
            ),
            "range"
        );
    }

    #[test]
    fn maximal_ends_honour_the_flag() {
        let mut rig = demo::rig().unwrap();
        let leaves = end_controllers(&rig, EndSet::Maximal);
        assert_eq!(
            names(&rig, &leaves),
            ["FootL", "FootR", "Head", "HandL", "HandR"],
            "leaves"
        );
        assert_eq!(
            end_controllers(&rig, EndSet::All).len(),
            18,
            "all but the separator"
        );
        // Unflagged hand and finger: the elbow ends maximal bodylines.
        use crate::model::rig::{ControllerFlags, ControllerSpec};
        use crate::model::transform::Transform;
        let off = ControllerFlags {
            maximal_bodylines: false,
            ..ControllerFlags::default()
        };
        let bone = |n: &str, p: Option<usize>| ControllerSpec::bone(n, p, Transform::IDENTITY);
        let specs = vec![
            bone("COG", None),
            bone("Elbow", Some(0)),
            ControllerSpec {
                flags: off,
                ..bone("Hand", Some(1))
            },
            ControllerSpec {
                flags: off,
                ..bone("Finger", Some(2))
            },
            ControllerSpec {
                separator: true,
                ..bone("sep", Some(0))
            },
            bone("Foot", Some(4)),
        ];
        rig = Rig::from_controllers(specs, Default::default()).unwrap();
        let leaves = end_controllers(&rig, EndSet::Maximal);
        assert_eq!(names(&rig, &leaves), ["Elbow", "Foot"], "flag honoured");
        let all = end_controllers(&rig, EndSet::All);
        assert_eq!(
            names(&rig, &all),
            ["COG", "Elbow", "Hand", "Finger", "Foot"],
            "all"
        );
        let (f, e) = (
            rig.index_of("Finger").unwrap(),
            rig.index_of("Foot").unwrap(),
        );
        assert_eq!(
            Bodyline::between(&rig, e, f).unwrap().names(&rig),
            ["Foot", "COG", "Elbow", "Hand", "Finger"],
            "a finger is reachable in all-controller mode"
        );
    }

    #[test]
    fn stroke_selects_directed_bodyline() {
        let (rig, clip) = demo::character();
        let cam = demo::camera();
        let world = clip.sample(&rig, 0.0).world_positions(&rig);
        let px = |n: &str| Vec2::from(cam.world_to_screen(world[rig.index_of(n).unwrap()]).pixel);
        let stroke = Stroke::from_points(&[px("FootL") + 3.0, px("HandR") - 2.0]).unwrap();
        let s = select(
            &mut CpuRunner::Seq,
            &rig,
            &world,
            &cam,
            Vec2::ZERO,
            &stroke,
            EndSet::Maximal,
        )
        .unwrap();
        assert_eq!(s.bodyline.start(), rig.index_of("FootL").unwrap(), "start");
        assert_eq!(s.bodyline.end(), rig.index_of("HandR").unwrap(), "end");
        assert!(s.score < 8.0 && s.score > 0.0, "score {}", s.score);
        let rest = Pose::rest(&rig).world_positions(&rig);
        let short = select(
            &mut CpuRunner::Seq,
            &rig,
            &rest,
            &cam,
            Vec2::ZERO,
            &stroke,
            EndSet::All,
        );
        assert!(short.is_ok(), "all-controller mode works on rest pose");
        assert!(
            matches!(
                select(
                    &mut CpuRunner::Seq,
                    &rig,
                    &world[..3],
                    &cam,
                    Vec2::ZERO,
                    &stroke,
                    EndSet::All
                ),
                Err(SelectError::PoseSize { .. })
            ),
            "pose size checked"
        );
    }
}
