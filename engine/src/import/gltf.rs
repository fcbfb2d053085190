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
//!   [`ImportOptions::frame_rate`] (snapped to whole frames within 1e-3);
//!   keys are converted, not resampled:
//!   LINEAR → linear Hermite keys / slerp keys, STEP → a held key just
//!   before each next key, CUBICSPLINE → Hermite keys with the file's
//!   tangents (translation, scale); cubic rotations are sampled at each
//!   frame and slerped, since the quaternion track is slerp-only. Channels
//!   on nodes that are not controllers (above the root) and morph-weight
//!   channels are ignored.

use crate::import::{ImportOptions, ImportedScene};
use crate::model::clip::{Clip, RotationKey, RotationTrack};
use crate::model::curve::{Curve, Key};
use crate::model::error::ModelError;
use crate::model::rig::{ControllerSpec, Rig};
use crate::model::transform::Transform;
use glam::{Mat4, Quat, Vec3};
use gltf::animation::util::ReadOutputs;
use gltf::animation::Interpolation;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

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
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).map_err(gltf_err)?;
    // Images are not needed: load buffers only.
    let buffers = gltf::import_buffers(&document, base, blob).map_err(gltf_err)?;
    let cx = Context {
        path: path.to_path_buf(),
    };
    let (rig, controller_of_node) = cx.rig(&document)?;
    let mut clips = Vec::new();
    for anim in document.animations() {
        clips.push(cx.clip(
            &anim,
            &buffers,
            &rig,
            &controller_of_node,
            options.frame_rate,
        )?);
    }
    Ok(ImportedScene { rig, clips })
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
    fn rig(&self, doc: &gltf::Document) -> Result<(Rig, Vec<Option<usize>>), ModelError> {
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
        Ok((rig, controller_of_node))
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

/// Key times in seconds × fps land a hair off whole frames in f32
/// (0.041667 s × 24 = 0.9999989); snap those within 1e-3 of an integer.
fn snap(frame: f32) -> f32 {
    let r = frame.round();
    if (frame - r).abs() < 1e-3 {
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
