//! A built-in demo character, defined by the project itself: a small
//! humanoid (≈1.7 m, Y up, facing +Z) with a separator between chest and
//! arms as in annex B, FABRIK effectors on the four limbs, a procedural
//! walk cycle, and a camera framing it. It lets the CLI, tests and benches
//! run without any third-party file.

use crate::model::camera::Camera;
use crate::model::camera::CameraTrack;
use crate::model::clip::{translation_curves, Clip, RotationKey, RotationTrack};
use crate::model::error::ModelError;
use crate::model::rig::{ControllerSpec, FabrikEffector, Rig};
use crate::model::stroke::StrokeSample;
use crate::model::transform::Transform;
use crate::tools::ghost;
use crate::tools::select::{Scene, SceneCharacter};
use crate::tools::trajectory::space::controller_trail;
use crate::tools::trajectory::{EditOptions, EditRequest, Space, TrajectoryError};
use glam::{Quat, Vec2, Vec3};
use std::collections::BTreeMap;
use std::f32::consts::TAU;

/// Frames in one walk cycle (the last frame equals the first).
pub const WALK_FRAMES: u32 = 48;
/// Frame rate of the walk clip.
pub const WALK_FPS: f32 = 24.0;
/// Demo viewport size in pixels.
pub const VIEWPORT: Vec2 = Vec2::new(960.0, 540.0);

/// (name, parent, limb, separator, rest translation)
type Row = (
    &'static str,
    Option<&'static str>,
    Option<&'static str>,
    bool,
    [f32; 3],
);

const CONTROLLERS: [Row; 19] = [
    ("COG", None, None, false, [0.0, 0.95, 0.0]),
    ("HipL", Some("COG"), Some("LegL"), false, [0.1, -0.05, 0.0]),
    (
        "KneeL",
        Some("HipL"),
        Some("LegL"),
        false,
        [0.0, -0.42, 0.0],
    ),
    (
        "FootL",
        Some("KneeL"),
        Some("LegL"),
        false,
        [0.0, -0.42, 0.0],
    ),
    ("HipR", Some("COG"), Some("LegR"), false, [-0.1, -0.05, 0.0]),
    (
        "KneeR",
        Some("HipR"),
        Some("LegR"),
        false,
        [0.0, -0.42, 0.0],
    ),
    (
        "FootR",
        Some("KneeR"),
        Some("LegR"),
        false,
        [0.0, -0.42, 0.0],
    ),
    (
        "Pelvis",
        Some("COG"),
        Some("Chest"),
        false,
        [0.0, 0.05, 0.0],
    ),
    (
        "Spine",
        Some("Pelvis"),
        Some("Chest"),
        false,
        [0.0, 0.17, 0.0],
    ),
    (
        "Chest",
        Some("Spine"),
        Some("Chest"),
        false,
        [0.0, 0.18, 0.0],
    ),
    ("Neck", Some("Chest"), Some("Head"), false, [0.0, 0.15, 0.0]),
    ("Head", Some("Neck"), Some("Head"), false, [0.0, 0.2, 0.0]),
    ("chest_arms_sep", Some("Chest"), None, true, [0.0, 0.0, 0.0]),
    (
        "ShoulderL",
        Some("chest_arms_sep"),
        Some("ArmL"),
        false,
        [0.18, 0.1, 0.0],
    ),
    (
        "ElbowL",
        Some("ShoulderL"),
        Some("ArmL"),
        false,
        [0.0, -0.28, 0.0],
    ),
    (
        "HandL",
        Some("ElbowL"),
        Some("ArmL"),
        false,
        [0.0, -0.26, 0.0],
    ),
    (
        "ShoulderR",
        Some("chest_arms_sep"),
        Some("ArmR"),
        false,
        [-0.18, 0.1, 0.0],
    ),
    (
        "ElbowR",
        Some("ShoulderR"),
        Some("ArmR"),
        false,
        [0.0, -0.28, 0.0],
    ),
    (
        "HandR",
        Some("ElbowR"),
        Some("ArmR"),
        false,
        [0.0, -0.26, 0.0],
    ),
];

/// The demo rig (19 controllers, one of them the separator).
pub fn rig() -> Result<Rig, ModelError> {
    let index = |name: &str| CONTROLLERS.iter().position(|c| c.0 == name);
    let specs = CONTROLLERS
        .iter()
        .map(|&(name, parent, limb, separator, t)| ControllerSpec {
            limb: limb.map(str::to_owned),
            separator,
            ..ControllerSpec::bone(
                name,
                parent.and_then(index),
                Transform::from_translation(Vec3::from(t)),
            )
        })
        .collect();
    let effectors = [
        ("ArmL", "HandL"),
        ("ArmR", "HandR"),
        ("LegL", "FootL"),
        ("LegR", "FootR"),
    ]
    .into_iter()
    .map(|(limb, fk)| {
        let effector = FabrikEffector {
            fk_controller: fk.to_owned(),
            ik_controller: Some(format!("{fk}_IK")),
            pole_vector: Some(format!("{fk}_PV")),
        };
        (limb.to_owned(), effector)
    })
    .collect::<BTreeMap<_, _>>();
    Rig::from_controllers(specs, effectors)
}

/// An in-place walk cycle: hips and shoulders swing in opposition about X,
/// knees and elbows bend, the COG bobs twice per cycle. Keys every 4
/// frames; the cycle loops (frame 48 = frame 0).
pub fn walk(rig: &Rig) -> Result<Clip, ModelError> {
    let mut clip = Clip::new("walk", WALK_FPS, rig.len())?;
    let frames: Vec<f32> = (0..=WALK_FRAMES).step_by(4).map(|f| f as f32).collect();
    let phase = |f: f32| TAU * f / WALK_FRAMES as f32;
    // Angles in radians as a function of the phase; negative X rotation
    // swings a limb forward (+Z).
    let swing = 0.45;
    let channels: [(&str, &dyn Fn(f32) -> f32); 8] = [
        ("HipL", &|p: f32| -swing * p.sin()),
        ("HipR", &|p: f32| swing * p.sin()),
        ("KneeL", &|p: f32| 0.35 * (1.0 - (p - 0.6).cos())),
        ("KneeR", &|p: f32| 0.35 * (1.0 + (p - 0.6).cos())),
        ("ShoulderL", &|p: f32| 0.6 * swing * p.sin()),
        ("ShoulderR", &|p: f32| -0.6 * swing * p.sin()),
        ("ElbowL", &|p: f32| -0.25 - 0.15 * p.sin()),
        ("ElbowR", &|p: f32| -0.25 + 0.15 * p.sin()),
    ];
    for (name, angle) in channels {
        let i = rig.require(name)?;
        let keys = frames
            .iter()
            .map(|&f| RotationKey {
                frame: f,
                value: Quat::from_rotation_x(angle(phase(f))),
            })
            .collect();
        clip.track_mut(i).rotation = Some(RotationTrack::new(keys)?);
    }
    let cog = rig.require("COG")?;
    let rest = rig.rest(cog).translation;
    let bob: Vec<(f32, Vec3)> = frames
        .iter()
        .map(|&f| {
            (
                f,
                rest + Vec3::new(0.0, 0.025 * (2.0 * phase(f)).cos(), 0.0),
            )
        })
        .collect();
    clip.track_mut(cog).translation = translation_curves(&bob)?;
    let pelvis = rig.require("Pelvis")?;
    let sway = frames
        .iter()
        .map(|&f| RotationKey {
            frame: f,
            value: Quat::from_rotation_y(0.12 * phase(f).sin()),
        })
        .collect();
    clip.track_mut(pelvis).rotation = Some(RotationTrack::new(sway)?);
    Ok(clip)
}

/// The demo rig and its walk cycle.
#[allow(clippy::expect_used)] // Constant data, checked by this module's test.
pub fn character() -> (Rig, Clip) {
    let rig = rig().expect("the demo rig is valid");
    let clip = walk(&rig).expect("the demo walk is valid");
    (rig, clip)
}

/// A 3/4 front view framing the whole character, 960×540.
pub fn camera() -> Camera {
    Camera::look_at(
        Vec3::new(2.2, 1.4, 3.6),
        Vec3::new(0.0, 0.9, 0.0),
        40f32.to_radians(),
        VIEWPORT,
    )
}

/// The demo character repeated `n` times, `spacing` metres apart along X
/// (centred), at `current` with ghosts at `ghost_frames`: the built-in
/// multi-character scene of the CLI and tests.
pub fn scene(
    n: usize,
    spacing: f32,
    current: f32,
    ghost_frames: &[f32],
    offset: ghost::ScreenSpaceOffset,
) -> Scene {
    let (rig, clip) = character();
    let characters = (0..n)
        .map(|i| {
            let x = (i as f32 - (n as f32 - 1.0) / 2.0) * spacing;
            let mut rig = rig.clone();
            rig.set_root_parent(glam::Mat4::from_translation(glam::Vec3::new(x, 0.0, 0.0)));
            let instances = ghost::instances(&rig, &clip, current, ghost_frames, offset);
            SceneCharacter {
                name: format!("demo{i}"),
                rig,
                instances,
            }
        })
        .collect();
    let mut camera = camera();
    let eye = glam::Vec3::new(0.0, 1.3, 3.4 + 1.1 * spacing * n as f32);
    camera.view = glam::Mat4::look_at_rh(eye, glam::Vec3::new(0.0, 0.9, 0.0), glam::Vec3::Y);
    Scene { camera, characters }
}

/// The demo trajectory edit (`character`): the left hand's trail over
/// frames 4–40, lifted by 40 px and bowed upwards by up to 30 px more,
/// drawn in global space with the given (static) camera, keys reduced by
/// RDP at 5 %.
pub fn hand_request(
    rig: &Rig,
    clip: &Clip,
    camera: &Camera,
) -> Result<EditRequest, TrajectoryError> {
    const HAND: &str = "HandL";
    let (first, last) = (4, 40);
    let track = CameraTrack::fixed(*camera);
    let old = controller_trail(
        rig,
        clip,
        &[],
        HAND,
        first,
        last,
        first,
        &track,
        &Space::Global,
    )?;
    let n = old.points.len();
    let stroke: Vec<StrokeSample> = old
        .pixels()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let s = k as f32 / (n - 1).max(1) as f32;
            let lift = 40.0 + 30.0 * (std::f32::consts::PI * s).sin();
            StrokeSample {
                x: p.x,
                y: p.y - lift,
                t: k as f32 / 24.0,
                frame: None,
            }
        })
        .collect();
    Ok(EditRequest {
        controllers: vec![HAND.into()],
        first_frame: first,
        last_frame: last,
        current_frame: first,
        stroke,
        camera: track,
        space: Space::Global,
        options: EditOptions::default(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::model::pose::Pose;

    #[test]
    fn demo_is_a_humanoid_that_walks() {
        let (rig, clip) = character();
        assert_eq!(rig.len(), 19, "controllers");
        assert_eq!(rig.fabrik_effectors().len(), 4, "limbs");
        let rest = Pose::rest(&rig).world_positions(&rig);
        let top = rest.iter().map(|p| p.y).fold(f32::MIN, f32::max);
        let bottom = rest.iter().map(|p| p.y).fold(f32::MAX, f32::min);
        assert!(
            (top - bottom - 1.64).abs() < 0.05,
            "about 1.7 m tall: {}",
            top - bottom
        );
        assert_eq!(
            clip.frame_range(),
            Some((0.0, WALK_FRAMES as f32)),
            "cycle range"
        );
        let foot = rig.index_of("FootL").expect("FootL");
        let a = clip.sample(&rig, 0.0).world_positions(&rig)[foot];
        let b = clip.sample(&rig, 12.0).world_positions(&rig)[foot];
        let c = clip.sample(&rig, WALK_FRAMES as f32).world_positions(&rig)[foot];
        assert!(a.distance(b) > 0.1, "the foot moves");
        assert!(a.distance(c) < 1e-5, "the cycle loops");
        // Rig survives a JSON round trip.
        assert_eq!(
            Rig::from_json(&rig.to_json()).expect("parse"),
            rig,
            "round trip"
        );
        // Every controller projects inside the viewport.
        let cam = camera();
        for p in clip.sample(&rig, 6.0).world_positions(&rig) {
            let s = cam.world_to_screen(p);
            let v = Vec2::from(s.pixel);
            assert!(
                v.cmpge(Vec2::ZERO).all() && v.cmple(VIEWPORT).all(),
                "{v} off screen"
            );
        }
    }
}
