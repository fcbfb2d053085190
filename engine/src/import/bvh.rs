//! BVH (Biovision hierarchy) import: our own parser.
//!
//! - Line endings: LF, CRLF, or a mix (the CMU conversions mix them).
//! - Channels: any subset of `Xposition Yposition Zposition Xrotation
//!   Yrotation Zrotation`, in any order, per joint. Rotations compose in
//!   the listed order (`Zrotation Xrotation Yrotation` → `Rz·Rx·Ry`),
//!   degrees. Translation = `OFFSET` + position channels.
//! - `End Site`: kept, as a leaf controller named `<parent>_end` (with
//!   `#<n>` appended if that name is taken) whose rest translation is the
//!   site's offset. The tips (head top, toes, fingers) are where maximal
//!   bodylines end, so dropping them would shorten every bodyline.
//! - `MOTION`: `Frames:` and `Frame Time:` give a clip at `1 / Frame Time`
//!   fps with one key per frame (frame `k` = the `k`-th line, from 0);
//!   rotations are slerped, translations linear, between frames.
//! - Units are kept as in the file (CMU files are not in metres).
//!
//! Every error gives the 1-based line where it was found. The channel
//! layout and the motion values are kept ([`BvhLayout`]) so that
//! `crate::export` writes a clip back with the file's own channels.

use crate::import::{ImportedScene, Source};
use crate::model::clip::{Clip, RotationKey, RotationTrack};
use crate::model::curve::Curve;
use crate::model::error::ModelError;
use crate::model::rig::{ControllerSpec, Rig};
use crate::model::transform::Transform;
use glam::{Quat, Vec3};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// One BVH channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Translation along an axis (0 = X, 1 = Y, 2 = Z).
    Position(usize),
    /// Rotation about an axis (0 = X, 1 = Y, 2 = Z), in degrees.
    Rotation(usize),
}

/// Reads and parses a BVH file.
pub fn load(path: &Path) -> Result<ImportedScene, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("bvh");
    parse(&text, name)
}

struct Joint {
    name: String,
    parent: Option<usize>,
    offset: Vec3,
    channels: Vec<Channel>,
    end_site: bool,
}

/// A BVH file's hierarchy as written (joints in file order, each with its
/// channels) and its motion values: what the BVH exporter writes back.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhLayout {
    /// Joints and End Sites in file order (depth first).
    pub joints: Vec<BvhJoint>,
    /// `Frame Time:` as written.
    pub frame_time: f32,
    /// `Frames:`.
    pub frames: usize,
    /// The motion values, `frames` rows of every joint's channels.
    pub values: Vec<f32>,
    /// The text of each frame's line, when each frame is one line.
    pub lines: Option<Vec<String>>,
}

/// One joint of a [`BvhLayout`].
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// Its controller in the imported rig.
    pub controller: usize,
    /// Index of the parent in [`BvhLayout::joints`].
    pub parent: Option<usize>,
    /// `OFFSET`.
    pub offset: Vec3,
    /// `CHANNELS`, in file order.
    pub channels: Vec<Channel>,
    /// Whether this is an `End Site`.
    pub end_site: bool,
}

/// The local translation and rotation one joint's channel values give.
pub fn channel_transform(offset: Vec3, channels: &[Channel], values: &[f32]) -> (Vec3, Quat) {
    let mut t = offset;
    let mut q = Quat::IDENTITY;
    for (&c, &v) in channels.iter().zip(values) {
        match c {
            Channel::Position(a) => t[a] += v,
            Channel::Rotation(a) => q *= Quat::from_axis_angle(Vec3::AXES[a], v.to_radians()),
        }
    }
    (t, q)
}

struct Tokens<'a> {
    items: Vec<(&'a str, usize)>,
    pos: usize,
    last_line: usize,
}

fn bvh_err(line: usize, message: impl Into<String>) -> ModelError {
    ModelError::Bvh {
        line,
        message: message.into(),
    }
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        let mut items = Vec::new();
        let mut last_line = 1;
        for (i, line) in text.split('\n').enumerate() {
            let line_no = i + 1;
            last_line = line_no;
            for word in line.split_whitespace() {
                // Braces may touch other words ("Site{").
                let mut rest = word;
                while !rest.is_empty() {
                    match rest.find(['{', '}']) {
                        Some(0) => {
                            items.push((&rest[..1], line_no));
                            rest = &rest[1..];
                        }
                        Some(k) => {
                            items.push((&rest[..k], line_no));
                            rest = &rest[k..];
                        }
                        None => {
                            items.push((rest, line_no));
                            rest = "";
                        }
                    }
                }
            }
        }
        Self {
            items,
            pos: 0,
            last_line,
        }
    }

    fn line(&self) -> usize {
        self.items.get(self.pos).map_or(self.last_line, |t| t.1)
    }

    fn peek(&self) -> Option<&'a str> {
        self.items.get(self.pos).map(|t| t.0)
    }

    fn next(&mut self, what: &str) -> Result<(&'a str, usize), ModelError> {
        let t = self.items.get(self.pos).copied().ok_or_else(|| {
            bvh_err(
                self.last_line,
                format!("unexpected end of file, expected {what}"),
            )
        })?;
        self.pos += 1;
        Ok(t)
    }

    fn expect(&mut self, word: &str) -> Result<usize, ModelError> {
        let (t, line) = self.next(&format!("`{word}`"))?;
        if t.eq_ignore_ascii_case(word) {
            Ok(line)
        } else {
            Err(bvh_err(line, format!("expected `{word}`, found `{t}`")))
        }
    }

    fn number<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, ModelError> {
        let (t, line) = self.next(what)?;
        t.parse()
            .map_err(|_| bvh_err(line, format!("expected {what}, found `{t}`")))
    }

    fn float(&mut self, what: &str) -> Result<f32, ModelError> {
        let line = self.line();
        let v: f32 = self.number(what)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bvh_err(line, format!("{what} is not finite")))
        }
    }

    fn vec3(&mut self) -> Result<Vec3, ModelError> {
        Ok(Vec3::new(
            self.float("an offset")?,
            self.float("an offset")?,
            self.float("an offset")?,
        ))
    }
}

fn channel(word: &str, line: usize) -> Result<Channel, ModelError> {
    let lower = word.to_ascii_lowercase();
    let axis = match lower.as_bytes().first() {
        Some(b'x') => 0,
        Some(b'y') => 1,
        Some(b'z') => 2,
        _ => return Err(bvh_err(line, format!("unknown channel `{word}`"))),
    };
    match &lower[1..] {
        "position" => Ok(Channel::Position(axis)),
        "rotation" => Ok(Channel::Rotation(axis)),
        _ => Err(bvh_err(line, format!("unknown channel `{word}`"))),
    }
}

/// Parses BVH text; `name` names the clip.
pub fn parse(text: &str, name: &str) -> Result<ImportedScene, ModelError> {
    let mut tok = Tokens::new(text);
    tok.expect("HIERARCHY")?;
    let mut joints: Vec<Joint> = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    let mut names = HashSet::new();
    loop {
        let (word, line) = tok.next("a joint, `}` or `MOTION`")?;
        match word {
            w if w.eq_ignore_ascii_case("ROOT") || w.eq_ignore_ascii_case("JOINT") => {
                let is_root = w.eq_ignore_ascii_case("ROOT");
                if is_root != open.is_empty() {
                    let msg = if is_root {
                        "ROOT inside a joint"
                    } else {
                        "JOINT outside any ROOT"
                    };
                    return Err(bvh_err(line, msg));
                }
                let (jname, _) = tok.next("a joint name")?;
                if !names.insert(jname.to_owned()) {
                    return Err(bvh_err(line, format!("duplicate joint name `{jname}`")));
                }
                tok.expect("{")?;
                check_joint_count(joints.len(), line)?;
                joints.push(Joint {
                    name: jname.to_owned(),
                    parent: open.last().copied(),
                    offset: Vec3::ZERO,
                    channels: Vec::new(),
                    end_site: false,
                });
                open.push(joints.len() - 1);
            }
            w if w.eq_ignore_ascii_case("End") => {
                tok.expect("Site")?;
                // Some writers name the site (`End Site HeadEnd`): the name
                // is read and the site named as every other one.
                if tok.peek() != Some("{") {
                    tok.next("an End Site's `{`")?;
                }
                tok.expect("{")?;
                tok.expect("OFFSET")?;
                let offset = tok.vec3()?;
                tok.expect("}")?;
                let Some(&parent) = open.last() else {
                    return Err(bvh_err(line, "End Site outside any joint"));
                };
                let base = format!("{}_end", joints[parent].name);
                let mut site = base.clone();
                let mut k = 2;
                while names.contains(&site) {
                    site = format!("{base}#{k}");
                    k += 1;
                }
                names.insert(site.clone());
                check_joint_count(joints.len(), line)?;
                joints.push(Joint {
                    name: site,
                    parent: Some(parent),
                    offset,
                    channels: Vec::new(),
                    end_site: true,
                });
            }
            w if w.eq_ignore_ascii_case("OFFSET") => {
                let &j = open
                    .last()
                    .ok_or_else(|| bvh_err(line, "OFFSET outside any joint"))?;
                joints[j].offset = tok.vec3()?;
            }
            w if w.eq_ignore_ascii_case("CHANNELS") => {
                let &j = open
                    .last()
                    .ok_or_else(|| bvh_err(line, "CHANNELS outside any joint"))?;
                let count: usize = tok.number("a channel count")?;
                if count > 6 {
                    return Err(bvh_err(line, format!("{count} channels (at most 6)")));
                }
                let mut channels = Vec::with_capacity(count);
                for _ in 0..count {
                    let (c, cline) = tok.next("a channel name")?;
                    channels.push(channel(c, cline)?);
                }
                joints[j].channels = channels;
            }
            "}" => {
                if open.pop().is_none() {
                    return Err(bvh_err(line, "unmatched `}`"));
                }
            }
            w if w.eq_ignore_ascii_case("MOTION") => {
                if !open.is_empty() {
                    return Err(bvh_err(line, "MOTION before the hierarchy is closed"));
                }
                break;
            }
            other => return Err(bvh_err(line, format!("unexpected `{other}`"))),
        }
    }
    if joints.is_empty() {
        return Err(bvh_err(tok.line(), "no joints before MOTION"));
    }

    // "Frames: n" and "Frame Time: dt" (the colon may be attached or not).
    let (w, line) = tok.next("`Frames:`")?;
    let frames: usize = match w.strip_prefix("Frames:") {
        Some("") => tok.number("a frame count")?,
        Some(rest) => rest
            .parse()
            .map_err(|_| bvh_err(line, format!("bad frame count `{rest}`")))?,
        None => return Err(bvh_err(line, format!("expected `Frames:`, found `{w}`"))),
    };
    tok.expect("Frame")?;
    let (w, line) = tok.next("`Time:`")?;
    let frame_time: f32 = match w.strip_prefix("Time:") {
        Some("") => tok.float("a frame time")?,
        Some(rest) => rest
            .parse()
            .map_err(|_| bvh_err(line, format!("bad frame time `{rest}`")))?,
        None => return Err(bvh_err(line, format!("expected `Time:`, found `{w}`"))),
    };
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(bvh_err(
            line,
            format!("frame time {frame_time} is not positive"),
        ));
    }
    let per_frame: usize = joints.iter().map(|j| j.channels.len()).sum();
    let total = frames
        .checked_mul(per_frame)
        .filter(|&t| t <= tok.items.len())
        .ok_or_else(|| {
            bvh_err(
                line,
                format!("{frames} frames of {per_frame} values exceed the file"),
            )
        })?;
    let first_value = tok.pos;
    let mut values = Vec::with_capacity(total);
    for _ in 0..total {
        values.push(tok.float("a channel value")?);
    }
    let warnings = extra_frames(&tok.items[tok.pos..], frames, per_frame)?;
    let lines = frame_lines(
        text,
        &tok.items[first_value..total + first_value],
        frames,
        per_frame,
    );
    let mut scene = build(joints, values, frames, frame_time, name)?;
    if let Source::Bvh(layout) = &mut scene.source {
        layout.lines = lines;
    }
    scene.warnings = warnings;
    Ok(scene)
}

/// Joints and End Sites a BVH may hold: a rig's set-up walks its
/// hierarchy per joint, so a deeper one would take minutes, and no
/// skeleton we know of comes near (docs/errors.md).
pub const MAX_JOINTS: usize = 10_000;

fn check_joint_count(count: usize, line: usize) -> Result<(), ModelError> {
    if count >= MAX_JOINTS {
        return Err(bvh_err(
            line,
            format!(
                "more than {MAX_JOINTS} joints and End Sites: Croquis reads at most {MAX_JOINTS}"
            ),
        ));
    }
    Ok(())
}

/// Motion values past the frames `Frames:` declares: whole frames of
/// numbers are ignored with a warning naming their first line (files with
/// one line too many circulate, and other readers take them); anything
/// else there is an error.
fn extra_frames(
    rest: &[(&str, usize)],
    frames: usize,
    per_frame: usize,
) -> Result<Vec<String>, ModelError> {
    let Some(&(first, line)) = rest.first() else {
        return Ok(Vec::new());
    };
    if let Some(&(word, at)) = rest.iter().find(|(w, _)| w.parse::<f32>().is_err()) {
        return Err(bvh_err(
            at,
            format!("unexpected `{word}` after {frames} frames"),
        ));
    }
    if per_frame == 0 || !rest.len().is_multiple_of(per_frame) {
        return Err(bvh_err(
            line,
            format!("unexpected `{first}` after {frames} frames: {} values, not whole frames of {per_frame}", rest.len()),
        ));
    }
    Ok(vec![format!(
        "BVH line {line}: {} motion frame(s) past the {frames} that `Frames:` declares, ignored",
        rest.len() / per_frame.max(1)
    )])
}

/// The text of each motion line, when every frame is one line of its own
/// (as every BVH writer we know does): the exporter copies a line it
/// would write unchanged instead of printing its numbers again.
fn frame_lines(
    text: &str,
    values: &[(&str, usize)],
    frames: usize,
    per_frame: usize,
) -> Option<Vec<String>> {
    if per_frame == 0 {
        return None;
    }
    let all: Vec<&str> = text.split('\n').collect();
    let mut lines = Vec::with_capacity(frames);
    let mut previous = 0;
    for row in values.chunks(per_frame) {
        let line = row[0].1;
        if line == previous || row.iter().any(|t| t.1 != line) {
            return None;
        }
        previous = line;
        // The line holds this row and nothing else.
        let text = all.get(line - 1)?;
        if text.split_whitespace().count() != per_frame {
            return None;
        }
        lines.push(text.trim().to_owned());
    }
    Some(lines)
}

fn build(
    joints: Vec<Joint>,
    values: Vec<f32>,
    frames: usize,
    frame_time: f32,
    name: &str,
) -> Result<ImportedScene, ModelError> {
    let fps = 1.0 / frame_time;
    let per_frame: usize = joints.iter().map(|j| j.channels.len()).sum();
    let specs = joints
        .iter()
        .map(|j| {
            ControllerSpec::bone(
                j.name.clone(),
                j.parent,
                Transform::from_translation(j.offset),
            )
        })
        .collect();
    let (rig, new_index) = Rig::build(specs, BTreeMap::new())?;
    let mut clip = Clip::new(name, fps, rig.len())?;
    let mut first = 0;
    for (j, joint) in joints.iter().enumerate() {
        let n_ch = joint.channels.len();
        if n_ch == 0 || frames == 0 {
            first += n_ch;
            continue;
        }
        let mut points: [Vec<(f32, f32)>; 3] = Default::default();
        let mut rot_keys = Vec::with_capacity(frames);
        for f in 0..frames {
            let row = &values[f * per_frame + first..f * per_frame + first + n_ch];
            let (t, q) = channel_transform(joint.offset, &joint.channels, row);
            let frame = f as f32;
            for (a, pts) in points.iter_mut().enumerate() {
                if joint.channels.contains(&Channel::Position(a)) {
                    pts.push((frame, t[a]));
                }
            }
            if joint
                .channels
                .iter()
                .any(|c| matches!(c, Channel::Rotation(_)))
            {
                rot_keys.push(RotationKey { frame, value: q });
            }
        }
        let track = clip.track_mut(new_index[j]);
        for (a, pts) in points.iter().enumerate() {
            if !pts.is_empty() {
                track.translation[a] = Some(Curve::linear(pts)?);
            }
        }
        if !rot_keys.is_empty() {
            track.rotation = Some(RotationTrack::new(rot_keys)?);
        }
        first += n_ch;
    }
    let layout = BvhLayout {
        joints: joints
            .into_iter()
            .enumerate()
            .map(|(j, joint)| BvhJoint {
                controller: new_index[j],
                parent: joint.parent,
                offset: joint.offset,
                channels: joint.channels,
                end_site: joint.end_site,
            })
            .collect(),
        frame_time,
        frames,
        values,
        lines: None,
    };
    Ok(ImportedScene {
        rig,
        clips: vec![clip],
        source: Source::Bvh(Box::new(layout)),
        warnings: Vec::new(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::model::pose::Pose;

    const SMALL: &str = "HIERARCHY\r\nROOT hips\r\n{\r\n  OFFSET 0 0 0\r\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n  JOINT knee\n  {\n    OFFSET 0 -1 0\n    CHANNELS 2 Yrotation Xrotation\n    End Site\n    {\n      OFFSET 0 -1 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n0 1 0 0 0 0 0 0\n1 1 0 0 0 0 0 90\n";

    #[test]
    fn parses_mixed_endings_and_end_sites() {
        let scene = parse(SMALL, "t").expect("valid");
        assert_eq!(
            scene.rig.names(),
            ["hips", "knee", "knee_end"],
            "end site named"
        );
        let clip = &scene.clips[0];
        assert_eq!(clip.frame_rate(), 2.0, "fps");
        let p = clip.sample(&scene.rig, 1.0).world_positions(&scene.rig);
        // Frame 1: hips at (1,1,0), knee rotated 90° about X: end goes to -Z.
        assert!(
            p[2].abs_diff_eq(Vec3::new(1.0, 0.0, -1.0), 1e-5),
            "{}",
            p[2]
        );
        let rest = Pose::rest(&scene.rig).world_positions(&scene.rig);
        assert!(rest[2].abs_diff_eq(Vec3::new(0.0, -2.0, 0.0), 1e-6), "rest");
    }

    #[test]
    fn lenient_reading_warns_and_ambiguity_stays_an_error() {
        // One motion line past `Frames:`: read as declared, one warning.
        let extra = format!("{SMALL}2 1 0 0 0 0 0 45\n");
        let scene = parse(&extra, "t").expect("read as declared");
        assert_eq!(scene.clips[0].frame_range(), Some((0.0, 1.0)));
        assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
        assert!(
            scene.warnings[0].starts_with("BVH line 21:"),
            "{:?}",
            scene.warnings
        );
        // Part of a frame, or a word, past the frames: still errors.
        for bad in [format!("{SMALL}2 1 0\n"), format!("{SMALL}Frames: 3\n")] {
            let err = parse(&bad, "t").expect_err("ambiguous").to_string();
            assert!(
                err.contains("BVH line 21") && err.contains("after 2 frames"),
                "{err}"
            );
        }
        // Tabs, no final newline, a long frame time and a named End Site.
        let relaxed = SMALL
            .replace("  ", "\t")
            .replace("Frame Time: 0.5", "Frame Time: 0.50000000000000000001")
            .replace("End Site\n", "End Site knee_tip\n")
            .trim_end()
            .to_owned();
        let scene = parse(&relaxed, "t").expect("relaxed");
        assert_eq!(scene.rig.names(), ["hips", "knee", "knee_end"]);
        assert_eq!(scene.clips[0].frame_rate(), 2.0);
        assert!(scene.warnings.is_empty());
    }

    #[test]
    fn a_deep_chain_is_refused_at_once() {
        let depth = 200_000;
        let mut text = String::from("HIERARCHY\n");
        for i in 0..depth {
            text.push_str(if i == 0 { "ROOT" } else { "JOINT" });
            text.push_str(&format!(" j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n"));
        }
        text.push_str(&"}\n".repeat(depth));
        text.push_str("MOTION\nFrames: 1\nFrame Time: 1\n0\n");
        let start = std::time::Instant::now();
        let err = parse(&text, "deep").expect_err("too deep").to_string();
        assert!(err.contains("at most 10000"), "{err}");
        assert!(start.elapsed().as_secs_f32() < 5.0, "{:?}", start.elapsed());
        // At the cap's edge the file is read.
        let mut text = String::from("HIERARCHY\n");
        let depth = MAX_JOINTS - 1;
        for i in 0..depth {
            text.push_str(if i == 0 { "ROOT" } else { "JOINT" });
            text.push_str(&format!(" j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n"));
        }
        text.push_str(&"}\n".repeat(depth));
        text.push_str(&format!(
            "MOTION\nFrames: 1\nFrame Time: 1\n{}\n",
            "0 ".repeat(depth)
        ));
        let scene = parse(&text, "edge").expect("within the cap");
        assert_eq!(scene.rig.len(), depth);
    }

    #[test]
    fn errors_have_lines() {
        let bad = SMALL.replace("CHANNELS 2 Yrotation", "CHANNELS 2 Wrotation");
        assert!(
            matches!(parse(&bad, "t"), Err(ModelError::Bvh { line: 9, .. })),
            "bad channel"
        );
        let short = SMALL.replace("1 1 0 0 0 0 0 90\n", "1 1 0\n");
        assert!(
            matches!(parse(&short, "t"), Err(ModelError::Bvh { .. })),
            "too few values"
        );
        let long = SMALL.replace("0 0 90\n", "0 0 90 7\n");
        assert!(
            matches!(parse(&long, "t"), Err(ModelError::Bvh { line: 20, .. })),
            "extra value"
        );
        let unclosed = SMALL.replace("MOTION", "}\n}\nMOTION");
        assert!(
            matches!(parse(&unclosed, "t"), Err(ModelError::Bvh { line: 16, .. })),
            "unmatched brace"
        );
        assert!(
            matches!(parse("", "t"), Err(ModelError::Bvh { line: 1, .. })),
            "empty"
        );
    }
}
