//! Contacts between characters (§3.3): two CMU characters holding hands,
//! one wrist redrawn over 60 frames, the other's hand held to it by FABRIK
//! at every frame, the contact switched off at frame 240; halfway
//! contacts, world points, contacts that cannot be solved, the host
//! session committing every held character, and contacts held in a pose.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import;
use croquis_engine::model::clip::Clip;
use croquis_engine::model::pose::Pose;
use croquis_engine::model::rig::Rig;
use croquis_engine::session::{Session, SessionError, TrajectoryEdit};
use croquis_engine::tools::contact::{
    edit_with_contacts, Character, Contact, ContactEdit, ContactError, ContactMode, ContactTo,
};
use croquis_engine::tools::contact_pose::{hold_contacts_in_pose, PoseContacts};
use croquis_engine::tools::trajectory::{EditRequest, FollowOptions};
use croquis_reference::kernel::{CpuRunner, Runner};
use croquis_tests::{assert_no_validation_messages, data_dir, drawn_request, gpu_engine};
use glam::{Mat4, Quat, Vec3};

const FIRST: i32 = 200;
const LAST: i32 = 259;
/// The contact is on up to here, then off.
const OFF_AFTER: i32 = 240;

/// Character A at the origin and B placed so that B's left hand is on A's
/// right hand at the first frame: they hold hands, walking the same clip.
struct Pair {
    a: Rig,
    b: Rig,
    clip: Clip,
}

const WALK: &str = "bvh/cmu_131_01_start_walk_stop.bvh";

fn pair() -> Option<Pair> {
    let dir = data_dir()?;
    let scene = import::load(&dir.join(WALK), &Default::default()).unwrap();
    let (a, clip) = (scene.rig.clone(), scene.clips[0].clone());
    let at = |rig: &Rig, name: &str| world(rig, &clip, name, FIRST);
    let mut b = a.clone();
    let shift = at(&a, "RightWrist") - at(&b, "LeftWrist");
    b.set_root_parent(Mat4::from_translation(shift) * b.root_parent());
    Some(Pair { a, b, clip })
}

fn world(rig: &Rig, clip: &Clip, name: &str, frame: i32) -> Vec3 {
    let c = rig.require(name).unwrap();
    clip.sample(rig, frame as f32).world_positions(rig)[c]
}

/// Shoulder → elbow → wrist of B's left arm.
fn arm(rig: &Rig, clip: &Clip) -> f32 {
    let p = |n| world(rig, clip, n, FIRST);
    p("LeftShoulder").distance(p("LeftElbow")) + p("LeftElbow").distance(p("LeftWrist"))
}

fn request(p: &Pair) -> EditRequest {
    drawn_request(&p.a, &p.clip, "RightWrist", FIRST, LAST, 0.0)
}

fn hands(p: &Pair, mode: ContactMode) -> Contact {
    Contact {
        character: 1,
        controller: p.b.require("LeftWrist").unwrap(),
        to: ContactTo::Controller {
            character: 0,
            controller: p.a.require("RightWrist").unwrap(),
        },
        first: FIRST,
        last: OFF_AFTER,
        mode,
    }
}

fn solve<R: Runner>(
    runner: &mut R,
    p: &Pair,
    contacts: &[Contact],
) -> Result<ContactEdit, ContactError> {
    let characters = characters(p);
    edit_with_contacts(
        runner,
        &characters,
        0,
        &request(p),
        &FollowOptions::default(),
        contacts,
    )
}

fn characters(p: &Pair) -> [Character<'_>; 2] {
    [
        Character {
            rig: &p.a,
            clip: &p.clip,
        },
        Character {
            rig: &p.b,
            clip: &p.clip,
        },
    ]
}

fn clip_of(done: &ContactEdit, c: usize) -> &Clip {
    &done.solved[c].as_ref().expect("moved").clip
}

/// Per frame of the interval: A's right hand and B's left hand, after.
fn hand_paths(p: &Pair, done: &ContactEdit) -> Vec<(Vec3, Vec3)> {
    (FIRST..=LAST)
        .map(|f| {
            (
                world(&p.a, clip_of(done, 0), "RightWrist", f),
                world(&p.b, clip_of(done, 1), "LeftWrist", f),
            )
        })
        .collect()
}

/// Held within 1e-4 × arm while on, still where it was left after; both
/// hands really moved; B's bones kept their lengths.
fn assert_held(label: &str, p: &Pair, done: &ContactEdit) -> f32 {
    let arm = arm(&p.b, &p.clip);
    let paths = hand_paths(p, done);
    let off = (OFF_AFTER - FIRST) as usize;
    let held = paths[..=off]
        .iter()
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    let left = paths[off].1;
    let still = paths[off + 1..]
        .iter()
        .map(|(_, b)| b.distance(left))
        .fold(0.0f32, f32::max);
    let moved = (FIRST..=LAST)
        .map(|f| {
            world(&p.b, clip_of(done, 1), "LeftWrist", f).distance(world(
                &p.b,
                &p.clip,
                "LeftWrist",
                f,
            ))
        })
        .fold(0.0f32, f32::max);
    let apart_after = paths[off + 1..]
        .iter()
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    let mut bones = 0.0f32;
    for f in FIRST..=LAST {
        for pair in [["LeftShoulder", "LeftElbow"], ["LeftElbow", "LeftWrist"]] {
            let len =
                |clip: &Clip| world(&p.b, clip, pair[0], f).distance(world(&p.b, clip, pair[1], f));
            bones = bones.max((len(clip_of(done, 1)) - len(&p.clip)).abs() / arm);
        }
    }
    eprintln!(
        "{label}: arm {arm:.3}; hands apart ≤ {:.2e} × arm while held (contact_error {:.2e}), \
         left hand still within {:.2e} × arm after frame {OFF_AFTER}, moved up to {:.3} × arm, \
         hands {:.3} × arm apart after release; bone lengths within {bones:.1e} × arm",
        held / arm,
        done.contact_error[0] / arm,
        still / arm,
        moved / arm,
        apart_after / arm
    );
    assert!(
        held <= 1e-4 * arm,
        "{label}: hands {held} apart (arm {arm})"
    );
    assert!(
        (done.contact_error[0] - held).abs() <= 1e-6 * arm,
        "{label}: the reported contact error is the measured one"
    );
    assert!(
        still <= 1e-4 * arm,
        "{label}: the released hand drifted {still}"
    );
    assert!(
        moved >= 0.05 * arm,
        "{label}: the held hand was carried ({moved})"
    );
    assert!(bones <= 1e-5, "{label}: bone lengths kept ({bones})");
    held
}

#[test]
fn two_cmu_characters_hold_hands_while_one_wrist_is_redrawn() {
    let Some(p) = pair() else { return };
    let done = solve(&mut CpuRunner::Fast, &p, &[hands(&p, ContactMode::Follow)]).unwrap();
    assert_held("follow, cpu", &p, &done);
    // A leads: its wrist goes where the stroke says, as without contacts.
    let alone = solve(&mut CpuRunner::Fast, &p, &[]).unwrap();
    assert!(
        clip_of(&done, 0) == clip_of(&alone, 0),
        "the leader is solved as if alone"
    );
    assert!(
        alone.solved[1].is_none(),
        "without a contact B is left alone"
    );
    // Outside the interval B plays its own animation.
    let out = world(&p.b, clip_of(&done, 1), "LeftWrist", FIRST - 20);
    let before = world(&p.b, &p.clip, "LeftWrist", FIRST - 20);
    assert!(
        out.distance(before) < 1e-5 * arm(&p.b, &p.clip),
        "frames outside the edit kept"
    );
}

#[test]
fn vulkan_holds_the_same_hands() {
    let Some(p) = pair() else { return };
    let Some(mut engine) = gpu_engine() else {
        return;
    };
    let contact = [hands(&p, ContactMode::Follow)];
    let gpu = solve(&mut engine, &p, &contact).unwrap();
    assert_held("follow, vulkan", &p, &gpu);
    let cpu = solve(&mut CpuRunner::Fast, &p, &contact).unwrap();
    let worst = hand_paths(&p, &cpu)
        .iter()
        .zip(hand_paths(&p, &gpu))
        .map(|(c, g)| c.0.distance(g.0).max(c.1.distance(g.1)))
        .fold(0.0f32, f32::max);
    let arm = arm(&p.b, &p.clip);
    eprintln!("contacts: cpu vs vulkan hands ≤ {:.2e} × arm", worst / arm);
    assert!(worst <= 1e-4 * arm, "backends agree: {worst}");
    assert_no_validation_messages(&engine);
}

#[test]
fn halfway_hands_meet_between_the_stroke_and_the_other_hand() {
    let Some(p) = pair() else { return };
    let done = solve(&mut CpuRunner::Fast, &p, &[hands(&p, ContactMode::Halfway)]).unwrap();
    assert_held("halfway, cpu", &p, &done);
    let arm = arm(&p.b, &p.clip);
    let targets = &done.edit.controllers[0].targets;
    let mut worst = 0.0f32;
    for f in FIRST..=OFF_AFTER {
        let k = (f - FIRST) as usize;
        let meet = (targets[k] + world(&p.b, &p.clip, "LeftWrist", f)) * 0.5;
        worst = worst.max(world(&p.a, clip_of(&done, 0), "RightWrist", f).distance(meet));
    }
    eprintln!(
        "halfway: A's hand ≤ {:.2e} × arm from the midpoint",
        worst / arm
    );
    assert!(worst <= 1e-3 * arm, "A meets B halfway: {worst}");
}

#[test]
fn a_hand_pinned_to_a_point_stays_there() {
    let Some(p) = pair() else { return };
    // A prop where B's hand passes mid-edit, a little higher: within reach
    // over the whole interval while B walks on.
    let point = world(&p.b, &p.clip, "LeftWrist", FIRST + 20) + Vec3::new(0.0, 1.0, 0.0);
    let pin = Contact {
        to: ContactTo::Point(point),
        ..hands(&p, ContactMode::Follow)
    };
    let done = solve(&mut CpuRunner::Fast, &p, &[pin]).unwrap();
    let arm = arm(&p.b, &p.clip);
    let b = done.solved[1].as_ref().unwrap();
    assert_eq!(b.unreached_frames, 0, "the point is within reach");
    let worst = (FIRST..=LAST)
        .map(|f| world(&p.b, clip_of(&done, 1), "LeftWrist", f).distance(point))
        .fold(0.0f32, f32::max);
    eprintln!("pinned to a point: ≤ {:.2e} × arm", worst / arm);
    assert!(
        worst <= 1e-4 * arm,
        "on the point, and held there after: {worst}"
    );
}

#[test]
fn contacts_that_cannot_be_solved_are_typed_errors() {
    let Some(p) = pair() else { return };
    let runner = &mut CpuRunner::Seq;
    let base = hands(&p, ContactMode::Follow);
    let a_wrist = p.a.require("RightWrist").unwrap();
    let b_wrist = p.b.require("LeftWrist").unwrap();
    let cases: Vec<(&str, Vec<Contact>)> = vec![
        (
            "outside the interval",
            vec![Contact {
                last: LAST + 1,
                ..base
            }],
        ),
        (
            "reversed",
            vec![Contact {
                first: 230,
                last: 220,
                ..base
            }],
        ),
        (
            "edited end",
            vec![Contact {
                character: 0,
                controller: a_wrist,
                to: ContactTo::Point(Vec3::ZERO),
                ..base
            }],
        ),
        ("overlap", vec![base, Contact { first: 230, ..base }]),
        (
            "cycle",
            vec![
                base,
                Contact {
                    character: 0,
                    controller: p.a.require("LeftWrist").unwrap(),
                    to: ContactTo::Controller {
                        character: 1,
                        controller: b_wrist,
                    },
                    ..base
                },
            ],
        ),
        (
            "same character",
            vec![Contact {
                to: ContactTo::Controller {
                    character: 1,
                    controller: p.b.require("RightWrist").unwrap(),
                },
                ..base
            }],
        ),
        (
            "halfway to a point",
            vec![Contact {
                to: ContactTo::Point(Vec3::ONE),
                mode: ContactMode::Halfway,
                ..base
            }],
        ),
        (
            "NaN point",
            vec![Contact {
                to: ContactTo::Point(Vec3::NAN),
                ..base
            }],
        ),
        (
            "root end",
            vec![Contact {
                controller: 0,
                ..base
            }],
        ),
        (
            "no such character",
            vec![Contact {
                character: 5,
                ..base
            }],
        ),
    ];
    for (label, contacts) in cases {
        let err = solve(runner, &p, &contacts).expect_err(label);
        eprintln!("{label}: {err}");
        let expected = match label {
            "outside the interval" => matches!(err, ContactError::Frames { .. }),
            "reversed" => matches!(err, ContactError::Reversed { .. }),
            "edited end" => matches!(err, ContactError::EditedEnd { .. }),
            "overlap" => matches!(err, ContactError::Overlap { a: 0, b: 1, .. }),
            "cycle" => matches!(err, ContactError::Cycle(ref c) if c == &[0, 1]),
            "same character" => matches!(err, ContactError::SameCharacter { .. }),
            "halfway to a point" => matches!(err, ContactError::HalfwayLeader { .. }),
            "NaN point" => matches!(err, ContactError::NonFinitePoint { .. }),
            "root end" => matches!(err, ContactError::RootEnd { .. }),
            _ => matches!(err, ContactError::NotInScene { .. }),
        };
        assert!(expected, "{label}: {err:?}");
    }
}

#[test]
fn a_session_commits_every_held_character_and_undoes_them_apart() {
    let Some(p) = pair() else { return };
    let path = data_dir().unwrap().join(WALK);
    let mut session = Session::new(CpuRunner::Fast);
    let a = session.load_path(&path, 0).unwrap();
    let mut placed = import::load(&path, &Default::default()).unwrap();
    placed.rig = p.b.clone();
    let b = session.add(placed, 0).unwrap();
    let held = [hands(&p, ContactMode::Follow)];
    let edit = TrajectoryEdit {
        request: request(&p),
        follow: Some(FollowOptions::default()),
    };

    // Refused calls change nothing.
    let bare = TrajectoryEdit {
        follow: None,
        ..edit.clone()
    };
    let no_follow = session.commit_with_contacts(a, &bare, &held).unwrap_err();
    assert!(matches!(no_follow, SessionError::Setup(_)), "{no_follow}");
    let mut stray = held[0];
    stray.character = 7;
    let missing = session
        .commit_with_contacts(a, &edit, &[stray])
        .unwrap_err();
    assert!(
        matches!(
            missing,
            SessionError::Contact(ContactError::NotInScene { .. })
        ),
        "{missing}"
    );
    assert!(
        !session.undo(a).unwrap() && !session.undo(b).unwrap(),
        "nothing was committed"
    );

    let done = session.commit_with_contacts(a, &edit, &held).unwrap();
    assert_eq!(
        done.moved,
        vec![a, b],
        "the edited character, then the held one"
    );
    let direct = solve(&mut CpuRunner::Fast, &p, &held).unwrap();
    assert_eq!(
        session.clip(a).unwrap(),
        clip_of(&direct, 0),
        "A as the tool solves it"
    );
    assert_eq!(
        session.clip(b).unwrap(),
        clip_of(&direct, 1),
        "B as the tool solves it"
    );
    assert_eq!(done.contact_error, direct.contact_error);
    let arm = arm(&p.b, &p.clip);
    assert!(
        done.contact_error[0] <= 1e-4 * arm,
        "held within 1e-4 × arm: {:?}",
        done.contact_error
    );
    println!(
        "session: contact error {:.2e} × arm, moved {:?}",
        done.contact_error[0] / arm,
        done.moved
    );

    // Each character's undo takes back its own part of the edit.
    assert!(session.undo(b).unwrap());
    assert_eq!(session.clip(b).unwrap(), &p.clip, "B as loaded");
    assert_eq!(
        session.clip(a).unwrap(),
        clip_of(&direct, 0),
        "A still edited"
    );
    assert!(session.undo(a).unwrap());
    assert_eq!(session.clip(a).unwrap(), &p.clip, "A as loaded");
}

/// The frame the pose tests pose at: inside the hands' contact.
const POSE_FRAME: f32 = 220.0;

/// A's pose at [`POSE_FRAME`] with its right elbow bent further (what a
/// stroke on A's arm does), B's as animated.
fn posed_pair(p: &Pair) -> Vec<Pose> {
    let mut a = p.clip.sample(&p.a, POSE_FRAME);
    let elbow = p.a.require("RightElbow").unwrap();
    a.local[elbow].rotation = Quat::from_rotation_x(0.35) * a.local[elbow].rotation;
    vec![a, p.clip.sample(&p.b, POSE_FRAME)]
}

fn hold_pose<R: Runner>(
    runner: &mut R,
    p: &Pair,
    frame: f32,
    contacts: &[Contact],
) -> Result<PoseContacts, ContactError> {
    let characters = characters(p);
    hold_contacts_in_pose(runner, &characters, posed_pair(p), frame, contacts)
}

fn pose_world(rig: &Rig, pose: &Pose, name: &str) -> Vec3 {
    pose.world_positions(rig)[rig.require(name).unwrap()]
}

/// B's left hand, held to A's bent right hand in a pose: within 1e-4 ×
/// arm of A's hand plus the grip, carried there, B's bones kept.
fn assert_pose_held(label: &str, p: &Pair, done: &PoseContacts) {
    let arm = arm(&p.b, &p.clip);
    let grip = world(&p.b, &p.clip, "LeftWrist", FIRST) - world(&p.a, &p.clip, "RightWrist", FIRST);
    let want = pose_world(&p.a, &done.poses[0], "RightWrist") + grip;
    let got = pose_world(&p.b, &done.poses[1], "LeftWrist");
    let was = p.clip.sample(&p.b, POSE_FRAME);
    let carried = got.distance(pose_world(&p.b, &was, "LeftWrist"));
    let mut bones = 0.0f32;
    for pair in [["LeftShoulder", "LeftElbow"], ["LeftElbow", "LeftWrist"]] {
        let len =
            |pose: &Pose| pose_world(&p.b, pose, pair[0]).distance(pose_world(&p.b, pose, pair[1]));
        bones = bones.max((len(&done.poses[1]) - len(&was)).abs() / arm);
    }
    let error = done.contact_error[0].expect("on at the frame");
    eprintln!(
        "{label}: held hand {:.2e} × arm from A's hand + grip (reported {:.2e}), carried {:.3} × arm, \
         bones within {bones:.1e} × arm",
        got.distance(want) / arm,
        error / arm,
        carried / arm
    );
    assert!(got.distance(want) <= 1e-4 * arm, "{label}: held");
    assert!(
        (error - got.distance(want)).abs() <= 1e-6 * arm,
        "{label}: reported error"
    );
    assert!(carried >= 0.05 * arm, "{label}: carried {carried}");
    assert!(bones <= 1e-5, "{label}: bone lengths kept ({bones})");
    assert!(done.moved[1], "{label}: B moved");
    assert!(done.out_of_reach.is_empty(), "{label}: within reach");
}

#[test]
fn a_posed_hand_drags_the_hand_it_holds() {
    let Some(p) = pair() else { return };
    let contact = [hands(&p, ContactMode::Follow)];
    let cpu = hold_pose(&mut CpuRunner::Fast, &p, POSE_FRAME, &contact).unwrap();
    assert_pose_held("pose follow, cpu", &p, &cpu);
    assert_eq!(cpu.moved, [false, true], "A leads and keeps its pose");
    assert!(cpu.poses[0] == posed_pair(&p)[0], "A as posed");
    // Switched off at the frame: B keeps the pose it had.
    let off = hold_pose(&mut CpuRunner::Fast, &p, OFF_AFTER as f32 + 1.0, &contact).unwrap();
    assert_eq!(off.moved, [false, false]);
    assert_eq!(off.contact_error, [None]);
    assert!(off.poses == posed_pair(&p), "nothing held, nothing moved");
    // A point beyond the arm: reached as nearly as it stretches, and said.
    let far = Contact {
        to: ContactTo::Point(Vec3::new(1e3, 0.0, 0.0)),
        ..contact[0]
    };
    let stretched = hold_pose(&mut CpuRunner::Fast, &p, POSE_FRAME, &[far]).unwrap();
    assert_eq!(stretched.out_of_reach, [(1, far.controller)]);
    assert!(stretched.contact_error[0].unwrap() > arm(&p.b, &p.clip));
    let Some(mut engine) = gpu_engine() else {
        return;
    };
    let gpu = hold_pose(&mut engine, &p, POSE_FRAME, &contact).unwrap();
    assert_pose_held("pose follow, vulkan", &p, &gpu);
    let arm = arm(&p.b, &p.clip);
    let apart = pose_world(&p.b, &cpu.poses[1], "LeftWrist").distance(pose_world(
        &p.b,
        &gpu.poses[1],
        "LeftWrist",
    ));
    eprintln!(
        "pose contacts: cpu vs vulkan held hand {:.2e} × arm",
        apart / arm
    );
    assert!(apart <= 1e-4 * arm, "backends agree: {apart}");
    assert_no_validation_messages(&engine);
}

#[test]
fn posed_halfway_hands_meet_between_the_two_hands() {
    let Some(p) = pair() else { return };
    let done = hold_pose(
        &mut CpuRunner::Fast,
        &p,
        POSE_FRAME,
        &[hands(&p, ContactMode::Halfway)],
    )
    .unwrap();
    assert_eq!(done.moved, [true, true], "both hands move");
    assert_pose_held("pose halfway, cpu", &p, &done);
    let posed = posed_pair(&p);
    let grip = world(&p.b, &p.clip, "LeftWrist", FIRST) - world(&p.a, &p.clip, "RightWrist", FIRST);
    let meet = (pose_world(&p.a, &posed[0], "RightWrist")
        + pose_world(&p.b, &posed[1], "LeftWrist")
        - grip)
        * 0.5;
    let arm = arm(&p.b, &p.clip);
    let off = pose_world(&p.a, &done.poses[0], "RightWrist").distance(meet);
    eprintln!(
        "pose halfway: A's hand {:.2e} × arm from the midpoint",
        off / arm
    );
    assert!(off <= 1e-4 * arm, "A meets B halfway: {off}");
}

#[test]
fn pose_contacts_that_cannot_be_held_are_typed_errors() {
    let Some(p) = pair() else { return };
    let base = hands(&p, ContactMode::Follow);
    let reversed = Contact {
        first: 230,
        last: 220,
        ..base
    };
    let err = hold_pose(&mut CpuRunner::Seq, &p, POSE_FRAME, &[reversed]).unwrap_err();
    assert!(
        matches!(err, ContactError::Reversed { contact: 0, .. }),
        "{err:?}"
    );
    let back = Contact {
        character: 0,
        controller: p.a.require("LeftWrist").unwrap(),
        to: ContactTo::Controller {
            character: 1,
            controller: p.b.require("LeftWrist").unwrap(),
        },
        ..base
    };
    let err = hold_pose(&mut CpuRunner::Seq, &p, POSE_FRAME, &[base, back]).unwrap_err();
    assert!(
        matches!(err, ContactError::Cycle(ref c) if c == &[0, 1]),
        "{err:?}"
    );
    // Off at the frame, the circle holds nothing and is no error.
    let later = Contact {
        first: 250,
        last: 259,
        ..back
    };
    hold_pose(&mut CpuRunner::Seq, &p, POSE_FRAME, &[base, later]).unwrap();
    let characters = [Character {
        rig: &p.a,
        clip: &p.clip,
    }];
    let err = hold_contacts_in_pose(
        &mut CpuRunner::Seq,
        &characters,
        posed_pair(&p),
        POSE_FRAME,
        &[],
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ContactError::PoseCount {
                poses: 2,
                characters: 1
            }
        ),
        "{err:?}"
    );
}

/// The host session's pose with contacts: a line bends demo character A;
/// B, placed hand in hand with it, keeps holding A's hand; both keyed at
/// the frame, each undone apart; a refused call commits nothing.
#[test]
fn a_session_pose_drags_the_held_hand_and_undoes_apart() {
    use croquis_engine::demo;
    use croquis_engine::import::ImportedScene;
    use croquis_engine::tools::hold::Holds;
    use croquis_engine::tools::sketch_pose::SketchOptions;
    let (rig, clip) = demo::character();
    let world = clip.sample(&rig, 0.0).world_positions(&rig);
    let at = |name: &str| world[rig.require(name).unwrap()];
    let mut b_rig = rig.clone();
    b_rig.set_root_parent(Mat4::from_translation(at("HandR") - at("HandL")) * b_rig.root_parent());
    let arm = at("ShoulderL").distance(at("ElbowL")) + at("ElbowL").distance(at("HandL"));
    let mut session = Session::new(CpuRunner::Fast);
    let a = session
        .add(ImportedScene::generated(rig.clone(), vec![clip.clone()]), 0)
        .unwrap();
    let b = session
        .add(
            ImportedScene::generated(b_rig.clone(), vec![clip.clone()]),
            0,
        )
        .unwrap();
    let camera = demo::camera();
    let px = |name: &str| glam::Vec2::from(camera.world_to_screen(at(name)).pixel);
    let (foot, head) = (px("FootL"), px("Head"));
    let line: Vec<glam::Vec2> = (0..=20)
        .map(|i| {
            let t = i as f32 / 20.0;
            foot.lerp(head, t) - (head - foot).perp() * 0.3 * t * (1.0 - t)
        })
        .collect();
    let contact = Contact {
        character: b,
        controller: b_rig.require("HandL").unwrap(),
        to: ContactTo::Controller {
            character: a,
            controller: rig.require("HandR").unwrap(),
        },
        first: 0,
        last: 10,
        mode: ContactMode::Follow,
    };
    let pose = |session: &mut Session<CpuRunner>, contacts: &[Contact]| {
        session.pose_line_with_contacts(
            a,
            0.0,
            &camera,
            &line,
            &SketchOptions::default(),
            &Holds::default(),
            contacts,
        )
    };
    let stray = Contact {
        character: 5,
        ..contact
    };
    let err = pose(&mut session, &[stray]).unwrap_err();
    assert!(
        matches!(err, SessionError::Contact(ContactError::NotInScene { .. })),
        "{err}"
    );
    assert!(
        !session.undo(a).unwrap() && !session.undo(b).unwrap(),
        "a refused call commits nothing"
    );
    let done = pose(&mut session, &[contact]).unwrap();
    assert_eq!(done.moved, [a, b], "the posed character, then the held one");
    assert!(done.out_of_reach.is_empty(), "within reach");
    let hand = |session: &Session<CpuRunner>, c: usize, rig: &Rig, name: &str| {
        session
            .clip(c)
            .unwrap()
            .sample(rig, 0.0)
            .world_positions(rig)[rig.require(name).unwrap()]
    };
    let apart = hand(&session, a, &rig, "HandR").distance(hand(&session, b, &b_rig, "HandL"));
    let posed = hand(&session, a, &rig, "HandR").distance(at("HandR"));
    eprintln!(
        "session pose: A's hand moved {:.3} × arm, hands {:.2e} × arm apart (reported {:?})",
        posed / arm,
        apart / arm,
        done.contact_error
    );
    assert!(posed >= 0.05 * arm, "A was posed");
    assert!(apart <= 1e-4 * arm, "B holds on: {apart}");
    assert!(session.undo(b).unwrap(), "B undone alone");
    let after_undo = hand(&session, b, &b_rig, "HandL");
    assert!(
        after_undo.distance(at("HandR")) <= 1e-5 * arm,
        "B back as animated"
    );
    assert!(
        hand(&session, a, &rig, "HandR").distance(at("HandR")) >= 0.05 * arm,
        "A still posed"
    );
}
