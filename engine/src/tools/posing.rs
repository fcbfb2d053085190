//! Posing a bodyline with a line of action (report §2.3–2.6).
//!
//! Every controller of the bodyline is mapped to the point of the line of
//! action (LOA) at the same normalised arc length; those points are
//! unprojected onto the *plane of action* (normal: the camera's view
//! direction or a lock axis, through the model root). Each sub-bodyline is
//! then posed parent first: the parent turns about the plane normal so the
//! in-plane segment to its child points along the LOA segment (§2.3.3),
//! optionally sliding the child onto the LOA (squash & stretch, per the
//! controller's `stretch` flag). A bodyline of two sub-bodylines gets the
//! 2019 fix: the common parent turns so the segment between the two outer
//! ends aligns with the segment between their LOA points, then the root
//! moves so the midpoints meet. Limbs with an IK controller report where
//! the IK handle and pole vector go (§2.4) so switching back to IK keeps
//! the pose.

use crate::model::camera::{screen_ray, Camera, CameraError, Plane};
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::stroke::{Stroke, StrokeError};
use crate::tools::bodyline::{Bodyline, Direction};
use crate::tools::loa::CubicBez2;
use croquis_reference::kernels::project::project_point;
use croquis_reference::layout::CameraGpu;
use glam::{Quat, Vec2, Vec3, Vec4Swizzles};

/// Points the line of action is sampled at on the plane of action for
/// [`Mapping::OnLine`] (at least; 4 per drawn sample up to 8×).
const LINE_SAMPLES: usize = 256;

/// Shortest line of action per bone of the bodyline, in pixels.
pub const MIN_PIXELS_PER_BONE: f32 = 2.0;

/// How the root moves after the bodyline is posed (annex A.1 "Translate root").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RootTranslation {
    /// The root stays (posing in place).
    None,
    /// The bodyline's start lands on the LOA's start (any bodyline).
    #[default]
    Starts,
    /// The bodyline's midpoint lands on the LOA's midpoint (maximal bodylines).
    Midpoints,
}

/// Which point of the line of action each bodyline controller aims at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mapping {
    /// The point at the same normalised arc length (§2.3.1): the shape
    /// follows the line, positions only when the line is as long as the
    /// bodyline (the report's rigid controllers).
    #[default]
    ArcLength,
    /// Points spaced along the line by the bones' own lengths in the plane
    /// of action, from the line's start: bones keep their lengths and the
    /// controllers land on the line itself (past its end, along its last
    /// direction), so the bodyline lies on what was drawn.
    OnLine,
}

/// Options of the pose tool (annex A.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoaPoseOptions {
    /// Slide controllers whose `stretch` flag is set onto the LOA.
    pub squash_stretch: bool,
    /// Root translation for a one-sub-bodyline pose; a two-sub-bodyline
    /// pose always matches the ends' midpoints unless this is `None`.
    pub root: RootTranslation,
    /// Replaces the plane normal (annex A: the axis left free when the
    /// other two are locked), in world space.
    pub lock_axis: Option<Vec3>,
    /// Two-cans twist (§2.5): angles (radians) at the bodyline's start and
    /// end, interpolated along it, about each controller's local +Y.
    pub twist: Option<[f32; 2]>,
    /// Which point of the line each controller aims at.
    pub mapping: Mapping,
}

impl Default for LoaPoseOptions {
    fn default() -> Self {
        Self {
            squash_stretch: false,
            root: RootTranslation::Starts,
            lock_axis: None,
            twist: None,
            mapping: Mapping::ArcLength,
        }
    }
}

/// Where a limb's IK handle and pole vector go after an FK pose (§2.4).
#[derive(Clone, Debug, PartialEq)]
pub struct IkHandle {
    /// The limb (`fabrik_effectors` key).
    pub limb: String,
    /// The IK controller's name in the host rig.
    pub ik_controller: String,
    /// World position for the IK controller: the FK end.
    pub position: Vec3,
    /// World position for the pole vector, in the plane of the limb's three
    /// joints, on the side the middle joint bends to.
    pub pole: Option<Vec3>,
}

/// A posed bodyline.
#[derive(Clone, Debug, PartialEq)]
pub struct LoaPose {
    /// The new pose (every controller, not only the bodyline's).
    pub pose: Pose,
    /// The LOA point of each bodyline controller, on the plane of action.
    pub targets: Vec<Vec3>,
    /// IK handles of the limbs the bodyline touches.
    pub ik: Vec<IkHandle>,
}

/// Why a bodyline cannot be posed.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum PoseError {
    /// The LOA is not a usable stroke.
    #[error("line of action: {0}")]
    Stroke(#[from] StrokeError),
    /// A bodyline needs at least two controllers.
    #[error("a bodyline of {0} controller(s) cannot be posed")]
    TooShort(usize),
    /// The line of action is shorter than [`MIN_PIXELS_PER_BONE`] per bone
    /// of the bodyline: below that the bones' directions are pixel noise.
    #[error(
        "the line of action is {length:.1} px long; a bodyline of {bones} bones needs at least {} px",
        MIN_PIXELS_PER_BONE * *bones as f32
    )]
    LineTooShort {
        /// Its length in pixels.
        length: f32,
        /// Bones of the bodyline.
        bones: usize,
    },
    /// The pose does not cover the rig.
    #[error("the pose has {found} controllers, the rig {expected}")]
    PoseSize {
        /// Controllers in the rig.
        expected: usize,
        /// Transforms in the pose.
        found: usize,
    },
    /// A bodyline controller is behind the camera.
    #[error("controller `{0}` is behind the camera")]
    Behind(String),
    /// The bodyline projects to a single point (seen end-on).
    #[error("the bodyline projects to a point")]
    Degenerate,
    /// A LOA point's ray is parallel to the plane of action.
    #[error("the plane of action is seen edge-on")]
    EdgeOn,
    /// A non-finite lock axis or twist angle.
    #[error("lock axis and twist angles must be finite and the axis non-zero")]
    BadOption,
    /// The camera cannot project.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

/// Poses `bodyline` of `pose` so it follows the LOA `loa` (screen pixels,
/// drawn from the bodyline's start to its end) seen by `camera`.
pub fn pose_with_loa(
    rig: &Rig,
    pose: &Pose,
    camera: &Camera,
    bodyline: &Bodyline,
    loa: &[Vec2],
    options: &LoaPoseOptions,
) -> Result<LoaPose, PoseError> {
    let chain = bodyline.controllers();
    if chain.len() < 2 {
        return Err(PoseError::TooShort(chain.len()));
    }
    if pose.len() != rig.len() {
        return Err(PoseError::PoseSize {
            expected: rig.len(),
            found: pose.len(),
        });
    }
    camera.check()?;
    let loa = Stroke::from_points(loa)?;
    let bones = chain.len() - 1;
    if loa.length() < MIN_PIXELS_PER_BONE * bones as f32 {
        return Err(PoseError::LineTooShort {
            length: loa.length(),
            bones,
        });
    }
    let cam = camera.to_gpu();
    let world = pose.world_positions(rig);
    let normal = match options.lock_axis {
        Some(a) if a.is_finite() && a.length_squared() > 0.0 => a.normalize(),
        Some(_) => return Err(PoseError::BadOption),
        None => cam.forward.xyz(),
    };
    if options
        .twist
        .is_some_and(|t| !t.iter().all(|a| a.is_finite()))
    {
        return Err(PoseError::BadOption);
    }
    let root = rig.roots().first().copied().unwrap_or(0);
    let plane = Plane::through(world[root], normal);
    let params = screen_parameters(rig, &cam, &world, chain)?;
    let on_plane = |s: f32| {
        let ray = screen_ray(&cam, loa.point_at(s));
        ray.intersect(&plane)
            .map(|(p, _)| p)
            .ok_or(PoseError::EdgeOn)
    };
    let targets = match options.mapping {
        Mapping::ArcLength => params
            .iter()
            .map(|&s| on_plane(s))
            .collect::<Result<Vec<_>, _>>()?,
        Mapping::OnLine => {
            let samples = (4 * loa.len()).clamp(LINE_SAMPLES, 8 * LINE_SAMPLES);
            // Turning about the normal keeps each controller's depth, so
            // each aims at the line as seen at its own depth, laid on the
            // plane: on screen it then lands on the line, perspective and
            // all.
            let seen_at = |c: usize| {
                let through = Plane::through(world[c], normal);
                (0..samples)
                    .map(|k| {
                        let ray = screen_ray(&cam, loa.point_at(k as f32 / (samples - 1) as f32));
                        ray.intersect(&through)
                            .map(|(p, _)| project(&plane, p))
                            .ok_or(PoseError::EdgeOn)
                    })
                    .collect::<Result<Vec<_>, _>>()
            };
            let lines = chain
                .iter()
                .map(|&c| seen_at(c))
                .collect::<Result<Vec<_>, _>>()?;
            let bones: Vec<f32> = chain
                .windows(2)
                .map(|w| project(&plane, world[w[1]]).distance(project(&plane, world[w[0]])))
                .collect();
            spaced_along(&lines, &bones)
        }
    };
    let target_of = |c: usize| chain.iter().position(|&x| x == c).map(|k| targets[k]);
    let mut posed = Pose {
        local: (0..rig.len()).map(|i| pose.local_of(rig, i)).collect(),
    };
    let parts = bodyline.sub_bodylines();
    let two = parts.len() == 2;
    for part in parts {
        let mut order = part.controllers.clone();
        if part.direction == Direction::Up {
            order.reverse();
        }
        // With two parts their shared first controller is turned once, by
        // the end-to-end fix below, not by each part.
        let skip = usize::from(two);
        for pair in order.windows(2).skip(skip) {
            let (parent, child) = (pair[0], pair[1]);
            let (Some(tp), Some(tc)) = (target_of(parent), target_of(child)) else {
                continue;
            };
            align(rig, &mut posed, &plane, parent, child, tc - tp);
            if options.squash_stretch && rig.flags(child).stretch {
                slide(rig, &mut posed, &plane, parent, child, tc);
            }
        }
    }
    let (first, last) = (chain[0], chain[chain.len() - 1]);
    let (t_first, t_last) = (targets[0], targets[targets.len() - 1]);
    if two {
        let common = parts[0].controllers.last().copied().unwrap_or(root);
        let w = posed.world_positions(rig);
        let now = project(&plane, w[last]) - project(&plane, w[first]);
        turn(
            rig,
            &mut posed,
            common,
            normal,
            signed_angle(normal, now, t_last - t_first),
        );
        if options.root != RootTranslation::None {
            let w = posed.world_positions(rig);
            let mid = 0.5 * (project(&plane, w[first]) + project(&plane, w[last]));
            translate_root(rig, &mut posed, root, 0.5 * (t_first + t_last) - mid);
        }
    } else {
        let w = posed.world_positions(rig);
        let delta = match options.root {
            RootTranslation::None => Vec3::ZERO,
            RootTranslation::Starts => t_first - project(&plane, w[first]),
            RootTranslation::Midpoints => {
                let mid = polyline_midpoint(
                    &chain
                        .iter()
                        .map(|&c| project(&plane, w[c]))
                        .collect::<Vec<_>>(),
                );
                let loa_mid = polyline_midpoint(&targets);
                loa_mid - mid
            }
        };
        translate_root(rig, &mut posed, root, delta);
    }
    if let Some([a, b]) = options.twist {
        for (&c, &s) in chain.iter().zip(&params) {
            if rig.flags(c).twist {
                let local = &mut posed.local[c];
                local.rotation =
                    (local.rotation * Quat::from_rotation_y(a + (b - a) * s)).normalize();
            }
        }
    }
    let ik = ik_handles(rig, &posed, chain, normal);
    Ok(LoaPose {
        pose: posed,
        targets,
        ik,
    })
}

/// The §2.6 inverse: the cubic LOA closest to the projected bodyline.
pub fn loa_from_pose(
    rig: &Rig,
    pose: &Pose,
    camera: &Camera,
    bodyline: &Bodyline,
    alpha: f32,
) -> Result<CubicBez2, crate::tools::loa::LoaError> {
    let cam = camera.to_gpu();
    let world = pose.world_positions(rig);
    let points: Vec<Vec2> = bodyline
        .controllers()
        .iter()
        .map(|&c| Vec2::from(project_point(&cam, world[c]).pixel))
        .collect();
    CubicBez2::fit(&points, alpha)
}

/// Normalised arc length of each bodyline controller along its projection.
pub(crate) fn screen_parameters(
    rig: &Rig,
    cam: &CameraGpu,
    world: &[Vec3],
    chain: &[usize],
) -> Result<Vec<f32>, PoseError> {
    let mut pixels = Vec::with_capacity(chain.len());
    for &c in chain {
        let s = project_point(cam, world[c]);
        if s.flags != 0 {
            return Err(PoseError::Behind(rig.name(c).to_string()));
        }
        pixels.push(Vec2::from(s.pixel));
    }
    let mut cumulative = vec![0.0f32];
    for w in pixels.windows(2) {
        let last = cumulative.last().copied().unwrap_or(0.0);
        cumulative.push(last + w[0].distance(w[1]));
    }
    let total = cumulative.last().copied().unwrap_or(0.0);
    if total <= 1e-6 {
        return Err(PoseError::Degenerate);
    }
    Ok(cumulative.into_iter().map(|c| c / total).collect())
}

/// One point per polyline of `lines` (the same line sampled alike, as
/// each controller sees it): the first at the start of `lines[0]`, each
/// next on `lines[k]` `lengths[k - 1]` from the one before (the first
/// intersection further along), past the end along the last direction.
fn spaced_along(lines: &[Vec<Vec3>], lengths: &[f32]) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(lengths.len() + 1);
    let mut at = lines
        .first()
        .and_then(|l| l.first())
        .copied()
        .unwrap_or(Vec3::ZERO);
    out.push(at);
    // The walk's place on the line: segment `seg`, fraction `t` along it.
    let (mut seg, mut t) = (0usize, 0.0f32);
    for (k, &len) in lengths.iter().enumerate() {
        let line: &[Vec3] = lines.get(k + 1).map_or(&[], |l| l.as_slice());
        let mut next = None;
        while seg + 1 < line.len() {
            let (a, b) = (line[seg], line[seg + 1]);
            let d = b - a;
            // |a + u d − at| = len for u in [t, 1]: the larger root.
            let f = a - at;
            let (qa, qb, qc) = (d.dot(d), 2.0 * f.dot(d), f.dot(f) - len * len);
            let disc = qb * qb - 4.0 * qa * qc;
            if qa > 0.0 && disc >= 0.0 {
                let u = (-qb + disc.sqrt()) / (2.0 * qa);
                if (t..=1.0).contains(&u) {
                    t = u;
                    next = Some(a + d * u);
                    break;
                }
            }
            seg += 1;
            t = 0.0;
        }
        let p = next.unwrap_or_else(|| {
            let n = line.len();
            let dir = match n {
                0 | 1 => Vec3::X,
                _ => (line[n - 1] - line[n - 2]).normalize_or(Vec3::X),
            };
            seg = n;
            at + dir * len
        });
        out.push(p);
        at = p;
    }
    out
}

fn project(plane: &Plane, p: Vec3) -> Vec3 {
    p - plane.normal * (plane.normal.dot(p) - plane.offset)
}

/// The angle about `n` that turns `from` onto `to`, both taken in the
/// plane normal to `n`; 0 when either is degenerate there.
fn signed_angle(n: Vec3, from: Vec3, to: Vec3) -> f32 {
    let (a, b) = (from - n * n.dot(from), to - n * n.dot(to));
    if a.length_squared() < 1e-12 || b.length_squared() < 1e-12 {
        return 0.0;
    }
    n.dot(a.cross(b)).atan2(a.dot(b))
}

/// §2.3.3 step 5: turn controller `c` by `angle` about the plane normal `n`.
fn turn(rig: &Rig, pose: &mut Pose, c: usize, n: Vec3, angle: f32) {
    if angle != 0.0 {
        let world = pose.world_matrices(rig);
        pose.rotate_world(rig, &world, c, Quat::from_axis_angle(n, angle));
    }
}

/// §2.3.3 steps 2–5: turn `parent` about the plane normal so its in-plane
/// segment to `child` points along `want`.
fn align(rig: &Rig, pose: &mut Pose, plane: &Plane, parent: usize, child: usize, want: Vec3) {
    let w = pose.world_positions(rig);
    let now = project(plane, w[child]) - project(plane, w[parent]);
    turn(
        rig,
        pose,
        parent,
        plane.normal,
        signed_angle(plane.normal, now, want),
    );
}

/// Squash & stretch: scale the child's offset from its parent so its
/// in-plane distance matches the LOA's.
fn slide(rig: &Rig, pose: &mut Pose, plane: &Plane, parent: usize, child: usize, target: Vec3) {
    let w = pose.world_positions(rig);
    let (pp, pc) = (project(plane, w[parent]), project(plane, w[child]));
    let now = pc.distance(pp);
    if now > 1e-6 {
        let k = target.distance(pp) / now;
        pose.local[child].translation *= k;
    }
}

fn translate_root(rig: &Rig, pose: &mut Pose, root: usize, delta: Vec3) {
    if delta.is_finite() && delta != Vec3::ZERO {
        let local = rig.root_parent().inverse().transform_vector3(delta);
        pose.local[root].translation += local;
    }
}

fn polyline_midpoint(points: &[Vec3]) -> Vec3 {
    let total: f32 = points.windows(2).map(|w| w[0].distance(w[1])).sum();
    let mut left = 0.5 * total;
    for w in points.windows(2) {
        let d = w[0].distance(w[1]);
        if d >= left && d > 0.0 {
            return w[0].lerp(w[1], left / d);
        }
        left -= d;
    }
    points.first().copied().unwrap_or(Vec3::ZERO)
}

/// IK handles for the limbs whose FK end or any controller is in the bodyline.
pub(crate) fn ik_handles(rig: &Rig, pose: &Pose, chain: &[usize], normal: Vec3) -> Vec<IkHandle> {
    let world = pose.world_positions(rig);
    let mut out = Vec::new();
    for (limb, eff) in rig.fabrik_effectors() {
        let (Some(ik), Some(end)) = (&eff.ik_controller, rig.index_of(&eff.fk_controller)) else {
            continue;
        };
        let touched =
            chain.contains(&end) || rig.limb_controllers(limb).iter().any(|c| chain.contains(c));
        if !touched {
            continue;
        }
        let joints: Vec<usize> = std::iter::once(end)
            .chain(rig.ancestors(end))
            .filter(|&c| !rig.is_separator(c))
            .take(3)
            .collect();
        let pole = (eff.pole_vector.is_some() && joints.len() == 3).then(|| {
            let (tip, mid, base) = (world[joints[0]], world[joints[1]], world[joints[2]]);
            let chord = tip - base;
            let foot = base + chord * ((mid - base).dot(chord) / chord.length_squared().max(1e-12));
            let bend = (mid - foot)
                .try_normalize()
                .unwrap_or_else(|| normal.cross(chord).normalize_or_zero());
            mid + bend * chord.length().max(1e-3)
        });
        out.push(IkHandle {
            limb: limb.clone(),
            ik_controller: ik.clone(),
            position: world[end],
            pole,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo;

    fn setup(from: &str, to: &str) -> (Rig, Pose, Camera, Bodyline) {
        let (rig, clip) = demo::character();
        let pose = clip.sample(&rig, 6.0);
        let bodyline =
            Bodyline::between(&rig, rig.require(from).unwrap(), rig.require(to).unwrap()).unwrap();
        (rig, pose, demo::camera(), bodyline)
    }

    fn screen(rig: &Rig, pose: &Pose, camera: &Camera, chain: &[usize]) -> Vec<Vec2> {
        let cam = camera.to_gpu();
        let w = pose.world_positions(rig);
        chain
            .iter()
            .map(|&c| Vec2::from(project_point(&cam, w[c]).pixel))
            .collect()
    }

    fn bone_lengths(rig: &Rig, pose: &Pose) -> Vec<f32> {
        let w = pose.world_positions(rig);
        (0..rig.len())
            .filter_map(|c| rig.parent(c).map(|p| w[c].distance(w[p])))
            .collect()
    }

    #[test]
    fn the_bodylines_own_projection_leaves_the_pose_in_place() {
        let (rig, pose, camera, bodyline) = setup("ShoulderL", "HandL");
        let loa = screen(&rig, &pose, &camera, bodyline.controllers());
        let posed = pose_with_loa(
            &rig,
            &pose,
            &camera,
            &bodyline,
            &loa,
            &LoaPoseOptions::default(),
        )
        .unwrap();
        let (a, b) = (pose.world_positions(&rig), posed.pose.world_positions(&rig));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0f32, f32::max);
        assert!(
            worst < 0.02,
            "re-posing a bodyline on itself moves a controller by {worst} m"
        );
    }

    #[test]
    fn a_straight_loa_straightens_the_arm_and_keeps_bone_lengths() {
        let (rig, pose, camera, bodyline) = setup("ShoulderL", "HandL");
        let start = screen(&rig, &pose, &camera, bodyline.controllers())[0];
        let loa = [start, start + Vec2::new(160.0, -40.0)];
        let options = LoaPoseOptions {
            root: RootTranslation::None,
            ..Default::default()
        };
        let posed = pose_with_loa(&rig, &pose, &camera, &bodyline, &loa, &options).unwrap();
        // In the plane of action each segment is exactly along the LOA; on
        // screen, perspective (depth off the plane) leaves a few degrees.
        let n = camera.to_gpu().forward.xyz();
        let plane = Plane::through(pose.world_positions(&rig)[rig.roots()[0]], n);
        let w = posed.pose.world_positions(&rig);
        let chain = bodyline.controllers();
        for (pair, t) in chain.windows(2).zip(posed.targets.windows(2)) {
            let seg = (project(&plane, w[pair[1]]) - project(&plane, w[pair[0]])).normalize();
            let want = (t[1] - t[0]).normalize();
            assert!(
                seg.cross(want).length() < 1e-4,
                "in-plane segment {seg} not along the LOA {want}"
            );
        }
        let px = screen(&rig, &posed.pose, &camera, chain);
        let dir = (loa[1] - loa[0]).normalize();
        for w in px.windows(2) {
            let seg = (w[1] - w[0]).normalize();
            assert!(
                seg.perp_dot(dir).abs() < 0.1,
                "arm segment {seg} far from the LOA {dir} on screen"
            );
        }
        let (before, after) = (bone_lengths(&rig, &pose), bone_lengths(&rig, &posed.pose));
        let worst = before
            .iter()
            .zip(&after)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "rigid posing keeps bone lengths: {worst}");
        assert!(
            posed
                .ik
                .iter()
                .any(|h| h.limb == "ArmL" && h.pole.is_some()),
            "the arm's IK handle and pole are reported"
        );
    }

    #[test]
    fn squash_and_stretch_puts_controllers_on_the_loa_points() {
        let (mut rig, pose, camera, bodyline) = setup("ShoulderL", "HandL");
        for c in bodyline.controllers() {
            rig.set_flags(
                *c,
                crate::model::rig::ControllerFlags {
                    stretch: true,
                    ..rig.flags(*c)
                },
            );
        }
        let start = screen(&rig, &pose, &camera, bodyline.controllers())[0];
        let loa = [start, start + Vec2::new(0.0, 200.0)];
        let options = LoaPoseOptions {
            squash_stretch: true,
            root: RootTranslation::None,
            ..Default::default()
        };
        let posed = pose_with_loa(&rig, &pose, &camera, &bodyline, &loa, &options).unwrap();
        let cam = camera.to_gpu();
        let w = posed.pose.world_positions(&rig);
        for (c, t) in bodyline.controllers().iter().zip(&posed.targets).skip(1) {
            let (p, q) = (
                Vec2::from(project_point(&cam, w[*c]).pixel),
                Vec2::from(project_point(&cam, *t).pixel),
            );
            assert!(
                p.distance(q) < 2.0,
                "{} is {} px off its LOA point",
                rig.name(*c),
                p.distance(q)
            );
        }
    }

    #[test]
    fn two_sub_bodylines_meet_the_loa_ends() {
        let (rig, pose, camera, bodyline) = setup("FootL", "HandR");
        assert_eq!(
            bodyline.sub_bodylines().len(),
            2,
            "foot to hand splits at the COG"
        );
        let loa: Vec<Vec2> = screen(&rig, &pose, &camera, bodyline.controllers())
            .iter()
            .map(|p| {
                Vec2::new(480.0, 270.0)
                    + glam::Mat2::from_angle(0.3) * (*p - Vec2::new(480.0, 270.0))
                    + Vec2::new(30.0, 0.0)
            })
            .collect();
        let posed = pose_with_loa(
            &rig,
            &pose,
            &camera,
            &bodyline,
            &loa,
            &LoaPoseOptions::default(),
        )
        .unwrap();
        let px = screen(&rig, &posed.pose, &camera, bodyline.controllers());
        let (first, last) = (px[0], px[px.len() - 1]);
        let mid = 0.5 * (first + last);
        let loa_mid = 0.5 * (loa[0] + loa[loa.len() - 1]);
        assert!(
            mid.distance(loa_mid) < 3.0,
            "end midpoint {mid} vs LOA {loa_mid}"
        );
        let (d, l) = (
            (last - first).normalize(),
            (loa[loa.len() - 1] - loa[0]).normalize(),
        );
        assert!(d.dot(l) > 0.999, "end segment along the LOA's: {d} vs {l}");
    }

    #[test]
    fn loa_from_pose_round_trip_nearly_keeps_the_pose() {
        let (rig, pose, camera, bodyline) = setup("FootL", "Head");
        let fit = loa_from_pose(
            &rig,
            &pose,
            &camera,
            &bodyline,
            crate::tools::loa::DEFAULT_ALPHA,
        )
        .unwrap();
        let posed = pose_with_loa(
            &rig,
            &pose,
            &camera,
            &bodyline,
            &fit.flatten(64),
            &LoaPoseOptions::default(),
        )
        .unwrap();
        let (a, b) = (pose.world_positions(&rig), posed.pose.world_positions(&rig));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0f32, f32::max);
        println!("§2.6 round trip on FootL→Head: max controller displacement {worst:.4} m (1.7 m character)");
        assert!(
            worst < 0.1,
            "the LOA fitted to a pose re-poses it within 10 cm: {worst}"
        );
    }

    #[test]
    fn two_cans_twist_turns_the_end_about_local_y() {
        let (rig, pose, camera, bodyline) = setup("ShoulderL", "HandL");
        let loa = screen(&rig, &pose, &camera, bodyline.controllers());
        let base = pose_with_loa(
            &rig,
            &pose,
            &camera,
            &bodyline,
            &loa,
            &LoaPoseOptions::default(),
        )
        .unwrap();
        let options = LoaPoseOptions {
            twist: Some([0.0, 1.0]),
            ..Default::default()
        };
        let twisted = pose_with_loa(&rig, &pose, &camera, &bodyline, &loa, &options).unwrap();
        let hand = bodyline.end();
        let delta = base.pose.local[hand].rotation.inverse() * twisted.pose.local[hand].rotation;
        let (axis, angle) = delta.to_axis_angle();
        assert!(
            (angle - 1.0).abs() < 1e-4 && axis.abs_diff_eq(Vec3::Y, 1e-4),
            "hand twisted 1 rad about +Y: {axis} {angle}"
        );
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let (rig, pose, camera, bodyline) = setup("ShoulderL", "HandL");
        let o = LoaPoseOptions::default();
        let one = [Vec2::new(1.0, 2.0)];
        assert_eq!(
            pose_with_loa(&rig, &pose, &camera, &bodyline, &one, &o).err(),
            Some(PoseError::Stroke(StrokeError::OneSample)),
            "one-point LOA"
        );
        let nan = [Vec2::ZERO, Vec2::new(f32::NAN, 0.0)];
        assert!(
            matches!(
                pose_with_loa(&rig, &pose, &camera, &bodyline, &nan, &o),
                Err(PoseError::Stroke(_))
            ),
            "NaN LOA"
        );
        let tiny = [Vec2::ZERO, Vec2::ONE];
        assert!(
            matches!(
                pose_with_loa(&rig, &pose, &camera, &bodyline, &tiny, &o),
                Err(PoseError::LineTooShort { .. })
            ),
            "a line shorter than the bodyline needs"
        );
        let line = [Vec2::ZERO, Vec2::splat(100.0)];
        let locked = LoaPoseOptions {
            lock_axis: Some(Vec3::ZERO),
            ..o
        };
        assert_eq!(
            pose_with_loa(&rig, &pose, &camera, &bodyline, &line, &locked).err(),
            Some(PoseError::BadOption),
            "zero axis"
        );
        let short = Pose {
            local: pose.local[..3].to_vec(),
        };
        assert!(
            matches!(
                pose_with_loa(&rig, &short, &camera, &bodyline, &line, &o),
                Err(PoseError::PoseSize { .. })
            ),
            "short pose"
        );
        let behind = Camera::look_at(
            Vec3::new(0.0, 1.0, -0.5),
            Vec3::new(0.0, 1.0, -5.0),
            0.8,
            Vec2::new(640.0, 480.0),
        );
        assert!(
            matches!(
                pose_with_loa(&rig, &pose, &behind, &bodyline, &line, &o),
                Err(PoseError::Behind(_))
            ),
            "behind the camera"
        );
    }
}
