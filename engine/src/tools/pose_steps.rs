//! A pose built one line of action after another (report §8): what an
//! earlier line posed stays posed.
//!
//! Each step poses a bodyline (chosen by the stroke's ends, §2.2, or
//! given). With [`PoseSteps::keep_posed`] on (the default), the
//! controllers earlier steps posed are kept:
//! - on the new bodyline, they are left out of it: only the runs of
//!   not-yet-posed controllers at its ends are posed, each with the piece
//!   of the line drawn over it (the shoulder-to-hand run of a
//!   hand-to-head line once the spine is posed);
//! - off it, the earlier lines' ends are soft pins ([`Holds::soft_pins`]):
//!   held by FABRIK where the pose moves them, the controllers between
//!   following.
//!
//! After the first step the root stays in place (moving it would carry
//! every kept controller away). Explicit pins and IK constraints
//! ([`Holds`]) apply at every step.

use crate::model::camera::Camera;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::stroke::Stroke;
use crate::tools::bodyline::{select, Bodyline, SelectError};
use crate::tools::hold::{hold, HeldController, HoldError, Holds};
use crate::tools::posing::{
    ik_handles, pose_with_loa, screen_parameters, IkHandle, PoseError, RootTranslation,
};
use crate::tools::sketch_pose::{line_of_action, SketchOptions, SketchPoseError};
use croquis_reference::kernel::Runner;
use glam::{Vec2, Vec4Swizzles};

/// Points each piece of the line is resampled to.
const PIECE_POINTS: usize = 33;

/// A pose being built line after line.
#[derive(Clone, Debug)]
pub struct PoseSteps {
    pose: Pose,
    posed: Vec<usize>,
    ends: Vec<usize>,
    /// Keep what earlier steps posed (see the module docs).
    pub keep_posed: bool,
}

/// What one step did.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The bodyline the stroke chose (or the one given).
    pub bodyline: Bodyline,
    /// The parts of it actually posed (all of it unless earlier steps
    /// posed some of it).
    pub posed: Vec<Bodyline>,
    /// The line of action used (the stroke, or its fit), in pixels.
    pub loa: Vec<Vec2>,
    /// Every held controller and how near its place it stayed.
    pub held: Vec<HeldController>,
    /// IK handles of the limbs the step touched, from the final pose.
    pub ik: Vec<IkHandle>,
}

/// Why a step failed; the pose is left as it was.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// The stroke, selection or posing failed.
    #[error(transparent)]
    Sketch(#[from] SketchPoseError),
    /// The held controllers could not be kept.
    #[error(transparent)]
    Hold(#[from] HoldError),
    /// Every controller of the bodyline was posed by an earlier step.
    #[error(
        "every controller of `{0}` was posed by an earlier line; draw another bodyline, or \
         stop keeping what was posed"
    )]
    NothingToPose(String),
}

impl PoseSteps {
    /// Starts from `pose`, nothing posed yet.
    pub fn new(pose: Pose) -> Self {
        Self {
            pose,
            posed: Vec::new(),
            ends: Vec::new(),
            keep_posed: true,
        }
    }

    /// The pose so far.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// Controllers posed so far, in the order posed.
    pub fn posed(&self) -> &[usize] {
        &self.posed
    }

    /// Poses the next line of action `points` (pixels through `camera`):
    /// `bodyline`, or the one the stroke's ends choose.
    #[allow(clippy::too_many_arguments)]
    pub fn step<R: Runner>(
        &mut self,
        runner: &mut R,
        rig: &Rig,
        camera: &Camera,
        points: &[Vec2],
        bodyline: Option<&Bodyline>,
        options: &SketchOptions,
        holds: &Holds,
    ) -> Result<Step, StepError> {
        let sketch = |e: SketchPoseError| StepError::Sketch(e);
        let stroke = Stroke::from_points(points).map_err(|e| sketch(e.into()))?;
        let loa = line_of_action(&stroke, points, options.fit).map_err(|e| sketch(e.into()))?;
        let bodyline = match bodyline {
            Some(b) => b.clone(),
            None => {
                let world = self.pose.world_positions(rig);
                let ends = options.ends;
                select(runner, rig, &world, camera, Vec2::ZERO, &stroke, ends)
                    .map_err(|e| sketch(e.into()))?
                    .bodyline
            }
        };
        let kept: &[usize] = if self.keep_posed { &self.posed } else { &[] };
        let runs = free_runs(bodyline.controllers(), kept);
        if runs.is_empty() {
            return Err(StepError::NothingToPose(bodyline.names(rig).join(" -> ")));
        }
        let mut pose_options = options.pose;
        if !kept.is_empty() {
            pose_options.root = RootTranslation::None;
        }
        let pose_err = |e: PoseError| sketch(e.into());
        let mut pose = self.pose.clone();
        let mut parts = Vec::with_capacity(runs.len());
        if runs.len() == 1 && runs[0].len() == bodyline.controllers().len() {
            pose = pose_with_loa(rig, &pose, camera, &bodyline, &loa, &pose_options)
                .map_err(pose_err)?
                .pose;
            parts.push(bodyline.clone());
        } else {
            let cam = camera.to_gpu();
            let world = pose.world_positions(rig);
            let params =
                screen_parameters(rig, &cam, &world, bodyline.controllers()).map_err(pose_err)?;
            let line = Stroke::from_points(&loa).map_err(|e| sketch(e.into()))?;
            for run in &runs {
                let at = |c: usize| {
                    let k = bodyline.controllers().iter().position(|&x| x == c);
                    k.map_or(0.0, |k| params[k])
                };
                let (first, last) = (run[0], run[run.len() - 1]);
                let part = Bodyline::between(rig, first, last)
                    .map_err(|e: SelectError| sketch(e.into()))?;
                let (a, b) = (at(first), at(last));
                let piece: Vec<Vec2> = (0..PIECE_POINTS)
                    .map(|i| line.point_at(a + (b - a) * i as f32 / (PIECE_POINTS - 1) as f32))
                    .collect();
                pose = pose_with_loa(rig, &pose, camera, &part, &piece, &pose_options)
                    .map_err(pose_err)?
                    .pose;
                parts.push(part);
            }
        }
        let on_line: Vec<usize> = parts
            .iter()
            .flat_map(|p| p.controllers().iter().copied())
            .collect();
        let mut holds = holds.clone();
        if self.keep_posed {
            holds
                .soft_pins
                .extend(self.ends.iter().filter(|c| !on_line.contains(c)));
        }
        let held = hold(runner, rig, &self.pose, pose, &on_line, &holds)?;
        let normal = camera.to_gpu().forward.xyz();
        let ik = ik_handles(rig, &held.pose, &on_line, normal);
        self.pose = held.pose;
        for part in &parts {
            for &c in part.controllers() {
                if !self.posed.contains(&c) {
                    self.posed.push(c);
                }
            }
            for c in [part.start(), part.end()] {
                if !self.ends.contains(&c) {
                    self.ends.push(c);
                }
            }
        }
        Ok(Step {
            bodyline,
            posed: parts,
            loa,
            held: held.held,
            ik,
        })
    }
}

/// The runs of `line` at its two ends free of `kept` controllers (two
/// controllers at least each); the whole line when none is kept.
fn free_runs(line: &[usize], kept: &[usize]) -> Vec<Vec<usize>> {
    let free = |c: &usize| !kept.contains(c);
    let head: Vec<usize> = line.iter().copied().take_while(free).collect();
    if head.len() == line.len() {
        return vec![head];
    }
    let mut tail: Vec<usize> = line.iter().rev().copied().take_while(free).collect();
    tail.reverse();
    [head, tail].into_iter().filter(|r| r.len() >= 2).collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::demo;
    use crate::tools::loa::CubicBez2;
    use crate::tools::posing::LoaPoseOptions;
    use croquis_reference::kernel::CpuRunner;
    use croquis_reference::kernels::project::project_point;
    use glam::Vec3;

    struct Fixture {
        rig: Rig,
        pose: Pose,
        camera: Camera,
        height: f32,
    }

    fn fixture() -> Fixture {
        let (rig, clip) = demo::character();
        let pose = clip.sample(&rig, 0.0);
        let w = pose.world_positions(&rig);
        let ys = w.iter().map(|p| p.y);
        let height = ys.clone().fold(f32::MIN, f32::max) - ys.fold(f32::MAX, f32::min);
        Fixture {
            rig,
            pose,
            camera: demo::camera(),
            height,
        }
    }

    impl Fixture {
        fn px(&self, pose: &Pose, name: &str) -> Vec2 {
            let w = pose.world_positions(&self.rig);
            let cam = self.camera.to_gpu();
            Vec2::from(project_point(&cam, w[self.rig.require(name).unwrap()]).pixel)
        }

        fn world(&self, pose: &Pose, name: &str) -> Vec3 {
            pose.world_positions(&self.rig)[self.rig.require(name).unwrap()]
        }

        /// A curve from `from` to `to` bowed sideways by `bow` of its length.
        fn curve(&self, pose: &Pose, from: &str, to: &str, bow: f32) -> Vec<Vec2> {
            let (a, b) = (self.px(pose, from), self.px(pose, to));
            let side = (b - a).perp() * bow;
            CubicBez2 {
                p0: a,
                p1: a.lerp(b, 0.33) + side,
                p2: a.lerp(b, 0.66) + side,
                p3: b,
            }
            .flatten(32)
        }

        fn step(
            &self,
            steps: &mut PoseSteps,
            points: &[Vec2],
            holds: &Holds,
        ) -> Result<Step, StepError> {
            steps.step(
                &mut CpuRunner::Seq,
                &self.rig,
                &self.camera,
                points,
                None,
                &SketchOptions::default(),
                holds,
            )
        }
    }

    #[test]
    fn the_other_foot_stays_planted() {
        let f = fixture();
        let line = f.curve(&f.pose, "FootL", "Head", 0.25);
        let free = f
            .step(
                &mut PoseSteps::new(f.pose.clone()),
                &line,
                &Holds::default(),
            )
            .unwrap();
        let mut steps = PoseSteps::new(f.pose.clone());
        let holds = Holds {
            ik_limbs: vec!["LegR".into()],
            ..Holds::default()
        };
        let step = f.step(&mut steps, &line, &holds).unwrap();
        assert_eq!(free.bodyline, step.bodyline, "same bodyline");
        let before = f.world(&f.pose, "FootR");
        let mut free_steps = PoseSteps::new(f.pose.clone());
        f.step(&mut free_steps, &line, &Holds::default()).unwrap();
        let drift = f.world(free_steps.pose(), "FootR").distance(before);
        assert!(
            drift > 0.02 * f.height,
            "the free pose moves the foot ({drift})"
        );
        let held = f.world(steps.pose(), "FootR").distance(before);
        assert!(held <= 1e-4 * f.height, "planted foot moved {held}");
        assert!(step.held[0].kept && step.held[0].iterations > 0);
    }

    #[test]
    fn a_restored_leg_reaches_its_target_with_the_knee_in_the_line_plane() {
        let f = fixture();
        // In place, the hip stays within the leg's reach of the planted
        // foot: the constraint allows it.
        let line = f.curve(&f.pose, "FootL", "Head", 0.25);
        let options = SketchOptions {
            pose: LoaPoseOptions {
                root: RootTranslation::None,
                ..LoaPoseOptions::default()
            },
            ..SketchOptions::default()
        };
        let run = |steps: &mut PoseSteps, holds: &Holds| {
            let (rig, camera) = (&f.rig, &f.camera);
            steps.step(
                &mut CpuRunner::Seq,
                rig,
                camera,
                &line,
                None,
                &options,
                holds,
            )
        };
        let mut free = PoseSteps::new(f.pose.clone());
        run(&mut free, &Holds::default()).unwrap();
        let mut steps = PoseSteps::new(f.pose.clone());
        let holds = Holds {
            ik_limbs: vec!["LegL".into()],
            ..Holds::default()
        };
        let step = run(&mut steps, &holds).unwrap();
        assert!(step.held[0].iterations > 0, "the free pose moved the foot");
        assert!(step
            .bodyline
            .controllers()
            .contains(&f.rig.require("FootL").unwrap()));
        let target = f.world(&f.pose, "FootL");
        let foot = f.world(steps.pose(), "FootL");
        assert!(
            foot.distance(target) <= 1e-4 * f.height,
            "foot off its IK target: {} {:?}",
            foot.distance(target),
            step.held
        );
        let hip = f.world(steps.pose(), "HipL");
        let n = (target - hip)
            .cross(f.world(free.pose(), "KneeL") - hip)
            .normalize();
        let knee = (f.world(steps.pose(), "KneeL") - hip).normalize();
        let out = n.dot(knee).abs().asin().to_degrees();
        assert!(out < 1.0, "knee {out}° out of the line's plane");
    }

    #[test]
    fn a_second_line_leaves_the_first_posed() {
        let f = fixture();
        let mut steps = PoseSteps::new(f.pose.clone());
        let first = f.curve(&f.pose, "FootL", "Head", 0.2);
        f.step(&mut steps, &first, &Holds::default()).unwrap();
        let after_first = steps.pose().world_positions(&f.rig);
        let kept = steps.posed().to_vec();
        let now = steps.pose().clone();
        let second = f.curve(&now, "HandL", "Head", -0.3);
        let step = f.step(&mut steps, &second, &Holds::default()).unwrap();
        assert_eq!(step.posed.len(), 1, "only the arm run is posed");
        let arm = step.posed[0].controllers();
        assert!(arm.iter().all(|c| !kept.contains(c)), "{arm:?}");
        let w = steps.pose().world_positions(&f.rig);
        for c in kept {
            let moved = w[c].distance(after_first[c]);
            assert!(moved <= 1e-6 * f.height, "{} moved {moved}", f.rig.name(c));
        }
        let hand = f.rig.require("HandL").unwrap();
        assert!(
            w[hand].distance(after_first[hand]) > 0.01,
            "the arm was posed"
        );
    }

    #[test]
    fn an_explicit_pin_off_the_line_holds() {
        let f = fixture();
        let hand = f.rig.require("HandR").unwrap();
        let holds = Holds {
            pins: vec![hand],
            ..Holds::default()
        };
        let line = f.curve(&f.pose, "FootL", "Head", 0.1);
        let mut steps = PoseSteps::new(f.pose.clone());
        let step = f.step(&mut steps, &line, &holds).unwrap();
        let moved = f
            .world(steps.pose(), "HandR")
            .distance(f.world(&f.pose, "HandR"));
        assert!(moved <= 1e-6 * f.height, "pinned hand moved {moved}");
        assert!(step.held[0].iterations > 0, "the pose did move it");
    }

    #[test]
    fn bad_steps_are_typed_errors() {
        let f = fixture();
        let line = f.curve(&f.pose, "FootL", "Head", 0.2);
        let pin_on_line = Holds {
            pins: vec![f.rig.require("KneeL").unwrap()],
            ..Holds::default()
        };
        let mut steps = PoseSteps::new(f.pose.clone());
        let e = f.step(&mut steps, &line, &pin_on_line).unwrap_err();
        assert!(
            matches!(e, StepError::Hold(HoldError::PinOnBodyline { .. })),
            "{e}"
        );
        assert_eq!(steps.pose(), &f.pose, "a failed step changes nothing");
        let a = f.px(&f.pose, "FootL");
        let tiny = [a, a + Vec2::new(1.5, -1.5)];
        let e = f.step(&mut steps, &tiny, &Holds::default()).unwrap_err();
        assert!(
            matches!(
                e,
                StepError::Sketch(SketchPoseError::Pose(PoseError::LineTooShort { .. }))
            ),
            "{e}"
        );
        f.step(&mut steps, &line, &Holds::default()).unwrap();
        let again = f.curve(steps.pose(), "FootL", "Head", -0.2);
        let e = f.step(&mut steps, &again, &Holds::default()).unwrap_err();
        assert!(matches!(e, StepError::NothingToPose(_)), "{e}");
        let unknown = Holds {
            ik_limbs: vec!["Tail".into()],
            ..Holds::default()
        };
        let mut fresh = PoseSteps::new(f.pose.clone());
        let e = f.step(&mut fresh, &line, &unknown).unwrap_err();
        assert!(
            matches!(e, StepError::Hold(HoldError::UnknownLimb(_))),
            "{e}"
        );
    }
}
