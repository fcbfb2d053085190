//! BVH export.
//!
//! - **Layout**: a scene read from BVH is written with its own joints, End
//!   Sites, offsets and channels, in file order. Each joint keeps its
//!   channel order and so its rotation order. A joint whose edited motion
//!   its channels cannot hold (a translation on a joint without position
//!   channels, a full rotation on a joint with one or two rotation
//!   channels) gets all three position and rotation channels, the file's
//!   rotation axes first; [`super::Encoded::notes`] names them. Any other
//!   scene gets a layout from its rig: every controller a `JOINT` (roots
//!   and translated joints with six channels, the others
//!   `Zrotation Xrotation Yrotation`), [`Rig::root_parent`] folded into
//!   the roots, names with spaces or braces written with `_`.
//! - **Values**: one line per whole frame, from `min(first key, 0)` to the
//!   last key (and the source's last frame), so frame numbers stay those of
//!   the file. Where a joint's pose at a frame is the one the source's
//!   values give, those values are written unchanged (a frame where every
//!   joint's is: the source's own line, copied); elsewhere the
//!   rotation is decomposed in the joint's order and each angle unwrapped
//!   to the nearest turn of the previous frame's, so that readers which
//!   interpolate angles see no 360° jumps. Read → write → read is the same
//!   motion; read → write without edits gives the source's numbers.
//! - Scale is not written (BVH has none): a note says so when the rig or
//!   the clip has any.

use crate::export::ExportError;
use crate::import::bvh::{channel_transform, BvhJoint, BvhLayout, Channel};
use crate::import::{ImportedScene, Source};
use crate::model::clip::{Clip, MAX_BAKED_FRAMES};
use crate::model::rig::Rig;
use crate::model::transform::Transform;
use glam::{EulerRot, Quat, Vec3};
use std::fmt::Write as _;

/// Encodes `clip` as BVH text.
pub(crate) fn encode(
    scene: &ImportedScene,
    clip: &Clip,
    notes: &mut Vec<String>,
) -> Result<String, ExportError> {
    let rig = &scene.rig;
    let (layout, names) = match &scene.source {
        Source::Bvh(layout) => {
            if layout.joints.len() != rig.len()
                || layout.joints.iter().any(|j| j.controller >= rig.len())
            {
                return Err(ExportError::RigMismatch(format!(
                    "the BVH source has {} joints, the rig {} controllers",
                    layout.joints.len(),
                    rig.len()
                )));
            }
            let names = layout
                .joints
                .iter()
                .map(|j| rig.name(j.controller).to_owned())
                .collect();
            (layout.as_ref().clone(), names)
        }
        Source::Gltf(_) | Source::Generated => from_rig(rig, clip, notes)?,
    };
    let (first, last) = clip.frame_range().unwrap_or((0.0, 0.0));
    let start = (first.ceil() as i64).min(0);
    let end = (last.floor() as i64)
        .max(layout.frames as i64 - 1)
        .max(start);
    if (end - start) as f32 > MAX_BAKED_FRAMES {
        return Err(ExportError::Unsupported(format!(
            "frames {start}..={end} are more than {MAX_BAKED_FRAMES} BVH lines"
        )));
    }
    let folded = !matches!(scene.source, Source::Bvh(_));
    // Read from BVH, a controller whose track is the file's needs no
    // sampling: its source rows are copied.
    let changed: Option<Vec<bool>> = match (&scene.source, scene.clips.first()) {
        (Source::Bvh(_), Some(read)) => Some(
            (0..rig.len())
                .map(|c| read.track(c) != clip.track(c))
                .collect(),
        ),
        _ => None,
    };
    let motion: Vec<Vec<(Vec3, Quat)>> = (start..=end)
        .map(|f| {
            // Past the file's frames every controller is sampled.
            let inside = f >= 0 && (f as usize) < layout.frames;
            let needed = changed.as_deref().filter(|_| inside);
            local_motion(rig, clip, f as f32, folded, needed, notes)
        })
        .collect();
    let has_scale = (0..rig.len()).any(|c| {
        !rig.rest(c).scale.abs_diff_eq(Vec3::ONE, 1e-5)
            || clip
                .track(c)
                .is_some_and(|t| t.scale.iter().any(Option::is_some))
    });
    if has_scale {
        notes.push("scale is not written (BVH has no scale channels)".into());
    }
    let source = SourceRows::new(changed.as_deref(), &layout, &motion, start);
    let plans = plan_channels(&layout, &motion, &source, notes, &names);
    let mut text = hierarchy(&layout, &plans, &names);
    let frame_time = if (1.0 / layout.frame_time) == clip.frame_rate() {
        layout.frame_time
    } else {
        1.0 / clip.frame_rate()
    };
    let _ = writeln!(
        text,
        "MOTION\nFrames: {}\nFrame Time: {frame_time}",
        end - start + 1
    );
    let widened = plans.iter().any(|p| p.widened);
    let mut previous: Vec<Vec<f32>> = plans.iter().map(|p| vec![0.0; p.channels.len()]).collect();
    for (k, pose) in motion.iter().enumerate() {
        // A frame the source holds as it is: its own line, unchanged.
        if let (false, Some(line)) = (widened, source.line(&layout, k)) {
            text.push_str(line);
            text.push('\n');
            for (j, prev) in previous.iter_mut().enumerate() {
                if let Some(row) = source.row(&layout, j, k) {
                    prev.clear();
                    prev.extend_from_slice(row);
                }
            }
            continue;
        }
        let mut words = 0;
        for (j, joint) in layout.joints.iter().enumerate() {
            let plan = &plans[j];
            if joint.end_site || plan.channels.is_empty() {
                continue;
            }
            let (t, q) = pose[joint.controller];
            let values = match source.row(&layout, j, k) {
                Some(row) if !plan.widened => row.to_vec(),
                _ => channel_values(joint.offset, &plan.channels, t, q, &previous[j]),
            };
            for v in &values {
                if words > 0 {
                    text.push(' ');
                }
                let _ = write!(text, "{v}");
                words += 1;
            }
            previous[j] = values;
        }
        text.push('\n');
    }
    Ok(text)
}

/// Where the source's values still give the clip's pose: per joint and
/// written frame, whether its row may be copied. A joint whose track is
/// the one read from the file matches at every source frame; an edited
/// joint is compared frame by frame.
struct SourceRows {
    /// Index of each joint's first value in a source row.
    starts: Vec<usize>,
    /// Values per source frame.
    per_frame: usize,
    /// First written frame.
    start: i64,
    /// `matches[j][k]`: joint `j`'s source row at written frame `k` gives
    /// its pose (empty for a scene not read from BVH).
    matches: Vec<Vec<bool>>,
}

impl SourceRows {
    /// `changed`: per controller, whether its track differs from the
    /// file's (`None`: not read from BVH).
    fn new(
        changed: Option<&[bool]>,
        layout: &BvhLayout,
        motion: &[Vec<(Vec3, Quat)>],
        start: i64,
    ) -> Self {
        let mut starts = Vec::with_capacity(layout.joints.len());
        let mut at = 0;
        for j in &layout.joints {
            starts.push(at);
            at += j.channels.len();
        }
        let mut rows = Self {
            starts,
            per_frame: at,
            start,
            matches: Vec::new(),
        };
        let Some(changed) = changed else {
            return rows;
        };
        rows.matches = layout
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let c = joint.controller;
                let unchanged = !changed.get(c).copied().unwrap_or(true);
                (0..motion.len())
                    .map(|k| match rows.row(layout, j, k) {
                        None => false,
                        Some(_) if unchanged => true,
                        Some(row) => {
                            let (t, q) = motion[k][c];
                            matches_row(joint, row, t, q)
                        }
                    })
                    .collect()
            })
            .collect();
        rows
    }

    /// Joint `j`'s source values at written frame `k`, when they give its
    /// pose there.
    fn row<'l>(&self, layout: &'l BvhLayout, j: usize, k: usize) -> Option<&'l [f32]> {
        let frame = self.start + k as i64;
        if frame < 0 || frame as usize >= layout.frames {
            return None;
        }
        if self.matches.get(j).is_some_and(|m| !m[k]) {
            return None;
        }
        let at = frame as usize * self.per_frame + self.starts[j];
        layout.values.get(at..at + layout.joints[j].channels.len())
    }

    /// Whether joint `j`'s source row at written frame `k` gives its pose.
    fn matches(&self, j: usize, k: usize) -> bool {
        self.matches.get(j).is_some_and(|m| m[k])
    }

    /// The source's line for written frame `k`, when every joint matches.
    fn line<'l>(&self, layout: &'l BvhLayout, k: usize) -> Option<&'l str> {
        let frame = self.start + k as i64;
        if frame < 0 || self.matches.is_empty() {
            return None;
        }
        let all = (0..layout.joints.len())
            .all(|j| layout.joints[j].channels.is_empty() || self.matches(j, k));
        let lines = layout.lines.as_ref()?;
        all.then(|| lines.get(frame as usize).map(String::as_str))
            .flatten()
    }
}

/// The channels one joint is written with.
struct Plan {
    channels: Vec<Channel>,
    /// Whether they differ from the source's.
    widened: bool,
}

/// Local (translation, rotation) of every controller at `frame`, with the
/// root parent folded into the roots when `fold`; with `needed`, only the
/// controllers it marks are evaluated (the others are left at identity).
fn local_motion(
    rig: &Rig,
    clip: &Clip,
    frame: f32,
    fold: bool,
    needed: Option<&[bool]>,
    notes: &mut Vec<String>,
) -> Vec<(Vec3, Quat)> {
    if let Some(needed) = needed {
        return (0..rig.len())
            .map(|c| match (needed.get(c), clip.track(c)) {
                (Some(true), Some(track)) => {
                    let t = track.apply(*rig.rest(c), frame);
                    (t.translation, t.rotation)
                }
                (Some(true), None) => (rig.rest(c).translation, rig.rest(c).rotation),
                _ => (Vec3::ZERO, Quat::IDENTITY),
            })
            .collect();
    }
    let pose = clip.sample(rig, frame);
    (0..rig.len())
        .map(|c| {
            let local = pose.local_of(rig, c);
            if fold && rig.parent(c).is_none() {
                let t = Transform::from_mat4(&(rig.root_parent() * local.to_mat4()));
                let note = "the transform above the skeleton has a scale, which BVH cannot hold";
                if !t.scale.abs_diff_eq(local.scale, 1e-4) && !notes.iter().any(|n| n == note) {
                    notes.push(note.into());
                }
                (t.translation, t.rotation)
            } else {
                (local.translation, local.rotation)
            }
        })
        .collect()
}

/// Whether the source's values `row` give the pose `(t, q)`.
fn matches_row(joint: &BvhJoint, row: &[f32], t: Vec3, q: Quat) -> bool {
    let (rt, rq) = channel_transform(joint.offset, &joint.channels, row);
    let eps = 1e-5 * t.abs().max_element().max(1.0);
    rt.abs_diff_eq(t, eps) && (rq.abs_diff_eq(q, 1e-5) || rq.abs_diff_eq(-q, 1e-5))
}

/// Keeps each joint's channels where its motion fits them, widens them
/// where it does not.
fn plan_channels(
    layout: &BvhLayout,
    motion: &[Vec<(Vec3, Quat)>],
    source: &SourceRows,
    notes: &mut Vec<String>,
    names: &[String],
) -> Vec<Plan> {
    let mut widened_names = Vec::new();
    let plans = layout
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let rotations: Vec<usize> = joint
                .channels
                .iter()
                .filter_map(|c| match c {
                    Channel::Rotation(a) => Some(*a),
                    Channel::Position(_) => None,
                })
                .collect();
            let full_rotation = distinct(&rotations) == 3;
            let fits = joint.end_site
                || motion.iter().enumerate().all(|(k, pose)| {
                    let (t, q) = pose[joint.controller];
                    source.matches(j, k)
                        || (translation_fits(joint, t)
                            && (full_rotation || (rotations.is_empty() && is_identity(q))))
                });
            if fits {
                return Plan {
                    channels: joint.channels.clone(),
                    widened: false,
                };
            }
            widened_names.push(names[j].clone());
            let mut order: Vec<usize> = Vec::new();
            for a in rotations.into_iter().chain(0..3) {
                if !order.contains(&a) {
                    order.push(a);
                }
            }
            let channels = (0..3)
                .map(Channel::Position)
                .chain(order.into_iter().map(Channel::Rotation))
                .collect();
            Plan {
                channels,
                widened: true,
            }
        })
        .collect();
    if !widened_names.is_empty() {
        notes.push(format!(
            "{} joint(s) got six channels to hold their edited motion: {}",
            widened_names.len(),
            widened_names.join(", ")
        ));
    }
    plans
}

fn distinct(axes: &[usize]) -> usize {
    (0..3).filter(|a| axes.contains(a)).count()
}

fn is_identity(q: Quat) -> bool {
    q.abs_diff_eq(Quat::IDENTITY, 1e-6) || q.abs_diff_eq(-Quat::IDENTITY, 1e-6)
}

/// Whether the axes without a position channel stay at the offset.
fn translation_fits(joint: &BvhJoint, t: Vec3) -> bool {
    let eps = 1e-5 * t.abs().max_element().max(1.0);
    (0..3).all(|a| {
        joint.channels.contains(&Channel::Position(a)) || (t[a] - joint.offset[a]).abs() <= eps
    })
}

/// Channel values for `(t, q)`: positions relative to the offset,
/// rotations decomposed in the channels' order and unwrapped towards
/// `previous`.
fn channel_values(
    offset: Vec3,
    channels: &[Channel],
    t: Vec3,
    q: Quat,
    previous: &[f32],
) -> Vec<f32> {
    let axes: Vec<usize> = channels
        .iter()
        .filter_map(|c| match c {
            Channel::Rotation(a) => Some(*a),
            Channel::Position(_) => None,
        })
        .collect();
    let angles: [f32; 3] = match euler_order(&axes) {
        Some(order) => {
            let (a, b, c) = q.to_euler(order);
            [a.to_degrees(), b.to_degrees(), c.to_degrees()]
        }
        None => [0.0; 3],
    };
    let mut next_angle = angles.iter();
    channels
        .iter()
        .enumerate()
        .map(|(k, c)| match c {
            Channel::Position(a) => t[*a] - offset[*a],
            Channel::Rotation(_) => {
                let v = next_angle.next().copied().unwrap_or(0.0);
                let p = previous.get(k).copied().unwrap_or(0.0);
                v + 360.0 * ((p - v) / 360.0).round()
            }
        })
        .collect()
}

/// glam's intrinsic order for rotation channels about three distinct axes
/// (`Zrotation Xrotation Yrotation` = `Rz·Rx·Ry` = [`EulerRot::ZXY`]).
fn euler_order(axes: &[usize]) -> Option<EulerRot> {
    match axes {
        [0, 1, 2] => Some(EulerRot::XYZ),
        [0, 2, 1] => Some(EulerRot::XZY),
        [1, 0, 2] => Some(EulerRot::YXZ),
        [1, 2, 0] => Some(EulerRot::YZX),
        [2, 0, 1] => Some(EulerRot::ZXY),
        [2, 1, 0] => Some(EulerRot::ZYX),
        _ => None,
    }
}

/// A layout for a rig that was not read from BVH, and its joint names.
fn from_rig(
    rig: &Rig,
    clip: &Clip,
    notes: &mut Vec<String>,
) -> Result<(BvhLayout, Vec<String>), ExportError> {
    let mut joints = Vec::with_capacity(rig.len());
    let mut names = Vec::with_capacity(rig.len());
    let mut stack: Vec<(usize, Option<usize>)> =
        rig.roots().into_iter().rev().map(|r| (r, None)).collect();
    while let Some((c, parent)) = stack.pop() {
        let index = joints.len();
        let rest = *rig.rest(c);
        let offset = match parent {
            None => Transform::from_mat4(&(rig.root_parent() * rest.to_mat4())).translation,
            Some(_) => rest.translation,
        };
        let translated = parent.is_none()
            || clip
                .track(c)
                .is_some_and(|t| t.translation.iter().any(Option::is_some));
        let rotation = [2, 0, 1].map(Channel::Rotation);
        let channels = if translated {
            (0..3).map(Channel::Position).chain(rotation).collect()
        } else {
            rotation.to_vec()
        };
        joints.push(BvhJoint {
            controller: c,
            parent,
            offset,
            channels,
            end_site: false,
        });
        names.push(bvh_name(rig.name(c)));
        for &child in rig.children(c).iter().rev() {
            stack.push((child, Some(index)));
        }
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(dup) = names.iter().find(|n| !seen.insert(n.as_str())) {
        return Err(ExportError::Unsupported(format!(
            "two controllers are both `{dup}` once written as BVH names"
        )));
    }
    if names.iter().zip(rig.names()).any(|(a, b)| a != b) {
        notes.push("names with spaces or braces are written with `_`".into());
    }
    let layout = BvhLayout {
        joints,
        frame_time: 1.0 / clip.frame_rate(),
        frames: 0,
        values: Vec::new(),
        lines: None,
    };
    Ok((layout, names))
}

/// A name BVH can hold: one word without braces.
fn bvh_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_whitespace() || c == '{' || c == '}' {
                '_'
            } else {
                c
            }
        })
        .collect()
}

/// The `HIERARCHY` section: joints in layout order, nested by parent.
fn hierarchy(layout: &BvhLayout, plans: &[Plan], names: &[String]) -> String {
    let mut text = String::from("HIERARCHY\n");
    let mut open: Vec<usize> = Vec::new();
    let close = |text: &mut String, depth: usize| {
        let _ = writeln!(text, "{}}}", "  ".repeat(depth));
    };
    for (j, joint) in layout.joints.iter().enumerate() {
        while open.last().is_some_and(|&o| Some(o) != joint.parent) {
            open.pop();
            close(&mut text, open.len());
        }
        let pad = "  ".repeat(open.len());
        let o = joint.offset;
        if joint.end_site {
            let _ = writeln!(
                text,
                "{pad}End Site\n{pad}{{\n{pad}  OFFSET {} {} {}\n{pad}}}",
                o.x, o.y, o.z
            );
            continue;
        }
        let kind = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(text, "{pad}{kind} {}\n{pad}{{", names[j]);
        let _ = writeln!(text, "{pad}  OFFSET {} {} {}", o.x, o.y, o.z);
        let channels: Vec<String> = plans[j].channels.iter().map(|c| channel_name(*c)).collect();
        let _ = writeln!(
            text,
            "{pad}  CHANNELS {} {}",
            channels.len(),
            channels.join(" ")
        );
        open.push(j);
    }
    while !open.is_empty() {
        open.pop();
        close(&mut text, open.len());
    }
    text
}

fn channel_name(c: Channel) -> String {
    match c {
        Channel::Position(a) => format!("{}position", ["X", "Y", "Z"][a]),
        Channel::Rotation(a) => format!("{}rotation", ["X", "Y", "Z"][a]),
    }
}
