//! glTF 2.0 import (`.glb`, `.gltf` with external or embedded buffers).
//!
//! - **Rig**: the first skin's joints are the controllers, with parents
//!   from the node tree and rest = node local TRS. Non-joint nodes that sit
//!   between two joints become controllers too (dropping them would break
//!   forward kinematics). Nodes above the joints (e.g. CesiumMan's Z-up to
//!   Y-up node) are folded into [`Rig::root_parent`] with their static
//!   transforms; when the skin has several root joints, the nodes up to
//!   their lowest common ancestor become controllers so that one parent
//!   matrix serves them all. Unnamed nodes are called `node<index>`, and a
//!   repeated name gets `#<index>` appended, since rig names are unique.
//! - **Clips**: one per animation. Key times (seconds) become frames at
//!   [`ImportOptions::frame_rate`], or at the rate an animation's extras
//!   give as `croquis_frame_rate` (what Croquis writes, so that a BVH clip
//!   at 120 fps comes back with its own frames), snapped to whole frames
//!   within 1e-4;
//!   keys are converted, not resampled:
//!   LINEAR → linear Hermite keys / slerp keys, STEP → a held key just
//!   before each next key, CUBICSPLINE → Hermite keys with the file's
//!   tangents (translation, scale); cubic rotations are sampled at each
//!   frame and slerped, since the quaternion track is slerp-only. Channels
//!   on nodes that are not controllers (above the root) and morph-weight
//!   channels are ignored.
//! - **Checks before reading**: every accessor an animation reads is
//!   checked against its buffer view and buffer (bounds, element type), so
//!   that a malformed file is a typed error, never a reader panic. Sparse
//!   animation accessors are refused (none of the exporters we know write
//!   them; densify the file first).
//! - **Source**: the document and its buffers are kept ([`GltfSource`]) so
//!   that `crate::export` writes an edited clip back into the same file.

use crate::import::{uri, ImportOptions, ImportedScene, Source};
use crate::model::clip::{Clip, RotationKey, RotationTrack};
use crate::model::curve::{Curve, Key};
use crate::model::error::{ModelError, UriRefusal};
use crate::model::rig::{ControllerSpec, Rig};
use crate::model::transform::Transform;
use glam::{Mat4, Quat, Vec3};
use gltf::animation::util::ReadOutputs;
use gltf::animation::Interpolation;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// A glTF document as read, with its buffers and how its nodes map to the
/// rig: what the glTF exporter writes an edited clip back into.
#[derive(Clone, Debug)]
pub struct GltfSource {
    /// The document (unknown extensions and extras included).
    pub(crate) root: gltf::json::Root,
    /// Each buffer's bytes, by buffer index.
    pub(crate) buffers: Vec<Vec<u8>>,
    /// Folder of the file, for images referred to by relative URI.
    pub(crate) folder: Option<PathBuf>,
    /// The file, for messages.
    pub(crate) path: PathBuf,
    /// Node index of each controller.
    pub(crate) nodes: Vec<usize>,
    /// The rig's controller names at import, to recognise its rig.
    pub(crate) names: Vec<String>,
    /// Per animation: nodes above the skeleton that it moves.
    pub(crate) moving_ancestors: Vec<Vec<usize>>,
}

impl GltfSource {
    /// The file the document was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Node index of each controller, by controller index.
    pub fn controller_nodes(&self) -> &[usize] {
        &self.nodes
    }

    /// See [`ImportedScene::check_editable`].
    pub(crate) fn check_editable(&self, animation: usize) -> Result<(), ModelError> {
        match self.moving_ancestors.get(animation).and_then(|m| m.first()) {
            Some(&node) => Err(ModelError::GltfContent {
                path: self.path.clone(),
                message: format!(
                    "animation {animation} moves node {node}, which is above the skeleton and not a joint: the rig holds it still, so an edit of this animation would be wrong (make the node a joint, or remove its channels)"
                ),
            }),
            None => Ok(()),
        }
    }
}

/// Loads a glTF file; external buffers are read relative to its folder.
pub fn load(path: &Path, options: &ImportOptions) -> Result<ImportedScene, ModelError> {
    let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes, path.parent(), path, options)
}

/// Loads a glTF from memory (`.glb`, or `.gltf` with data-URI buffers).
pub fn from_slice(bytes: &[u8], options: &ImportOptions) -> Result<ImportedScene, ModelError> {
    decode(bytes, None, Path::new("<memory>"), options)
}

fn decode(
    bytes: &[u8],
    base: Option<&Path>,
    path: &Path,
    options: &ImportOptions,
) -> Result<ImportedScene, ModelError> {
    let gltf_err = |source| ModelError::Gltf {
        path: path.to_path_buf(),
        source,
    };
    let content = |message: String| ModelError::GltfContent {
        path: path.to_path_buf(),
        message,
    };
    check_glb_header(bytes).map_err(content)?;
    check_numbers(json_text(bytes)).map_err(content)?;
    // Read unvalidated, check what the crate's validation indexes without
    // a bound check, then validate.
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(gltf_err)?;
    let root = document.into_json();
    check_position_accessors(&root).map_err(content)?;
    check_animation_json(&root).map_err(content)?;
    let document = gltf::Document::from_json(root).map_err(gltf_err)?;
    check_uris(&document, base, path)?;
    // Images are not needed: load buffers only.
    let buffers = gltf::import_buffers(&document, base, blob).map_err(gltf_err)?;
    let cx = Context {
        path: path.to_path_buf(),
    };
    let (rig, map) = cx.rig(&document)?;
    let mut clips = Vec::new();
    let mut moving_ancestors = Vec::new();
    for anim in document.animations() {
        cx.check_animation(&anim, &buffers)?;
        clips.push(cx.clip(
            &anim,
            &buffers,
            &rig,
            &map.controller_of_node,
            frame_rate(&anim).unwrap_or(options.frame_rate),
        )?);
        let mut moving: Vec<usize> = anim
            .channels()
            .map(|c| c.target().node().index())
            .filter(|&n| map.above.get(n).copied().unwrap_or(false))
            .collect();
        moving.dedup();
        moving_ancestors.push(moving);
    }
    let mut warnings = Vec::new();
    if clips.is_empty() {
        clips.push(rest_clip(&rig, options.frame_rate)?);
        moving_ancestors.push(Vec::new());
        warnings.push(format!(
            "no animation: rest pose (frame 0 of a clip named `{REST_CLIP}`; edits write it as a new animation)"
        ));
    }
    let mut nodes = vec![0; rig.len()];
    for (node, c) in map.controller_of_node.iter().enumerate() {
        if let Some(c) = *c {
            nodes[c] = node;
        }
    }
    let source = GltfSource {
        root: document.into_json(),
        buffers: buffers.into_iter().map(|d| d.0).collect(),
        folder: base.map(Path::to_path_buf),
        path: path.to_path_buf(),
        nodes,
        names: rig.names().to_vec(),
        moving_ancestors,
    };
    Ok(ImportedScene {
        rig,
        clips,
        source: Source::Gltf(Box::new(source)),
        warnings,
    })
}

/// The name of the clip a glTF without animations is read with.
pub const REST_CLIP: &str = "rest";

/// A character with no animation is a character at rest (report §2: how
/// posing starts): one frame, 0, keyed at each root's rest rotation, so
/// that every tool has a frame to pose and the written file gains an
/// animation.
fn rest_clip(rig: &Rig, frame_rate: f32) -> Result<Clip, ModelError> {
    let mut clip = Clip::new(REST_CLIP, frame_rate, rig.len())?;
    for root in rig.roots() {
        let value = rig.rest(root).rotation;
        clip.track_mut(root).rotation =
            Some(RotationTrack::new(vec![RotationKey { frame: 0.0, value }])?);
    }
    Ok(clip)
}

/// Every buffer and image URI names a file inside `folder`'s tree
/// ([`uri::contained_file`]), and every buffer file is there; a glTF read
/// from memory (no folder) may only hold `data:` buffers.
fn check_uris(
    document: &gltf::Document,
    folder: Option<&Path>,
    path: &Path,
) -> Result<(), ModelError> {
    let buffers = document.buffers().filter_map(|b| match b.source() {
        gltf::buffer::Source::Uri(uri) => Some((format!("buffer {}", b.index()), uri, true)),
        gltf::buffer::Source::Bin => None,
    });
    let images = document.images().filter_map(|i| match i.source() {
        gltf::image::Source::Uri { uri, .. } => Some((format!("image {}", i.index()), uri, false)),
        gltf::image::Source::View { .. } => None,
    });
    for (what, uri, needed) in buffers.chain(images) {
        if uri::is_data(uri) {
            continue;
        }
        let refused = |why| ModelError::OutsideFolder {
            path: path.to_path_buf(),
            what: what.clone(),
            uri: uri.to_owned(),
            why,
        };
        let file = match folder {
            Some(folder) => uri::contained_file(folder, uri).map_err(refused)?,
            None if needed => return Err(refused(UriRefusal::NoFolder)),
            None => continue,
        };
        if needed && !file.is_file() {
            return Err(ModelError::GltfContent {
                path: path.to_path_buf(),
                message: format!("{what} is the file `{uri}`, which is missing next to it"),
            });
        }
    }
    Ok(())
}

/// A GLB header the `gltf` crate can split without overflowing: a length
/// that holds the header and a chunk header and fits the bytes.
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let (Some(length), Some(json)) = (word(8), word(12)) else {
        return Err("the GLB header is cut short".into());
    };
    if length < 20 || length > bytes.len() || json > length - 20 {
        return Err(format!(
            "the GLB header gives {length} bytes (JSON chunk {json}) for a {}-byte file",
            bytes.len()
        ));
    }
    Ok(())
}

/// The JSON of a `.gltf`, or the JSON chunk of a checked `.glb`.
fn json_text(bytes: &[u8]) -> &[u8] {
    if !bytes.starts_with(b"glTF") {
        return bytes;
    }
    let len = bytes
        .get(12..16)
        .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    bytes.get(20..20 + len).unwrap_or_default()
}

/// Every number fits an f32: the crate reads 1e39 as infinity, which
/// would be written back as `null`.
fn check_numbers(json: &[u8]) -> Result<(), String> {
    fn walk(v: &serde_json::Value, depth: usize) -> Result<(), String> {
        match v {
            serde_json::Value::Number(n) => match n.as_f64() {
                Some(x) if x.abs() > f64::from(f32::MAX) => {
                    Err(format!("the number {n} is past the f32 range glTF uses"))
                }
                _ => Ok(()),
            },
            serde_json::Value::Array(a) if depth < 128 => {
                a.iter().try_for_each(|x| walk(x, depth + 1))
            }
            serde_json::Value::Object(o) if depth < 128 => {
                o.values().try_for_each(|x| walk(x, depth + 1))
            }
            _ => Ok(()),
        }
    }
    match serde_json::from_slice::<serde_json::Value>(json) {
        Ok(v) => walk(&v, 0),
        // Malformed JSON is the crate's to report.
        Err(_) => Ok(()),
    }
}

/// Every mesh primitive's `POSITION` accessor exists (the crate's
/// validation reads it without a bound check).
fn check_position_accessors(root: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::mesh::Semantic;
    use gltf::json::validation::Checked;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(a) = primitive
                .attributes
                .get(&Checked::Valid(Semantic::Positions))
            {
                if a.value() >= root.accessors.len() {
                    return Err(format!(
                        "mesh {m}, primitive {p}: POSITION accessor {} does not exist",
                        a.value()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Every index and enum an animation's channels and samplers hold is
/// valid (the crate's accessors unwrap them).
fn check_animation_json(root: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::validation::Checked;
    let accessor_ok = |i: usize| {
        root.accessors.get(i).is_some_and(|a| {
            matches!(a.component_type, Checked::Valid(_)) && matches!(a.type_, Checked::Valid(_))
        })
    };
    for (a, anim) in root.animations.iter().enumerate() {
        for (k, s) in anim.samplers.iter().enumerate() {
            let valid = matches!(s.interpolation, Checked::Valid(_))
                && accessor_ok(s.input.value())
                && accessor_ok(s.output.value());
            if !valid {
                return Err(format!(
                    "animation {a}, sampler {k}: an accessor or the interpolation is invalid"
                ));
            }
        }
        for (k, c) in anim.channels.iter().enumerate() {
            let valid = c.sampler.value() < anim.samplers.len()
                && c.target.node.value() < root.nodes.len()
                && matches!(c.target.path, Checked::Valid(_));
            if !valid {
                return Err(format!(
                    "animation {a}, channel {k}: its sampler, node or path is invalid"
                ));
            }
        }
    }
    Ok(())
}

/// How the document's nodes map to the rig.
struct NodeMap {
    /// Controller index of each node in the rig.
    controller_of_node: Vec<Option<usize>>,
    /// Whether each node is above the rig (an ancestor that is not in it).
    above: Vec<bool>,
}

/// What an accessor read by an animation channel must hold.
#[derive(Clone, Copy)]
enum Expect {
    Times,
    Vec3,
    Rotation,
    Weights,
}

impl Expect {
    fn allows(self, acc: &gltf::Accessor<'_>) -> bool {
        use gltf::accessor::{DataType as D, Dimensions as N};
        let (n, d) = (acc.dimensions(), acc.data_type());
        match self {
            Self::Times => n == N::Scalar && d == D::F32,
            Self::Vec3 => n == N::Vec3 && d == D::F32,
            Self::Rotation => {
                n == N::Vec4
                    && (d == D::F32
                        || (acc.normalized() && matches!(d, D::I8 | D::U8 | D::I16 | D::U16)))
            }
            Self::Weights => n == N::Scalar && d != D::U32,
        }
    }
}

struct Context {
    path: PathBuf,
}

fn node_matrix(node: &gltf::Node<'_>) -> Mat4 {
    Mat4::from_cols_array_2d(&node.transform().matrix())
}

impl Context {
    fn err(&self, message: impl Into<String>) -> ModelError {
        ModelError::GltfContent {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// The rig and, per node index, its controller index.
    fn rig(&self, doc: &gltf::Document) -> Result<(Rig, NodeMap), ModelError> {
        let nodes: Vec<gltf::Node<'_>> = doc.nodes().collect();
        let n = nodes.len();
        let mut parent: Vec<Option<usize>> = vec![None; n];
        for node in &nodes {
            for child in node.children() {
                parent[child.index()] = Some(node.index());
            }
        }
        // Ancestors nearest first; bounded so a malformed cyclic node graph
        // cannot loop forever.
        let ancestors = |i: usize| -> Vec<usize> {
            std::iter::successors(parent[i], |&p| parent[p])
                .take(n)
                .collect()
        };
        let skin = doc.skins().next().ok_or_else(|| self.err("no skin"))?;
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        if joints.is_empty() {
            return Err(self.err("the first skin has no joints"));
        }
        let mut in_rig = vec![false; n];
        for &j in &joints {
            in_rig[j] = true;
        }
        // Nodes between two joints.
        for &j in &joints {
            let up = ancestors(j);
            if let Some(k) = up.iter().position(|&a| joints.contains(&a)) {
                for &a in &up[..k] {
                    in_rig[a] = true;
                }
            }
        }
        let roots = |in_rig: &[bool]| -> Vec<usize> {
            (0..n)
                .filter(|&i| in_rig[i] && !ancestors(i).iter().any(|&a| in_rig[a]))
                .collect()
        };
        let rs = roots(&in_rig);
        // The roots' lowest common ancestor (top-down common prefix).
        let chains: Vec<Vec<usize>> = rs
            .iter()
            .map(|&r| {
                let mut c = ancestors(r);
                c.reverse();
                c
            })
            .collect();
        let mut common = chains.first().cloned().unwrap_or_default();
        for c in &chains[1.min(chains.len())..] {
            let k = common.iter().zip(c).take_while(|(a, b)| a == b).count();
            common.truncate(k);
        }
        let lca = common.last().copied();
        if rs.len() > 1 {
            for c in &chains {
                for &a in &c[common.len()..] {
                    in_rig[a] = true;
                }
            }
        }
        let mut root_parent = Mat4::IDENTITY;
        if let Some(top) = lca {
            root_parent = node_matrix(&nodes[top]);
            for a in ancestors(top) {
                root_parent = node_matrix(&nodes[a]) * root_parent;
            }
        }

        // Controllers in node order; parents by position in that list.
        let members: Vec<usize> = (0..n).filter(|&i| in_rig[i]).collect();
        let mut position = vec![None; n];
        for (k, &i) in members.iter().enumerate() {
            position[i] = Some(k);
        }
        let mut taken = HashSet::new();
        let mut specs = Vec::with_capacity(members.len());
        for &i in &members {
            let node = &nodes[i];
            let base = node
                .name()
                .map_or_else(|| format!("node{i}"), str::to_owned);
            let name = if taken.contains(&base) {
                format!("{base}#{i}")
            } else {
                base
            };
            taken.insert(name.clone());
            let (t, r, s) = node.transform().decomposed();
            let rest = Transform {
                translation: Vec3::from(t),
                rotation: Quat::from_array(r),
                scale: Vec3::from(s),
            };
            let p = parent[i].and_then(|p| position[p]);
            specs.push(ControllerSpec::bone(name, p, rest));
        }
        let (mut rig, new_index) = Rig::build(specs, BTreeMap::new())?;
        rig.set_root_parent(root_parent);
        let controller_of_node = (0..n).map(|i| position[i].map(|k| new_index[k])).collect();
        let mut above = vec![false; n];
        for &m in &members {
            for a in ancestors(m) {
                above[a] = !in_rig[a];
            }
        }
        let map = NodeMap {
            controller_of_node,
            above,
        };
        Ok((rig, map))
    }

    /// Checks every accessor `anim` reads, so that the readers never index
    /// out of a buffer.
    fn check_animation(
        &self,
        anim: &gltf::Animation<'_>,
        buffers: &[gltf::buffer::Data],
    ) -> Result<(), ModelError> {
        use gltf::animation::Property as P;
        for channel in anim.channels() {
            let sampler = channel.sampler();
            let output = match channel.target().property() {
                P::Translation | P::Scale => Expect::Vec3,
                P::Rotation => Expect::Rotation,
                P::MorphTargetWeights => Expect::Weights,
            };
            let what = format!("animation {}, channel {}", anim.index(), channel.index());
            self.check_accessor(&sampler.input(), buffers, &what, Expect::Times)?;
            self.check_accessor(&sampler.output(), buffers, &what, output)?;
        }
        Ok(())
    }

    fn check_accessor(
        &self,
        acc: &gltf::Accessor<'_>,
        buffers: &[gltf::buffer::Data],
        what: &str,
        expect: Expect,
    ) -> Result<(), ModelError> {
        let i = acc.index();
        let fail = |why: &str| Err(self.err(format!("{what}: accessor {i} {why}")));
        if acc.sparse().is_some() {
            return fail("is sparse; sparse animation accessors are not supported (write the file with dense accessors)");
        }
        if !expect.allows(acc) {
            return fail(&format!(
                "holds {:?} {:?}, which this channel cannot read",
                acc.dimensions(),
                acc.data_type()
            ));
        }
        let Some(view) = acc.view() else {
            return fail("has no buffer view");
        };
        let buffer_len = buffers.get(view.buffer().index()).map_or(0, |d| d.0.len());
        let view_end = view.offset().checked_add(view.length());
        if view_end.is_none_or(|end| end > buffer_len) {
            return fail(&format!(
                "reads buffer view {}, which runs past its buffer ({buffer_len} bytes)",
                view.index()
            ));
        }
        let size = acc.size();
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return fail(&format!(
                "has a byte stride {stride} under its element size {size}"
            ));
        }
        let end = match acc.count() {
            0 => return fail("has no elements"),
            count => (count - 1)
                .checked_mul(stride)
                .and_then(|b| b.checked_add(acc.offset()))
                .and_then(|b| b.checked_add(size)),
        };
        if end.is_none_or(|end| end > view.length()) {
            return fail(&format!(
                "of {} elements runs past buffer view {} ({} bytes)",
                acc.count(),
                view.index(),
                view.length()
            ));
        }
        Ok(())
    }

    fn clip(
        &self,
        anim: &gltf::Animation<'_>,
        buffers: &[gltf::buffer::Data],
        rig: &Rig,
        controller_of_node: &[Option<usize>],
        fps: f32,
    ) -> Result<Clip, ModelError> {
        let name = anim
            .name()
            .map_or_else(|| format!("animation{}", anim.index()), str::to_owned);
        let mut clip = Clip::new(name.clone(), fps, rig.len())?;
        for channel in anim.channels() {
            let node = channel.target().node();
            let Some(Some(c)) = controller_of_node.get(node.index()).copied() else {
                continue;
            };
            let where_ = || format!("animation `{name}`, channel {}", channel.index());
            let reader = channel.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
            let frames: Vec<f32> = reader
                .read_inputs()
                .ok_or_else(|| self.err(format!("{}: no key times", where_())))?
                .map(|t| snap(t * fps))
                .collect();
            let interp = channel.sampler().interpolation();
            let context = |e: ModelError| self.err(format!("{}: {e}", where_()));
            match reader.read_outputs() {
                Some(ReadOutputs::Translations(it)) => {
                    let v: Vec<[f32; 3]> = it.collect();
                    clip.track_mut(c).translation =
                        vector_curves(&frames, &v, interp, fps).map_err(context)?;
                }
                Some(ReadOutputs::Scales(it)) => {
                    let v: Vec<[f32; 3]> = it.collect();
                    clip.track_mut(c).scale =
                        vector_curves(&frames, &v, interp, fps).map_err(context)?;
                }
                Some(ReadOutputs::Rotations(it)) => {
                    let v: Vec<[f32; 4]> = it.into_f32().collect();
                    clip.track_mut(c).rotation =
                        Some(rotation_track(&frames, &v, interp, fps).map_err(context)?);
                }
                Some(ReadOutputs::MorphTargetWeights(_)) => {}
                None => return Err(self.err(format!("{}: no output values", where_()))),
            }
        }
        Ok(clip)
    }
}

/// The extras key holding the frame rate an animation was written at.
pub const FRAME_RATE_KEY: &str = "croquis_frame_rate";

/// The `croquis_frame_rate` of an animation's extras, if positive.
fn frame_rate(anim: &gltf::Animation<'_>) -> Option<f32> {
    let extras = anim.extras().as_ref()?;
    let value: serde_json::Value = serde_json::from_str(extras.get()).ok()?;
    let rate = value.get(FRAME_RATE_KEY)?.as_f64()? as f32;
    (rate.is_finite() && rate > 0.0).then_some(rate)
}

/// Key times in seconds × fps land a hair off whole frames in f32
/// (0.041667 s × 24 = 0.9999989); snap those within 1e-4 of an integer
/// (less than the STEP hold offset, so a held key never lands on the next).
fn snap(frame: f32) -> f32 {
    let r = frame.round();
    if (frame - r).abs() < 1e-4 {
        r
    } else {
        frame
    }
}

/// Offset before the next key at which a STEP key is held.
fn step_hold(f0: f32, f1: f32) -> f32 {
    f1 - (1e-3f32).min(0.5 * (f1 - f0))
}

fn count_error(frames: usize, values: usize, interp: Interpolation) -> ModelError {
    ModelError::InvalidKeys {
        reason: format!("{frames} key times but {values} values for {interp:?} interpolation"),
    }
}

fn vector_curves(
    frames: &[f32],
    values: &[[f32; 3]],
    interp: Interpolation,
    fps: f32,
) -> Result<[Option<Curve>; 3], ModelError> {
    let n = frames.len();
    let expected = if interp == Interpolation::CubicSpline {
        3 * n
    } else {
        n
    };
    if values.len() != expected || n == 0 {
        return Err(count_error(n, values.len(), interp));
    }
    let axis = |a: usize| -> Result<Option<Curve>, ModelError> {
        let curve = match interp {
            Interpolation::Linear => {
                let pts: Vec<(f32, f32)> =
                    frames.iter().zip(values).map(|(&f, v)| (f, v[a])).collect();
                Curve::linear(&pts)?
            }
            Interpolation::Step => {
                let mut keys = Vec::with_capacity(2 * n);
                for k in 0..n {
                    keys.push(Key::flat(frames[k], values[k][a]));
                    if k + 1 < n {
                        keys.push(Key::flat(step_hold(frames[k], frames[k + 1]), values[k][a]));
                    }
                }
                Curve::new(keys)?
            }
            Interpolation::CubicSpline => {
                // Triplets (in-tangent, value, out-tangent), tangents per second.
                let keys = (0..n)
                    .map(|k| Key {
                        frame: frames[k],
                        value: values[3 * k + 1][a],
                        in_tangent: values[3 * k][a] / fps,
                        out_tangent: values[3 * k + 2][a] / fps,
                    })
                    .collect();
                Curve::new(keys)?
            }
        };
        Ok(Some(curve))
    };
    Ok([axis(0)?, axis(1)?, axis(2)?])
}

fn rotation_track(
    frames: &[f32],
    values: &[[f32; 4]],
    interp: Interpolation,
    fps: f32,
) -> Result<RotationTrack, ModelError> {
    let n = frames.len();
    let expected = if interp == Interpolation::CubicSpline {
        3 * n
    } else {
        n
    };
    if values.len() != expected || n == 0 {
        return Err(count_error(n, values.len(), interp));
    }
    let q = |v: &[f32; 4]| Quat::from_array(*v);
    let key = |frame, value| RotationKey { frame, value };
    let keys = match interp {
        Interpolation::Linear => frames
            .iter()
            .zip(values)
            .map(|(&f, v)| key(f, q(v)))
            .collect(),
        Interpolation::Step => {
            let mut keys = Vec::with_capacity(2 * n);
            for k in 0..n {
                keys.push(key(frames[k], q(&values[k])));
                if k + 1 < n {
                    keys.push(key(step_hold(frames[k], frames[k + 1]), q(&values[k])));
                }
            }
            keys
        }
        Interpolation::CubicSpline => {
            let mut keys = Vec::new();
            for k in 0..n {
                keys.push(key(frames[k], q(&values[3 * k + 1])));
                if k + 1 < n {
                    let (f0, f1) = (frames[k], frames[k + 1]);
                    let span = f1 - f0;
                    // At least one sample per frame inside the span.
                    let steps = span.ceil().clamp(1.0, 10_000.0) as usize;
                    for j in 1..steps {
                        let s = j as f32 / steps as f32;
                        // glTF tangents are per second; on a unit parameter
                        // they scale by the span's duration.
                        let td = span / fps;
                        let comp = |c: usize| {
                            let a = Key {
                                frame: 0.0,
                                value: values[3 * k + 1][c],
                                in_tangent: 0.0,
                                out_tangent: td * values[3 * k + 2][c],
                            };
                            let b = Key {
                                frame: 1.0,
                                value: values[3 * k + 4][c],
                                in_tangent: td * values[3 * k + 3][c],
                                out_tangent: 0.0,
                            };
                            crate::model::curve::hermite(&a, &b, s)
                        };
                        let v = Quat::from_xyzw(comp(0), comp(1), comp(2), comp(3));
                        keys.push(key(f0 + s * span, v));
                    }
                }
            }
            keys
        }
    };
    RotationTrack::new(keys)
}
