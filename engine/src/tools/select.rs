//! Several characters, ghosts and stroke pieces (report §3.1, §3.2.1,
//! §6).
//!
//! - [`pick`] (§3.1, §6): one stroke; every character at every ghost is a
//!   candidate; the scoring kernel (kernel 3) simulates a bodyline
//!   selection on each and the lowest score wins (ties: lowest candidate
//!   index, i.e. lowest character, then the current frame before ghosts).
//! - [`select_one_stroke`] (§3.2.1): the stroke is cut into as many pieces
//!   of equal arc length as there are characters; each piece goes to the
//!   character whose root (current frame, screen space) is nearest the
//!   piece's midpoint; each piece then selects a bodyline on its character
//!   (the best of that character's ghosts, by score).
//! - [`select_strokes`]: the multi-stroke mode; each stroke is a piece, the
//!   rest is unchanged, so one character may receive several bodylines
//!   (both legs, say).
//!
//! The report words the assignment per character ("à chaque personnage le
//! morceau dont le milieu est le plus proche de sa racine"); we assign per
//! piece, as the issue asks: both agree when the nearest characters of the
//! pieces are distinct, and only the per-piece rule lets the multi-stroke
//! mode give a character more than one bodyline.
//!
//! Every function takes a [`Runner`]: the engine routes the batch (CPU for
//! small batches, Vulkan for large), a [`CpuRunner`](croquis_reference::kernel::CpuRunner)
//! forces a CPU driver.

use crate::model::camera::Camera;
use crate::model::rig::Rig;
use crate::model::stroke::Stroke;
use crate::tools::bodyline::{
    candidate_rows, end_controllers, score_params, selection_from, EndSet, SelectError, Selection,
};
use crate::tools::ghost::Ghost;
use croquis_reference::kernel::Runner;
use croquis_reference::kernels::score::{best_of, Score};
use croquis_reference::layout::{ScoreCandidate, ScoreItem, ScoreOut, ScoreParams, SCORE_SKIP};
use glam::Vec2;

/// One character of a scene and the instances a host draws of it.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneCharacter {
    /// Display name.
    pub name: String,
    /// Its controller hierarchy.
    pub rig: Rig,
    /// Index 0: the character at the current frame (offset zero); then its
    /// ghosts (see [`crate::tools::ghost::instances`]).
    pub instances: Vec<Ghost>,
}

/// Characters seen through one viewport camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The viewport camera.
    pub camera: Camera,
    /// The characters.
    pub characters: Vec<SceneCharacter>,
}

/// A bodyline chosen on one character instance for one stroke piece.
#[derive(Clone, Debug, PartialEq)]
pub struct Pick {
    /// Index of the character in the scene.
    pub character: usize,
    /// Index of the instance (0 = current frame, then ghosts).
    pub ghost: usize,
    /// Index of the stroke piece.
    pub piece: usize,
    /// The piece's points (for drawing and posing).
    pub points: Vec<Vec2>,
    /// The bodyline and its score.
    pub selection: Selection,
}

/// A scoring batch and what its rows mean.
#[derive(Clone, Debug, PartialEq)]
pub struct ScoreBatch {
    /// Push constants.
    pub params: ScoreParams,
    /// One row per real candidate.
    pub table: Vec<ScoreCandidate>,
    /// `tile × controllers` rows per work item.
    pub items: Vec<ScoreItem>,
    /// `(character, ghost, piece)` of each table row.
    pub candidates: Vec<(usize, usize, usize)>,
    /// End controllers per character (kernel row → controller index).
    pub ends: Vec<Vec<usize>>,
}

impl ScoreBatch {
    /// Builds one work item (tile) per `(piece, character)` group: the
    /// character's instances as candidates, padded to the longest one.
    pub fn new(
        scene: &Scene,
        pieces: &[(Vec2, Vec2)],
        groups: &[(usize, usize)],
        set: EndSet,
    ) -> Result<Self, SelectError> {
        let ends: Vec<Vec<usize>> = scene
            .characters
            .iter()
            .map(|c| end_controllers(&c.rig, set))
            .collect();
        for (c, ch) in scene.characters.iter().enumerate() {
            if ends[c].is_empty() {
                return Err(SelectError::NoEnds(set));
            }
            for (g, inst) in ch.instances.iter().enumerate() {
                if inst.world.len() != ch.rig.len() {
                    return Err(SelectError::PoseSize {
                        what: format!("character `{}` instance {g}", ch.name),
                        expected: ch.rig.len(),
                        found: inst.world.len(),
                    });
                }
            }
        }
        let rows = ends.iter().map(Vec::len).max().unwrap_or(1);
        let tile = scene
            .characters
            .iter()
            .map(|c| c.instances.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let pad = ScoreItem {
            position: [0.0; 3],
            candidate: SCORE_SKIP,
        };
        let (mut table, mut items, mut candidates) = (Vec::new(), Vec::new(), Vec::new());
        for &(piece, c) in groups {
            let (start, end) = pieces[piece];
            let ch = &scene.characters[c];
            for g in 0..tile {
                match ch.instances.get(g) {
                    Some(inst) => {
                        let index = table.len() as u32;
                        table.push(ScoreCandidate {
                            start: start.to_array(),
                            end: end.to_array(),
                            offset: inst.offset.to_array(),
                            pad: [0; 2],
                        });
                        candidates.push((c, g, piece));
                        items.extend(candidate_rows(&inst.world, &ends[c], index, rows));
                    }
                    None => items.extend(std::iter::repeat_n(pad, rows)),
                }
            }
        }
        let params = score_params(&scene.camera, rows, tile, table.len());
        Ok(Self {
            params,
            table,
            items,
            candidates,
            ends,
        })
    }

    /// Work items (tiles) in the batch.
    pub fn works(&self) -> usize {
        self.items.len() / (self.params.controllers as usize * self.params.tile as usize).max(1)
    }

    /// Runs the kernel through `runner`; one output per work item.
    pub fn run<R: Runner>(&self, runner: &mut R) -> Result<Vec<ScoreOut>, SelectError> {
        let mut out = vec![ScoreOut::default(); self.works()];
        runner.run::<Score>(&self.params, &self.table, &self.items, &mut out)?;
        Ok(out)
    }

    /// The pick a kernel output stands for; `None` when nothing scored.
    pub fn pick_of(
        &self,
        scene: &Scene,
        out: &ScoreOut,
        points: Vec<Vec2>,
    ) -> Result<Option<Pick>, SelectError> {
        if out.scored == 0 {
            return Ok(None);
        }
        let &(character, ghost, piece) = self
            .candidates
            .get(out.candidate as usize)
            .ok_or(SelectError::NothingVisible)?;
        let selection =
            selection_from(&scene.characters[character].rig, &self.ends[character], out)?;
        Ok(Some(Pick {
            character,
            ghost,
            piece,
            points,
            selection,
        }))
    }
}

fn check(scene: &Scene) -> Result<(), SelectError> {
    if scene.characters.is_empty() {
        return Err(SelectError::NoCharacters);
    }
    scene.camera.check()?;
    Ok(())
}

/// §3.1 / §6: the character and ghost a stroke means, and its bodyline.
pub fn pick<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    stroke: &Stroke,
    set: EndSet,
) -> Result<Pick, SelectError> {
    check(scene)?;
    let pts = stroke.points();
    let ends = [(pts[0], pts[pts.len() - 1])];
    let groups: Vec<(usize, usize)> = (0..scene.characters.len()).map(|c| (0, c)).collect();
    let batch = ScoreBatch::new(scene, &ends, &groups, set)?;
    let outs = batch.run(runner)?;
    let best = best_of(&outs).ok_or(SelectError::NothingVisible)?;
    batch
        .pick_of(scene, &best, pts)?
        .ok_or(SelectError::NothingVisible)
}

/// Cuts a stroke into `n` pieces of equal arc length (each a polyline from
/// its start point through the samples inside it to its end point).
pub fn cut(stroke: &Stroke, n: usize) -> Vec<Vec<Vec2>> {
    let total = stroke.length();
    let cum = stroke.cumulative_lengths();
    let pts = stroke.points();
    (0..n)
        .map(|k| {
            let (u0, u1) = (k as f32 / n as f32, (k + 1) as f32 / n as f32);
            let mut piece = vec![stroke.point_at(u0)];
            piece.extend(
                cum.iter()
                    .zip(&pts)
                    .filter(|(&c, _)| c > u0 * total && c < u1 * total)
                    .map(|(_, &p)| p),
            );
            piece.push(stroke.point_at(u1));
            piece
        })
        .collect()
}

/// For each point, the character whose root (first root controller, at
/// the current frame, as drawn) is nearest on screen; ties go to the lower
/// index, characters with their root behind the camera are never chosen.
pub fn nearest_characters(scene: &Scene, points: &[Vec2]) -> Vec<Option<usize>> {
    let roots: Vec<Option<Vec2>> = scene
        .characters
        .iter()
        .map(|c| {
            let root = *c.rig.roots().first()?;
            c.instances
                .first()?
                .screen(&scene.camera)
                .get(root)
                .copied()
                .flatten()
        })
        .collect();
    points
        .iter()
        .map(|p| {
            roots
                .iter()
                .enumerate()
                .filter_map(|(c, r)| r.map(|r| (c, r.distance_squared(*p))))
                .fold(None, |best: Option<(usize, f32)>, (c, d)| match best {
                    Some((_, bd)) if bd <= d => best,
                    _ => Some((c, d)),
                })
                .map(|(c, _)| c)
        })
        .collect()
}

fn select_pieces<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    pieces: Vec<Vec<Vec2>>,
    set: EndSet,
) -> Result<Vec<Pick>, SelectError> {
    let mids: Vec<Vec2> = pieces
        .iter()
        .map(|p| Stroke::from_points(p).map(|s| s.point_at(0.5)))
        .collect::<Result<_, _>>()?;
    let owners = nearest_characters(scene, &mids);
    let ends: Vec<(Vec2, Vec2)> = pieces.iter().map(|p| (p[0], p[p.len() - 1])).collect();
    let groups: Vec<(usize, usize)> = owners
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.map(|c| (k, c)))
        .collect();
    let batch = ScoreBatch::new(scene, &ends, &groups, set)?;
    let outs = batch.run(runner)?;
    let mut picks = Vec::new();
    for (out, &(k, _)) in outs.iter().zip(&groups) {
        if let Some(p) = batch.pick_of(scene, out, pieces[k].clone())? {
            picks.push(p);
        }
    }
    Ok(picks)
}

/// §3.2.1, one stroke: one piece per character, each assigned to its
/// nearest character and selecting a bodyline there. Pieces whose
/// character shows no controller in front of the camera give no pick
/// (the result may be shorter than the number of characters).
pub fn select_one_stroke<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    stroke: &Stroke,
    set: EndSet,
) -> Result<Vec<Pick>, SelectError> {
    check(scene)?;
    select_pieces(runner, scene, cut(stroke, scene.characters.len()), set)
}

/// §3.2.1, multi-stroke mode: each stroke is a piece (one bodyline each).
pub fn select_strokes<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    strokes: &[Stroke],
    set: EndSet,
) -> Result<Vec<Pick>, SelectError> {
    check(scene)?;
    if strokes.is_empty() {
        return Err(SelectError::NoStrokes);
    }
    select_pieces(
        runner,
        scene,
        strokes.iter().map(Stroke::points).collect(),
        set,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo::scene as demo_scene;
    use crate::tools::ghost::ScreenSpaceOffset;
    use croquis_reference::kernel::CpuRunner;

    fn px(scene: &Scene, c: usize, g: usize, name: &str) -> Vec2 {
        let ch = &scene.characters[c];
        ch.instances[g].screen(&scene.camera)[ch.rig.index_of(name).unwrap()].unwrap()
    }

    #[test]
    fn pick_finds_the_character_and_ghost() {
        let scene = demo_scene(3, 1.2, 0.0, &[8.0, 16.0], ScreenSpaceOffset::default());
        let stroke =
            Stroke::from_points(&[px(&scene, 2, 1, "FootL"), px(&scene, 2, 1, "Head")]).unwrap();
        let p = pick(&mut CpuRunner::Seq, &scene, &stroke, EndSet::Maximal).unwrap();
        assert_eq!((p.character, p.ghost), (2, 1), "{p:?}");
        let rig = &scene.characters[2].rig;
        assert_eq!(
            p.selection.bodyline.end(),
            rig.index_of("Head").unwrap(),
            "end"
        );
        assert!(
            p.selection.score < 1e-3,
            "exact ends: {}",
            p.selection.score
        );
    }

    #[test]
    fn one_stroke_gives_each_character_its_piece() {
        let scene = demo_scene(3, 1.2, 0.0, &[], ScreenSpaceOffset::default());
        let pts = [
            px(&scene, 0, 0, "FootL"),
            px(&scene, 0, 0, "HandR"),
            px(&scene, 1, 0, "FootL"),
            px(&scene, 1, 0, "HandR"),
            px(&scene, 2, 0, "FootL"),
            px(&scene, 2, 0, "HandR"),
        ];
        let stroke = Stroke::from_points(&pts).unwrap();
        let picks =
            select_one_stroke(&mut CpuRunner::Seq, &scene, &stroke, EndSet::Maximal).unwrap();
        assert_eq!(picks.len(), 3, "{picks:?}");
        let mut chars: Vec<usize> = picks.iter().map(|p| p.character).collect();
        chars.sort_unstable();
        assert_eq!(chars, [0, 1, 2], "each character gets a piece");
        let empty = Scene {
            characters: Vec::new(),
            ..scene
        };
        assert!(
            matches!(
                pick(&mut CpuRunner::Seq, &empty, &stroke, EndSet::All),
                Err(SelectError::NoCharacters)
            ),
            "none"
        );
    }
}
