//! glTF 2.0 export, built on the `gltf-json` types.
//!
//! - **The source survives.** The document read at import is written back
//!   whole: nodes (so controllers folded into [`Rig::root_parent`] and
//!   non-joint ancestors keep their own nodes), meshes, skins, materials,
//!   textures, cameras, extras, extensions and every other animation. No
//!   object is renumbered, so extensions that refer to objects by index
//!   stay right. All source buffers become the one output buffer, each at
//!   a 16-byte aligned offset with its bytes unchanged; buffer views are
//!   moved with them. Images a `.gltf` referred to by relative URI are
//!   embedded (their bytes unchanged), so the output does not depend on
//!   the folder it is written to.
//! - **One change to the node tree**: a skinned mesh node that has a parent
//!   and no children moves to its scene's roots. The spec says parent
//!   transforms do not affect a skinned mesh, so it renders the same, and
//!   the Khronos validator stops warning about it
//!   (`NODE_SKINNED_MESH_NON_ROOT`, as it does for CesiumMan). And a
//!   node given as a `matrix` that the edit animates is written as the
//!   translation, rotation and scale that matrix decomposes into (glTF
//!   forbids animating a matrix node; RiggedSimple has one).
//! - **The edited animation** replaces its source animation under the same
//!   name (its old accessors stay, unused) or is added as a new one. The
//!   source animation's channels on nodes outside the rig (props, morph
//!   weights) are carried over as they were. A scene not read from glTF
//!   gets a document built from its rig: one node per controller, a skin
//!   of them all, a parent node holding [`Rig::root_parent`].
//! - **Keys.** Times are `frame / fps` seconds. Translation and scale are
//!   `CUBICSPLINE` samplers of the Hermite keys: glTF tangents are in value
//!   per second and its span formula multiplies them by the span's length
//!   in seconds, Croquis tangents are in value per frame multiplied by the
//!   span in frames, so glTF tangent = Croquis tangent × fps, exactly. The
//!   three axes of a sampler share key times: where the axis curves have
//!   different keys, each curve gets the others' frames as keys with its
//!   own value and slope there (splitting a cubic is exact). Rotations are
//!   `LINEAR` quaternion samplers: Croquis rotation tracks are slerp keys,
//!   which is what glTF `LINEAR` means for rotations.

use crate::export::{AnimationSlot, Encoded, ExportError, ExportOptions, Format};
use crate::import::gltf::{GltfSource, FRAME_RATE_KEY};
use crate::import::uri;
use crate::import::{ImportedScene, Source};
use crate::model::clip::Clip;
use crate::model::curve::Curve;
use crate::model::rig::Rig;
use glam::{Mat4, Vec3};
use gltf::json;
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::animation::{Interpolation, Property};
use json::validation::{Checked, USize64};
use json::Index;
use std::borrow::Cow;
use std::collections::HashSet;

/// Byte alignment of each source buffer in the merged buffer.
const BUFFER_ALIGN: usize = 16;

/// Encodes `clip` into the scene's glTF document (or one built from its
/// rig).
pub(crate) fn encode(
    scene: &ImportedScene,
    clip: &Clip,
    options: &ExportOptions,
    buffer_name: &str,
    notes: Vec<String>,
) -> Result<Encoded, ExportError> {
    let rig = &scene.rig;
    let generated;
    let source: &GltfSource = match &scene.source {
        Source::Gltf(g) => {
            if g.names != rig.names() {
                return Err(ExportError::RigMismatch(format!(
                    "{} was read with {} controllers named differently",
                    g.path.display(),
                    g.names.len()
                )));
            }
            g
        }
        Source::Bvh(_) | Source::Generated => {
            generated = from_rig(rig)?;
            &generated
        }
    };
    let mut root = source.root.clone();
    if let Some(i) = root.scenes.iter().position(|s| s.nodes.is_empty()) {
        // gltf-json writes an empty `nodes` list as no list, and then
        // cannot read it back.
        return Err(ExportError::Unsupported(format!(
            "scene {i} has no nodes, which the glTF writer cannot round-trip"
        )));
    }
    reroot_skinned_meshes(&mut root);
    let mut bin = merged_buffer(&mut root, source)?;
    embed_images(&mut root, &mut bin, source)?;
    let animation = animation(&mut root, &mut bin, source, rig, clip, options)?;
    match (&options.slot, root.animations.get_mut(options.source_clip)) {
        (AnimationSlot::Replace, Some(slot)) => {
            let name = slot.name.clone();
            let extras = with_frame_rate(slot.extras.as_deref(), clip.frame_rate())?;
            *slot = json::Animation {
                name,
                extras,
                ..animation
            };
        }
        (AnimationSlot::Replace, None) => root.animations.push(animation),
        (AnimationSlot::New(name), _) => {
            if root
                .animations
                .iter()
                .any(|a| a.name.as_deref() == Some(name.as_str()))
            {
                return Err(ExportError::Unsupported(format!(
                    "the document has an animation named `{name}` already"
                )));
            }
            root.animations.push(json::Animation {
                name: Some(name.clone()),
                ..animation
            });
        }
    }
    pad_to(&mut bin, 4);
    let binary = options.format == Format::Glb;
    root.buffers = vec![json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: (!binary).then(|| uri_escape(buffer_name)),
        extensions: None,
        extras: Default::default(),
    }];
    let text = json::serialize::to_vec(&root)
        .map_err(|e| ExportError::Unsupported(format!("glTF JSON: {e}")))?;
    if !binary {
        return Ok(Encoded {
            main: text,
            companion: Some((buffer_name.to_owned(), bin)),
            notes,
        });
    }
    let total = 12 + 8 + text.len().next_multiple_of(4) + 8 + bin.len();
    let length = u32::try_from(total).map_err(|_| {
        ExportError::Unsupported(format!("{total} bytes is past the 4 GiB of a .glb"))
    })?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length,
        },
        json: Cow::Owned(text),
        bin: Some(Cow::Owned(bin)),
    };
    let main = glb
        .to_vec()
        .map_err(|e| ExportError::Unsupported(format!("GLB: {e}")))?;
    Ok(Encoded {
        main,
        companion: None,
        notes,
    })
}

/// Moves childless skinned mesh nodes from their parent to the roots of
/// the scenes that hold that parent (see the module docs).
fn reroot_skinned_meshes(root: &mut json::Root) {
    let n = root.nodes.len();
    let mut parent = vec![None; n];
    for (p, node) in root.nodes.iter().enumerate() {
        for c in node.children.iter().flatten() {
            if let Some(slot) = parent.get_mut(c.value()) {
                *slot = Some(p);
            }
        }
    }
    for i in 0..n {
        let node = &root.nodes[i];
        let childless = node.children.as_ref().is_none_or(Vec::is_empty);
        let (Some(p), true) = (
            parent[i],
            node.skin.is_some() && node.mesh.is_some() && childless,
        ) else {
            continue;
        };
        // The top of the parent's branch; bounded against cyclic files.
        let top = std::iter::successors(Some(p), |&a| parent[a])
            .take(n)
            .last()
            .unwrap_or(p);
        if let Some(children) = root.nodes[p].children.as_mut() {
            children.retain(|c| c.value() != i);
            if children.is_empty() {
                root.nodes[p].children = None;
            }
        }
        for scene in &mut root.scenes {
            if scene.nodes.iter().any(|r| r.value() == top) {
                scene.nodes.push(Index::new(i as u32));
            }
        }
        parent[i] = None;
    }
}

fn pad_to(bin: &mut Vec<u8>, align: usize) {
    bin.resize(bin.len().next_multiple_of(align), 0);
}

/// Concatenates the source buffers into one and points every view at it.
/// A buffer no view refers to is left out: nothing in the document can
/// reach its bytes, which are not the output's to carry.
fn merged_buffer(root: &mut json::Root, source: &GltfSource) -> Result<Vec<u8>, ExportError> {
    let used: HashSet<usize> = root.buffer_views.iter().map(|v| v.buffer.value()).collect();
    let mut bin = Vec::new();
    let mut base = Vec::with_capacity(source.buffers.len());
    for (i, data) in source.buffers.iter().enumerate() {
        pad_to(&mut bin, BUFFER_ALIGN);
        base.push(bin.len() as u64);
        if !used.contains(&i) {
            continue;
        }
        // A buffer's data may run a few padding bytes past byteLength.
        let declared = root
            .buffers
            .get(i)
            .map_or(data.len(), |b| (b.byte_length.0 as usize).min(data.len()));
        bin.extend_from_slice(&data[..declared]);
    }
    for view in &mut root.buffer_views {
        let b = view.buffer.value();
        let offset = base.get(b).ok_or_else(|| {
            ExportError::Unsupported(format!(
                "a buffer view refers to buffer {b}, which is missing"
            ))
        })?;
        view.buffer = Index::new(0);
        view.byte_offset = Some(USize64(view.byte_offset.map_or(0, |o| o.0) + offset));
    }
    Ok(bin)
}

/// Moves images referred to by relative URI into the buffer.
fn embed_images(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    source: &GltfSource,
) -> Result<(), ExportError> {
    for i in 0..root.images.len() {
        let Some(uri) = root.images[i].uri.clone() else {
            continue;
        };
        if uri::is_data(&uri) {
            continue;
        }
        let Some(folder) = &source.folder else {
            return Err(ExportError::Unsupported(format!(
                "image `{uri}` is a file, and the document was not read from a folder"
            )));
        };
        let path = uri::contained_file(folder, &uri)
            .map_err(|why| ExportError::Unsupported(format!("image `{uri}` {why}")))?;
        let bytes = std::fs::read(&path).map_err(|source| ExportError::Io {
            path: path.clone(),
            source,
        })?;
        let mime = match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
        {
            Some(e) if e == "png" => "image/png",
            Some(e) if e == "jpg" || e == "jpeg" => "image/jpeg",
            _ => {
                return Err(ExportError::Unsupported(format!(
                    "image `{uri}`: only PNG and JPEG files can be embedded"
                )))
            }
        };
        let view = push_view(root, bin, &bytes);
        let image = &mut root.images[i];
        image.uri = None;
        image.buffer_view = Some(view);
        image.mime_type = Some(json::image::MimeType(mime.into()));
    }
    Ok(())
}

fn push_view(root: &mut json::Root, bin: &mut Vec<u8>, bytes: &[u8]) -> Index<json::buffer::View> {
    pad_to(bin, 4);
    let offset = bin.len();
    bin.extend_from_slice(bytes);
    root.push(json::buffer::View {
        buffer: Index::new(0),
        byte_length: USize64::from(bytes.len()),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        name: None,
        target: None,
        extensions: None,
        extras: Default::default(),
    })
}

fn push_floats(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    values: &[f32],
    type_: Type,
    bounds: bool,
) -> Index<json::Accessor> {
    let width = match type_ {
        Type::Vec3 => 3,
        Type::Vec4 => 4,
        Type::Mat4 => 16,
        _ => 1,
    };
    let view = push_view(root, bin, bytemuck::cast_slice(values));
    let (min, max) = if bounds {
        let mut min = vec![f32::INFINITY; width];
        let mut max = vec![f32::NEG_INFINITY; width];
        for row in values.chunks(width) {
            for (k, &v) in row.iter().enumerate() {
                min[k] = min[k].min(v);
                max[k] = max[k].max(v);
            }
        }
        (Some(serde_json::json!(min)), Some(serde_json::json!(max)))
    } else {
        (None, None)
    };
    root.push(json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64::from(values.len() / width),
        component_type: Checked::Valid(GenericComponentType(ComponentType::F32)),
        extensions: None,
        extras: Default::default(),
        type_: Checked::Valid(type_),
        min,
        max,
        name: None,
        normalized: false,
        sparse: None,
    })
}

/// The edited animation's channels and samplers, their data appended to
/// `bin`.
fn animation(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    source: &GltfSource,
    rig: &Rig,
    clip: &Clip,
    options: &ExportOptions,
) -> Result<json::Animation, ExportError> {
    let fps = clip.frame_rate();
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let rig_nodes: std::collections::HashSet<usize> = source.nodes.iter().copied().collect();
    // The source animation's channels on nodes outside the rig.
    if let Some(old) = source.root.animations.get(options.source_clip) {
        for ch in &old.channels {
            if rig_nodes.contains(&ch.target.node.value()) {
                continue;
            }
            if let Some(s) = old.samplers.get(ch.sampler.value()) {
                channels.push(json::animation::Channel {
                    sampler: Index::new(samplers.len() as u32),
                    ..ch.clone()
                });
                samplers.push(s.clone());
            }
        }
    }
    for (c, track) in clip.tracks.iter().enumerate().take(rig.len()) {
        let node = source.nodes[c];
        let name = rig.name(c);
        let rest = rig.rest(c);
        if !track.is_empty() {
            if let Some(n) = root.nodes.get_mut(node).filter(|n| n.matrix.is_some()) {
                n.matrix = None;
                n.translation = Some(rest.translation.to_array());
                n.rotation = Some(json::scene::UnitQuaternion(
                    rest.rotation.normalize().to_array(),
                ));
                n.scale = Some(rest.scale.to_array());
            }
        }
        let mut add = |root: &mut json::Root,
                       bin: &mut Vec<u8>,
                       times: Vec<f32>,
                       values: Vec<f32>,
                       type_: Type,
                       interpolation: Interpolation,
                       path: Property| {
            let input = push_floats(root, bin, &times, Type::Scalar, true);
            let output = push_floats(root, bin, &values, type_, false);
            channels.push(json::animation::Channel {
                sampler: Index::new(samplers.len() as u32),
                target: json::animation::Target {
                    node: Index::new(node as u32),
                    path: Checked::Valid(path),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            });
            samplers.push(json::animation::Sampler {
                input,
                interpolation: Checked::Valid(interpolation),
                output,
                extensions: None,
                extras: Default::default(),
            });
        };
        for (curves, base, path) in [
            (&track.translation, rest.translation, Property::Translation),
            (&track.scale, rest.scale, Property::Scale),
        ] {
            if let Some((frames, values)) = cubic_keys(curves, base, fps) {
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(ExportError::Unsupported(format!(
                        "controller `{name}`: a tangent × {fps} fps is past f32 (glTF tangents are per second)"
                    )));
                }
                let times = seconds(&frames, fps, name)?;
                add(
                    root,
                    bin,
                    times,
                    values,
                    Type::Vec3,
                    Interpolation::CubicSpline,
                    path,
                );
            }
        }
        if let Some(r) = &track.rotation {
            let frames: Vec<f32> = r.keys().iter().map(|k| k.frame).collect();
            let times = seconds(&frames, fps, name)?;
            let values = r
                .keys()
                .iter()
                .flat_map(|k| k.value.normalize().to_array())
                .collect();
            add(
                root,
                bin,
                times,
                values,
                Type::Vec4,
                Interpolation::Linear,
                Property::Rotation,
            );
        }
    }
    if channels.is_empty() {
        return Err(ExportError::Unsupported(
            "the clip has no keys; glTF animations need at least one channel".into(),
        ));
    }
    Ok(json::Animation {
        extensions: None,
        extras: with_frame_rate(None, fps)?,
        channels,
        name: Some(clip.name.clone()),
        samplers,
    })
}

/// Animation extras with the clip's frame rate added (an extras value that
/// is not an object is kept as it is), so that the importer reads the
/// keys back on the frames they were made on.
fn with_frame_rate(
    extras: Option<&serde_json::value::RawValue>,
    fps: f32,
) -> Result<json::Extras, ExportError> {
    let mut value = match extras {
        Some(raw) => serde_json::from_str(raw.get()).unwrap_or(serde_json::Value::Null),
        None => serde_json::json!({}),
    };
    if let Some(object) = value.as_object_mut() {
        object.insert(FRAME_RATE_KEY.into(), serde_json::json!(fps));
    }
    let raw = serde_json::value::to_raw_value(&value)
        .map_err(|e| ExportError::Unsupported(format!("animation extras: {e}")))?;
    Ok(Some(raw))
}

/// Key times in seconds, strictly increasing as glTF requires.
fn seconds(frames: &[f32], fps: f32, controller: &str) -> Result<Vec<f32>, ExportError> {
    let times: Vec<f32> = frames.iter().map(|&f| f / fps).collect();
    if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(ExportError::KeyTimes {
            controller: controller.to_owned(),
            a: frames[k],
            b: frames[k + 1],
        });
    }
    Ok(times)
}

/// Shared key frames of three axis curves and their glTF `CUBICSPLINE`
/// triplets (in-tangent, value, out-tangent per key, tangents per second);
/// `None` when no axis is animated. An axis without a curve holds `base`.
fn cubic_keys(curves: &[Option<Curve>; 3], base: Vec3, fps: f32) -> Option<(Vec<f32>, Vec<f32>)> {
    let mut frames: Vec<f32> = curves
        .iter()
        .flatten()
        .flat_map(|c| c.keys().iter().map(|k| k.frame))
        .collect();
    if frames.is_empty() {
        return None;
    }
    frames.sort_by(f32::total_cmp);
    frames.dedup();
    let mut values = Vec::with_capacity(frames.len() * 9);
    for &f in &frames {
        let mut triplet = [[0.0f32; 3]; 3];
        for a in 0..3 {
            let (inn, v, out) = match &curves[a] {
                None => (0.0, base[a], 0.0),
                Some(c) => match c.keys().iter().find(|k| k.frame == f) {
                    Some(k) => (k.in_tangent, k.value, k.out_tangent),
                    None => (c.slope(f), c.eval(f), c.slope(f)),
                },
            };
            triplet[0][a] = inn * fps;
            triplet[1][a] = v;
            triplet[2][a] = out * fps;
        }
        values.extend(triplet.iter().flatten());
    }
    Some((frames, values))
}

/// A document for a rig not read from glTF: a node per controller (rest
/// TRS, names), a skin of them all with inverse bind matrices, and a
/// parent node for a non-identity root parent.
fn from_rig(rig: &Rig) -> Result<GltfSource, ExportError> {
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("Croquis {}", env!("CARGO_PKG_VERSION"))),
            version: "2.0".into(),
            copyright: None,
            extensions: None,
            extras: Default::default(),
            min_version: None,
        },
        ..Default::default()
    };
    let lift = rig.root_parent() != Mat4::IDENTITY;
    let first = usize::from(lift);
    let node_of = |c: usize| Index::new((c + first) as u32);
    if lift {
        let children = rig.roots().into_iter().map(node_of).collect();
        root.push(json::Node {
            matrix: Some(rig.root_parent().to_cols_array()),
            children: Some(children),
            name: Some("croquis_root_parent".into()),
            ..Default::default()
        });
    }
    for c in 0..rig.len() {
        let rest = rig.rest(c);
        let children: Vec<_> = rig.children(c).iter().map(|&k| node_of(k)).collect();
        root.push(json::Node {
            name: Some(rig.name(c).to_owned()),
            translation: Some(rest.translation.to_array()),
            rotation: Some(json::scene::UnitQuaternion(
                rest.rotation.normalize().to_array(),
            )),
            scale: Some(rest.scale.to_array()),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let mut bin = Vec::new();
    let bind = crate::model::pose::Pose::rest(rig).world_matrices(rig);
    let inverse: Vec<f32> = bind
        .iter()
        .flat_map(|m| m.inverse().to_cols_array())
        .collect();
    let ibm = push_floats(&mut root, &mut bin, &inverse, Type::Mat4, false);
    root.push(json::Skin {
        inverse_bind_matrices: Some(ibm),
        joints: (0..rig.len()).map(node_of).collect(),
        skeleton: None,
        name: None,
        extensions: None,
        extras: Default::default(),
    });
    let scene_nodes = if lift {
        vec![Index::new(0)]
    } else {
        rig.roots().into_iter().map(node_of).collect()
    };
    let scene = root.push(json::Scene {
        nodes: scene_nodes,
        name: None,
        extensions: None,
        extras: Default::default(),
    });
    root.scene = Some(scene);
    root.buffers.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    Ok(GltfSource {
        root,
        buffers: vec![bin],
        folder: None,
        path: "<rig>".into(),
        nodes: (first..first + rig.len()).collect(),
        names: rig.names().to_vec(),
        moving_ancestors: Vec::new(),
    })
}

/// Percent-encodes what a relative URI cannot hold.
fn uri_escape(name: &str) -> String {
    let mut out = String::new();
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}
