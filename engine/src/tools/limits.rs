//! Joint limits proposed for common skeletons from their controllers'
//! names and rest pose (`croquis rig limits`), for the user to edit; the
//! limits themselves are [`crate::model::limits`].

use crate::model::limits::JointLimit;
use crate::model::rig::Rig;
use glam::{Mat4, Vec3};
use std::collections::BTreeMap;

/// Knee and elbow flexion range (degrees); the knee's 150° is past what
/// motion capture shows, so no recorded pose is clamped by it.
const FLEXION: (f32, f32) = (0.0, 150.0);
/// Hip cone: centred 30° forward of the rest leg, 95° wide (about 125°
/// forward and 65° backward or sideways), the thigh rolling 30° either way
/// (about the hip's internal and external rotation).
const HIP: (f32, f32, f32) = (30.0, 95.0, 30.0);
/// Shoulder cone: centred 30° forward of the rest arm, 110° wide, the
/// upper arm rolling 60° either way.
const SHOULDER: (f32, f32, f32) = (30.0, 110.0, 60.0);

/// What a controller's name says it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    Knee,
    Elbow,
    Hip,
    Shoulder,
}

/// The part named by `name` (CMU `LeftLeg`/`LeftForeArm`/`LeftUpLeg`/
/// `LeftArm`, Mixamo's with a `mixamorig:` prefix, `knee`/`elbow`/`thigh`/
/// `upperarm`/`shoulder` names of other rigs), if any.
fn part_of(name: &str) -> Option<Part> {
    let n = name
        .rsplit([':', '|'])
        .next()
        .unwrap_or(name)
        .to_lowercase();
    let has = |w: &str| n.contains(w);
    if has("knee") || has("shin") || has("calf") || (has("leg") && !has("up") && !has("thigh")) {
        Some(Part::Knee)
    } else if has("elbow") || has("forearm") || has("lowerarm") {
        Some(Part::Elbow)
    } else if has("upleg") || has("thigh") || has("hip") && (has("left") || has("right")) {
        Some(Part::Hip)
    } else if has("upperarm") || (has("arm") && !has("fore")) || has("shoulder") {
        Some(Part::Shoulder)
    } else {
        None
    }
}

/// Proposed limits for `rig` from its controllers' names and rest pose:
/// knees and elbows as hinges bending the way a body bends, hips and
/// shoulders as cones about a forward-tilted rest limb. The body's up is
/// from the hips to the head (the rig's roots to its highest leaf at rest),
/// its left from the right limbs to the left ones. Controllers without one
/// child, or whose name says nothing, get none.
pub fn propose(rig: &Rig) -> BTreeMap<String, JointLimit> {
    let rest = crate::model::pose::Pose::rest(rig);
    let world = rest.world_matrices(rig);
    let at = |i: usize| world[i].w_axis.truncate();
    let (up, left) = body_axes(rig, &world);
    let forward = left.cross(up).normalize_or_zero();
    let mut out = BTreeMap::new();
    for (i, own) in world.iter().enumerate() {
        let Some(part) = part_of(rig.name(i)) else {
            continue;
        };
        let [child] = rig.children(i) else { continue };
        let bone = at(*child) - at(i);
        if bone.length() < 1e-6 || forward == Vec3::ZERO {
            continue;
        }
        let r = bone.normalize();
        let to_local = own.inverse();
        let local = |v: Vec3| to_local.transform_vector3(v).normalize().to_array();
        let limit = match part {
            Part::Knee | Part::Elbow => {
                // Flexion turns the limb from r towards b: backwards for a
                // knee, forwards for an elbow; the axis is r × b.
                let towards = if part == Part::Knee {
                    -forward
                } else {
                    forward
                };
                let b = (towards - r * towards.dot(r)).normalize_or_zero();
                if b == Vec3::ZERO {
                    continue;
                }
                JointLimit::Hinge {
                    axis: local(r.cross(b)),
                    min: FLEXION.0,
                    max: FLEXION.1,
                }
            }
            Part::Hip | Part::Shoulder => {
                let (tilt, angle, twist) = if part == Part::Hip { HIP } else { SHOULDER };
                let side = r.cross(forward).normalize_or_zero();
                let d = if side == Vec3::ZERO {
                    r
                } else {
                    // Turning about r × forward takes r towards forward.
                    glam::Quat::from_axis_angle(side, tilt.to_radians()) * r
                };
                JointLimit::Cone {
                    angle,
                    direction: Some(local(d)),
                    twist: Some(twist),
                }
            }
        };
        out.insert(rig.name(i).to_string(), limit);
    }
    out
}

/// The body's up (from the first root to a `head` or `neck` controller
/// at rest, else +Y, glTF's and BVH's up) and left (the mean position of
/// `Left…`/`…L`/`…_l` controllers minus that of the right ones), square.
fn body_axes(rig: &Rig, world: &[Mat4]) -> (Vec3, Vec3) {
    let at = |i: usize| world[i].w_axis.truncate();
    let lower = |i: usize| {
        let n = rig.name(i);
        n.rsplit([':', '|']).next().unwrap_or(n).to_lowercase()
    };
    let head = (0..rig.len()).find(|&i| lower(i).contains("head") || lower(i).contains("neck"));
    let up = match (rig.roots().first(), head) {
        (Some(&root), Some(h)) => (at(h) - at(root)).try_normalize().unwrap_or(Vec3::Y),
        _ => Vec3::Y,
    };
    let side = |i: usize| {
        let (n, l) = (rig.name(i), lower(i));
        if l.starts_with("left") || n.ends_with('L') || l.ends_with("_l") {
            1.0
        } else if l.starts_with("right") || n.ends_with('R') || l.ends_with("_r") {
            -1.0
        } else {
            0.0
        }
    };
    let sum: Vec3 = (0..rig.len()).map(|i| at(i) * side(i)).sum();
    let left = (sum - up * sum.dot(up)).normalize_or_zero();
    (up, if left == Vec3::ZERO { Vec3::X } else { left })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::error::ModelError;

    /// A T-posed body facing +Z: hips, a left leg down at +X, a left arm
    /// out at +X, a neck up, and right-side mirrors.
    const BODY: &str = r#"{"root": {"name": "Hips", "children": [
        {"name": "LeftHip", "rest": {"translation": [0.1, 0, 0]}, "children": [
            {"name": "LeftKnee", "rest": {"translation": [0, -0.4, 0]}, "children": [
                {"name": "LeftAnkle", "rest": {"translation": [0, -0.4, 0]}}]}]},
        {"name": "RightHip", "rest": {"translation": [-0.1, 0, 0]}, "children": [
            {"name": "RightKnee", "rest": {"translation": [0, -0.4, 0]}}]},
        {"name": "Neck", "rest": {"translation": [0, 0.5, 0]}, "children": [
            {"name": "LeftShoulder", "rest": {"translation": [0.2, 0, 0]}, "children": [
                {"name": "LeftElbow", "rest": {"translation": [0.3, 0, 0]}, "children": [
                    {"name": "LeftWrist", "rest": {"translation": [0.3, 0, 0]}}]}]}]}]}}"#;

    #[test]
    fn proposals_bend_knees_back_and_elbows_forward() {
        let rig = Rig::from_json(BODY).expect("rig");
        let limits = propose(&rig);
        let hinge_turn = |name: &str, rest_bone: Vec3| {
            let Some(&JointLimit::Hinge { axis, min, max }) = limits.get(name) else {
                panic!("{name}: {limits:?}");
            };
            assert_eq!((min, max), FLEXION);
            // Flexing by 90° about the axis turns the bone to...
            glam::Quat::from_axis_angle(Vec3::from(axis), 90f32.to_radians()) * rest_bone
        };
        let knee = hinge_turn("LeftKnee", -Vec3::Y);
        assert!(
            knee.distance(-Vec3::Z) < 1e-5,
            "the shin folds backwards: {knee}"
        );
        let elbow = hinge_turn("LeftElbow", Vec3::X);
        assert!(
            elbow.distance(Vec3::Z) < 1e-5,
            "the forearm folds forwards: {elbow}"
        );
        let Some(&JointLimit::Cone {
            angle,
            direction,
            twist,
        }) = limits.get("LeftHip")
        else {
            panic!("hip: {limits:?}");
        };
        assert_eq!((angle, twist), (HIP.1, Some(HIP.2)));
        let d = Vec3::from(direction.expect("tilted axis"));
        assert!((d.angle_between(-Vec3::Y).to_degrees() - HIP.0).abs() < 1e-3);
        assert!(d.z > 0.0, "tilted forward: {d}");
        assert!(matches!(
            limits.get("LeftShoulder"),
            Some(JointLimit::Cone { .. })
        ));
        assert!(!limits.contains_key("LeftWrist") && !limits.contains_key("Neck"));
        assert!(
            !limits.contains_key("RightKnee"),
            "no child, no bone to bound"
        );
    }

    #[test]
    fn limits_round_trip_and_bad_ones_are_typed_errors() {
        let mut rig = Rig::from_json(BODY).expect("rig");
        rig.set_limits(propose(&rig)).expect("proposals are valid");
        let again = Rig::from_json(&rig.to_json()).expect("written rig reads back");
        assert_eq!(again.limits(), rig.limits());
        let with = |limits: &str| {
            let top = BODY.trim_end().strip_suffix('}').expect("object");
            Rig::from_json(&format!("{top}, \"limits\": {limits}}}"))
        };
        assert!(matches!(
            with(r#"{"LeftKnee": {"hinge": {"axis": [0, 0, 1], "min": 10, "max": 5}}}"#),
            Err(ModelError::BadLimit { ref controller, .. }) if controller == "LeftKnee"
        ));
        assert!(matches!(
            with(r#"{"LeftKnee": {"hinge": {"axis": [0, 0, 0], "min": 0, "max": 5}}}"#),
            Err(ModelError::BadLimit { .. })
        ));
        assert!(matches!(
            with(r#"{"LeftHip": {"cone": {"angle": 0}}}"#),
            Err(ModelError::BadLimit { .. })
        ));
        assert!(matches!(
            with(r#"{"LeftKnie": {"cone": {"angle": 30}}}"#),
            Err(ModelError::UnknownController { .. })
        ));
        assert!(
            with(r#"{"LeftKnee": {"cone": {"angel": 30}}}"#).is_err(),
            "unknown key"
        );
        assert!(with(r#"{"LeftKnee": {"cone": {"angle": 30}}}"#).is_ok());
    }
}
