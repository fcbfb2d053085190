//! Posing several characters with one line of action (§3.2.2, §3.2.3).
//!
//! - **Synchronised** (a dance): the stroke picks a bodyline on the
//!   character it is drawn on, and the same bodyline (by controller names)
//!   of every character that has it is posed with the same line of action,
//!   moved on screen so that it starts where that character's bodyline
//!   starts. Root translation is off by default: with it on, the line is
//!   used where it was drawn for every character, and each character's
//!   root carries its bodyline onto that one line (the report's observation
//!   that every character then snaps onto the stroke).
//! - **Shared**: the stroke is cut into one piece per character, each piece
//!   assigned to the nearest character and selecting a bodyline there, as
//!   multi-bodyline selection does (§3.2.1); each character is posed with
//!   its own piece.
//!
//! Characters are posed at the current frame (instance 0); ghosts are not
//! candidates.

use crate::model::pose::Pose;
use crate::model::stroke::Stroke;
use crate::tools::bodyline::{Bodyline, EndSet};
use crate::tools::posing::{pose_with_loa, LoaPose, LoaPoseOptions, RootTranslation};
use crate::tools::select::{pick, select_one_stroke, select_strokes, Scene};
use crate::tools::sketch_pose::SketchPoseError;
use croquis_reference::kernel::Runner;
use glam::Vec2;

/// How one stroke poses several characters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScenePoseMode {
    /// Every character's same bodyline follows the whole line.
    Sync,
    /// Each character follows its own piece of the line.
    Shared,
}

/// One character posed by a scene pose.
#[derive(Clone, Debug)]
pub struct CharacterPose {
    /// Index of the character in the scene.
    pub character: usize,
    /// The bodyline posed.
    pub bodyline: Bodyline,
    /// The line of action it was posed with (pixels).
    pub loa: Vec<Vec2>,
    /// The posed character.
    pub posed: LoaPose,
}

/// Poses the characters of `scene` (at the poses `poses`, one per
/// character, as instance 0 shows them) with the stroke `points`.
pub fn pose_scene<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    poses: &[Pose],
    points: &[Vec2],
    mode: ScenePoseMode,
    ends: EndSet,
    options: &LoaPoseOptions,
) -> Result<Vec<CharacterPose>, SketchPoseError> {
    let stroke = Stroke::from_points(points)?;
    let pose_one =
        |character: usize, bodyline: Bodyline, loa: Vec<Vec2>, options: &LoaPoseOptions| {
            let rig = &scene.characters[character].rig;
            let posed = pose_with_loa(
                rig,
                &poses[character],
                &scene.camera,
                &bodyline,
                &loa,
                options,
            )?;
            Ok::<_, SketchPoseError>(CharacterPose {
                character,
                bodyline,
                loa,
                posed,
            })
        };
    match mode {
        ScenePoseMode::Shared => select_one_stroke(runner, scene, &stroke, ends)?
            .into_iter()
            .filter(|p| p.ghost == 0)
            .map(|p| pose_one(p.character, p.selection.bodyline, p.points, options))
            .collect(),
        ScenePoseMode::Sync => {
            let first = pick(runner, scene, &stroke, ends)?;
            let leader = &scene.characters[first.character];
            let names = first.selection.bodyline.names(&leader.rig);
            let (start, end) = (names[0], names[names.len() - 1]);
            let drawn_start = start_pixel(scene, first.character, first.selection.bodyline.start());
            let mut posed = Vec::new();
            for (c, ch) in scene.characters.iter().enumerate() {
                let (Some(a), Some(b)) = (ch.rig.index_of(start), ch.rig.index_of(end)) else {
                    continue;
                };
                let bodyline = Bodyline::between(&ch.rig, a, b)?;
                let shift = match options.root {
                    RootTranslation::None => start_pixel(scene, c, a) - drawn_start,
                    _ => Vec2::ZERO,
                };
                let loa = points.iter().map(|p| *p + shift).collect();
                posed.push(pose_one(c, bodyline, loa, options)?);
            }
            Ok(posed)
        }
    }
}

/// Shared posing with the pieces drawn apart (§3.2.1's multi-stroke
/// mode): each stroke is one piece, goes to its nearest character and
/// selects a bodyline there, and that character is posed with it.
pub fn pose_scene_strokes<R: Runner>(
    runner: &mut R,
    scene: &Scene,
    poses: &[Pose],
    strokes: &[Vec<Vec2>],
    ends: EndSet,
    options: &LoaPoseOptions,
) -> Result<Vec<CharacterPose>, SketchPoseError> {
    let strokes = strokes
        .iter()
        .map(|s| Stroke::from_points(s))
        .collect::<Result<Vec<_>, _>>()?;
    select_strokes(runner, scene, &strokes, ends)?
        .into_iter()
        .filter(|p| p.ghost == 0)
        .map(|p| {
            let rig = &scene.characters[p.character].rig;
            let posed = pose_with_loa(
                rig,
                &poses[p.character],
                &scene.camera,
                &p.selection.bodyline,
                &p.points,
                options,
            )?;
            Ok(CharacterPose {
                character: p.character,
                bodyline: p.selection.bodyline,
                loa: p.points,
                posed,
            })
        })
        .collect()
}

/// Where controller `c` of character `character` is drawn at the current
/// frame (the origin when it is behind the camera: posing then fails with
/// its own typed error).
fn start_pixel(scene: &Scene, character: usize, c: usize) -> Vec2 {
    scene.characters[character]
        .instances
        .first()
        .and_then(|i| i.screen(&scene.camera).get(c).copied().flatten())
        .unwrap_or(Vec2::ZERO)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;
    use crate::tools::ghost::ScreenSpaceOffset;
    use crate::tools::loa::CubicBez2;
    use crate::tools::posing::Mapping;
    use croquis_reference::kernel::CpuRunner;
    use croquis_reference::kernels::project::project_point;

    fn scene() -> (Scene, Vec<Pose>) {
        let scene = demo::scene(3, 1.2, 0.0, &[], ScreenSpaceOffset::default());
        let (_, clip) = demo::character();
        let poses = scene
            .characters
            .iter()
            .map(|c| clip.sample(&c.rig, 0.0))
            .collect();
        (scene, poses)
    }

    fn px(scene: &Scene, c: usize, name: &str) -> Vec2 {
        let ch = &scene.characters[c];
        ch.instances[0].screen(&scene.camera)[ch.rig.index_of(name).unwrap()].unwrap()
    }

    /// Largest distance from a posed bodyline controller to `loa`.
    fn off_line(scene: &Scene, p: &CharacterPose) -> f32 {
        let rig = &scene.characters[p.character].rig;
        let cam = scene.camera.to_gpu();
        let world = p.posed.pose.world_positions(rig);
        let line = Stroke::from_points(&p.loa).unwrap();
        p.bodyline
            .controllers()
            .iter()
            .map(|&c| {
                let q = Vec2::from(project_point(&cam, world[c]).pixel);
                (0..=400)
                    .map(|k| line.point_at(k as f32 / 400.0).distance(q))
                    .fold(f32::INFINITY, f32::min)
            })
            .fold(0.0, f32::max)
    }

    /// A bowed foot-to-head line on the middle character poses all three,
    /// each on the line moved to its own foot: moved back, the three posed
    /// bodylines coincide within 2.5 px (perspective: the side characters
    /// are seen at an angle; measured 1.9 px). How far each lies off its
    /// line is the pose tool's own (bone lengths kept, the line shorter
    /// than the bodyline: 18-20 px here), the same for all three.
    #[test]
    fn sync_poses_every_characters_bodyline_on_the_moved_line() {
        let (scene, poses) = scene();
        let (a, b) = (px(&scene, 1, "FootL"), px(&scene, 1, "Head"));
        let bow = (b - a).perp() * 0.12;
        let line = CubicBez2::new(a, a.lerp(b, 0.33) + bow, a.lerp(b, 0.66) + bow, b).flatten(48);
        let options = LoaPoseOptions {
            root: RootTranslation::None,
            ..Default::default()
        };
        let posed = pose_scene(
            &mut CpuRunner::Seq,
            &scene,
            &poses,
            &line,
            ScenePoseMode::Sync,
            EndSet::Maximal,
            &options,
        )
        .unwrap();
        assert_eq!(posed.len(), 3, "every character");
        for p in &posed {
            let shift = px(&scene, p.character, "FootL") - a;
            assert!(
                (p.loa[0] - line[0] - shift).length() < 1e-3,
                "moved to its foot"
            );
        }
        let drawn = |p: &CharacterPose| {
            let rig = &scene.characters[p.character].rig;
            let cam = scene.camera.to_gpu();
            let world = p.posed.pose.world_positions(rig);
            let shift = px(&scene, p.character, "FootL") - a;
            p.bodyline
                .controllers()
                .iter()
                .map(|&c| Vec2::from(project_point(&cam, world[c]).pixel) - shift)
                .collect::<Vec<_>>()
        };
        let leader = drawn(&posed[1]);
        let leader_off = off_line(&scene, &posed[1]);
        for p in &posed {
            let worst = drawn(p)
                .iter()
                .zip(&leader)
                .map(|(u, v)| u.distance(*v))
                .fold(0.0f32, f32::max);
            let off = off_line(&scene, p);
            eprintln!(
                "character {}: {worst} px from the leader's pose moved, {off} px off its line",
                p.character
            );
            assert!(worst < 2.5, "the same pose on every character: {worst} px");
            assert!(
                (off - leader_off).abs() < 2.5,
                "as far off the line as the leader"
            );
        }
    }

    /// With [`Mapping::OnLine`] a one-part bodyline (shoulder to hand)
    /// lies on its line: in sync each character's arm on the moved line
    /// within 1 px (perspective; measured 0.22 px), even with a line 30%
    /// longer than the arm, which the report's arc-length mapping spreads
    /// the arm along (off by more); shared with one stroke per arm, each
    /// arm on its own. A bodyline through the hips cannot: the rig's hip
    /// offset is rigid.
    #[test]
    fn on_line_mapping_puts_one_part_bodylines_on_the_line() {
        // Far enough apart that one character's arm is not nearer another's.
        let scene = demo::scene(3, 2.5, 0.0, &[], ScreenSpaceOffset::default());
        let (_, clip) = demo::character();
        let poses: Vec<Pose> = scene
            .characters
            .iter()
            .map(|c| clip.sample(&c.rig, 0.0))
            .collect();
        let options = LoaPoseOptions {
            mapping: Mapping::OnLine,
            ..Default::default()
        };
        let arc = LoaPoseOptions::default();
        let arm_line = |c: usize, stretch: f32| {
            let (a, b) = (px(&scene, c, "ShoulderL"), px(&scene, c, "HandL"));
            let b = a + (b - a) * stretch;
            let bow = (b - a).perp() * 0.12;
            CubicBez2::new(a, a.lerp(b, 0.33) + bow, a.lerp(b, 0.66) + bow, b).flatten(48)
        };
        let run = |line: &[Vec2], mode, options: &LoaPoseOptions| {
            pose_scene(
                &mut CpuRunner::Seq,
                &scene,
                &poses,
                line,
                mode,
                EndSet::All,
                options,
            )
            .unwrap()
        };
        for stretch in [1.0, 1.3] {
            let sync = run(&arm_line(1, stretch), ScenePoseMode::Sync, &options);
            assert_eq!(sync.len(), 3);
            for p in &sync {
                let off = off_line(&scene, p);
                eprintln!(
                    "sync, line ×{stretch}: character {} {off} px off",
                    p.character
                );
                assert!(
                    off < 1.0,
                    "sync, line ×{stretch}: character {} {off} px off",
                    p.character
                );
            }
        }
        // Shared, each arm's line drawn apart: each arm on its own stroke.
        let strokes: Vec<Vec<Vec2>> = (0..3).map(|c| arm_line(c, 1.2)).collect();
        let shared = pose_scene_strokes(
            &mut CpuRunner::Seq,
            &scene,
            &poses,
            &strokes,
            EndSet::All,
            &options,
        )
        .unwrap();
        assert_eq!(shared.len(), 3, "one stroke per character");
        for p in &shared {
            let off = off_line(&scene, p);
            eprintln!(
                "shared strokes: character {} {off} px off its stroke",
                p.character
            );
            assert!(
                off < 1.0,
                "shared: character {} {off} px off its stroke",
                p.character
            );
        }
        let long = run(&arm_line(1, 1.3), ScenePoseMode::Sync, &arc);
        eprintln!(
            "arc length, line ×1.3: {} px off",
            off_line(&scene, &long[1])
        );
        assert!(
            off_line(&scene, &long[1]) > 2.0,
            "arc length spreads the arm along a longer line"
        );
    }

    /// One stroke across the three characters: each poses its own piece.
    #[test]
    fn shared_gives_each_character_its_piece() {
        let (scene, poses) = scene();
        let mut pts = Vec::new();
        for c in 0..3 {
            let (a, b) = (px(&scene, c, "FootL"), px(&scene, c, "HandR"));
            pts.extend((0..=8).map(|k| a.lerp(b, k as f32 / 8.0)));
        }
        let posed = pose_scene(
            &mut CpuRunner::Seq,
            &scene,
            &poses,
            &pts,
            ScenePoseMode::Shared,
            EndSet::Maximal,
            &LoaPoseOptions::default(),
        )
        .unwrap();
        let mut chars: Vec<usize> = posed.iter().map(|p| p.character).collect();
        chars.sort_unstable();
        assert_eq!(chars, [0, 1, 2], "one pose per character");
        for p in &posed {
            assert!(p.loa.len() < pts.len(), "a piece, not the whole stroke");
        }
    }
}
