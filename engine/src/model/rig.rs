//! The controller hierarchy (report §2.1, annex B).
//!
//! A [`Rig`] stores its controllers in flat arrays in an order where every
//! parent comes before its children (`parent index < child index`), so
//! forward kinematics and every other parent-first pass is one loop over
//! `0..len`, and the GPU kernels can be fed the same arrays. The order is
//! established once, by construction, whatever order the input used.
//!
//! Two JSON forms are read:
//! - the tree form of annex B, `{"root": node, "fabrik_effectors": {...}}`,
//!   with `node = {name, limb?, separator?, flags?, rest?, children?}`;
//! - a flat form, `{"controllers": [{name, parent?, limb?, ...}], ...}`, the
//!   natural output of an exporter; there cycles and unknown parents can be
//!   written, and are rejected with a typed error naming the controller.
//!
//! `rest` (optional, an extension of annex B) is
//! `{translation?: [x,y,z], rotation?: [x,y,z,w], scale?: [x,y,z]}`. Unknown
//! fields are rejected, so a misspelt `"seperator"` is an error with its
//! line and column rather than a silently ignored key.
//!
//! `limits` (optional): joint limits by controller name, see
//! [`crate::model::limits`].
//!
//! `fabrik_effectors`: only `fk_controller` must be a controller of the
//! hierarchy. `ik_controller` and `pole_vector` are the rig's IK handles,
//! which in annex B (`HandL_IK`, `HandL_PV`) live outside the controller
//! hierarchy, so they are kept as names and resolved by whoever owns them.

use crate::model::error::ModelError;
use crate::model::limits::JointLimit;
use crate::model::transform::Transform;
use glam::{Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

mod overlay;

/// Per-controller options used while posing (annex B `flags`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerFlags {
    /// The controller may be twisted by the two-cans tool (§2.5).
    pub twist: bool,
    /// The controller may be squashed and stretched along the LOA (§2.3.3).
    pub stretch: bool,
    /// FABRIK keeps this controller rigid to its child (§5.5).
    pub fabrik_fix_to_child: bool,
    /// The controller may be part of a maximal bodyline (§2.2).
    pub maximal_bodylines: bool,
}

impl Default for ControllerFlags {
    fn default() -> Self {
        Self {
            twist: true,
            stretch: false,
            fabrik_fix_to_child: false,
            maximal_bodylines: true,
        }
    }
}

/// FABRIK information for one limb (annex B `fabrik_effectors`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FabrikEffector {
    /// The FK controller at the end of the limb's chain; must be in the rig.
    pub fk_controller: String,
    /// The limb's IK controller, if the rig has one (may be outside the
    /// hierarchy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ik_controller: Option<String>,
    /// The limb's pole vector, if the rig has one (may be outside the
    /// hierarchy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pole_vector: Option<String>,
}

/// One controller before it is placed in a rig, for building rigs in code.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSpec {
    /// Unique name.
    pub name: String,
    /// Index of the parent in the list being built (any order), or `None`
    /// for a root.
    pub parent: Option<usize>,
    /// The limb the controller belongs to.
    pub limb: Option<String>,
    /// Whether this is a separator node (no transform of its own).
    pub separator: bool,
    /// Posing options.
    pub flags: ControllerFlags,
    /// Rest transform relative to the parent.
    pub rest: Transform,
}

impl ControllerSpec {
    /// A plain controller (a bone) with default flags.
    pub fn bone(name: impl Into<String>, parent: Option<usize>, rest: Transform) -> Self {
        Self {
            name: name.into(),
            parent,
            limb: None,
            separator: false,
            flags: ControllerFlags::default(),
            rest,
        }
    }
}

/// A controller hierarchy with rest transforms, parents before children.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    limbs: Vec<Option<String>>,
    separators: Vec<bool>,
    flags: Vec<ControllerFlags>,
    children: Vec<Vec<usize>>,
    rest: Vec<Transform>,
    fabrik_effectors: BTreeMap<String, FabrikEffector>,
    limits: BTreeMap<String, JointLimit>,
    root_parent: Mat4,
    index: HashMap<String, usize>,
}

/// Tolerance below which a separator's rest transform counts as identity.
const SEPARATOR_EPS: f32 = 1e-6;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    root: Option<NodeJson>,
    controllers: Option<Vec<FlatJson>>,
    #[serde(default)]
    fabrik_effectors: BTreeMap<String, FabrikEffector>,
    #[serde(default)]
    limits: BTreeMap<String, JointLimit>,
    root_parent: Option<[f32; 16]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeJson {
    name: String,
    limb: Option<String>,
    #[serde(default)]
    separator: bool,
    #[serde(default)]
    flags: ControllerFlags,
    rest: Option<RestJson>,
    #[serde(default)]
    children: Vec<NodeJson>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FlatJson {
    name: String,
    parent: Option<String>,
    limb: Option<String>,
    #[serde(default)]
    separator: bool,
    #[serde(default)]
    flags: ControllerFlags,
    rest: Option<RestJson>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RestJson {
    translation: Option<[f32; 3]>,
    rotation: Option<[f32; 4]>,
    scale: Option<[f32; 3]>,
}

impl RestJson {
    fn to_transform(&self) -> Transform {
        let mut t = Transform::IDENTITY;
        if let Some(v) = self.translation {
            t.translation = Vec3::from(v);
        }
        if let Some(q) = self.rotation {
            t.rotation = Quat::from_array(q);
        }
        if let Some(s) = self.scale {
            t.scale = Vec3::from(s);
        }
        t
    }
}

impl Rig {
    /// Parses either JSON form (see the module docs).
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let file: RigFile = serde_json::from_str(text).map_err(|e| ModelError::from_json(&e))?;
        let specs = match (file.root, file.controllers) {
            (Some(root), None) => specs_from_tree(root),
            (None, Some(flat)) => specs_from_flat(flat)?,
            _ => return Err(ModelError::RigForm),
        };
        let (mut rig, _) = Self::build(specs, file.fabrik_effectors)?;
        rig.set_limits(file.limits)?;
        if let Some(m) = file.root_parent {
            let m = Mat4::from_cols_array(&m);
            if !m.is_finite() {
                return Err(ModelError::NonFinite {
                    what: "root_parent".into(),
                });
            }
            rig.root_parent = m;
        }
        Ok(rig)
    }

    /// Reads and parses a rig file.
    pub fn from_json_file(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text)
    }

    /// Builds a rig from controllers given in any order (parents by index
    /// into `controllers`); they are reordered parents-first, keeping the
    /// given order among siblings.
    pub fn from_controllers(
        controllers: Vec<ControllerSpec>,
        fabrik_effectors: BTreeMap<String, FabrikEffector>,
    ) -> Result<Self, ModelError> {
        Self::build(controllers, fabrik_effectors).map(|(rig, _)| rig)
    }

    /// The rig generated from a plain skeleton: one controller per bone, no
    /// limbs, separators or effectors, default flags.
    pub fn from_skeleton(
        names: &[String],
        parents: &[Option<usize>],
        rest: &[Transform],
    ) -> Result<Self, ModelError> {
        let n = names.len();
        for (what, found) in [
            ("skeleton parents", parents.len()),
            ("skeleton rest", rest.len()),
        ] {
            if found != n {
                return Err(ModelError::LengthMismatch {
                    what,
                    expected: n,
                    found,
                });
            }
        }
        let specs = names
            .iter()
            .zip(parents)
            .zip(rest)
            .map(|((name, &parent), &rest)| ControllerSpec::bone(name.clone(), parent, rest))
            .collect();
        Self::from_controllers(specs, BTreeMap::new())
    }

    /// Validates and orders controllers; also returns `new_index[old]`.
    pub(crate) fn build(
        specs: Vec<ControllerSpec>,
        fabrik_effectors: BTreeMap<String, FabrikEffector>,
    ) -> Result<(Self, Vec<usize>), ModelError> {
        let n = specs.len();
        if n == 0 {
            return Err(ModelError::EmptyRig);
        }
        let mut by_name = HashMap::with_capacity(n);
        for (i, s) in specs.iter().enumerate() {
            if by_name.insert(s.name.clone(), i).is_some() {
                return Err(ModelError::DuplicateController {
                    name: s.name.clone(),
                });
            }
        }
        for s in &specs {
            if let Some(p) = s.parent {
                if p >= n {
                    return Err(ModelError::UnknownParent {
                        controller: s.name.clone(),
                        parent: format!("#{p}"),
                    });
                }
            }
            if !s.rest.is_finite() {
                return Err(ModelError::NonFinite {
                    what: format!("rest transform of `{}`", s.name),
                });
            }
            if s.separator && !s.rest.is_identity(SEPARATOR_EPS) {
                return Err(ModelError::SeparatorWithTransform {
                    name: s.name.clone(),
                });
            }
        }
        find_cycle(&specs)?;

        // Pre-order depth-first walk: parents first, subtrees contiguous.
        let mut kids: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut roots = Vec::new();
        for (i, s) in specs.iter().enumerate() {
            match s.parent {
                Some(p) => kids[p].push(i),
                None => roots.push(i),
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<usize> = roots.iter().rev().copied().collect();
        while let Some(i) = stack.pop() {
            order.push(i);
            stack.extend(kids[i].iter().rev().copied());
        }
        // Every node is reachable since there is no cycle.
        let mut new_index = vec![0usize; n];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }

        let mut slots: Vec<Option<ControllerSpec>> = specs.into_iter().map(Some).collect();
        let mut rig = Self {
            names: Vec::with_capacity(n),
            parents: Vec::with_capacity(n),
            limbs: Vec::with_capacity(n),
            separators: Vec::with_capacity(n),
            flags: Vec::with_capacity(n),
            children: vec![Vec::new(); n],
            rest: Vec::with_capacity(n),
            fabrik_effectors: BTreeMap::new(),
            limits: BTreeMap::new(),
            root_parent: Mat4::IDENTITY,
            index: HashMap::with_capacity(n),
        };
        for &old in &order {
            let Some(s) = slots[old].take() else { continue };
            let new = rig.names.len();
            let parent = s.parent.map(|p| new_index[p]);
            if let Some(p) = parent {
                rig.children[p].push(new);
            }
            rig.index.insert(s.name.clone(), new);
            rig.names.push(s.name);
            rig.parents.push(parent);
            rig.limbs.push(s.limb);
            rig.separators.push(s.separator);
            rig.flags.push(s.flags);
            let mut rest = if s.separator {
                Transform::IDENTITY
            } else {
                s.rest
            };
            // Renormalise only when needed, so values read from files (and
            // written back by `to_json`) stay bit-exact.
            if (rest.rotation.length() - 1.0).abs() > 1e-6 {
                rest.rotation = rest.rotation.normalize();
                if !rest.rotation.is_finite() {
                    rest.rotation = Quat::IDENTITY;
                }
            }
            rig.rest.push(rest);
        }
        for (limb, eff) in &fabrik_effectors {
            if !rig.index.contains_key(&eff.fk_controller) {
                return Err(ModelError::UnknownEffectorController {
                    limb: limb.clone(),
                    controller: eff.fk_controller.clone(),
                });
            }
        }
        rig.fabrik_effectors = fabrik_effectors;
        Ok((rig, new_index))
    }

    /// Writes the tree form (one `root` per root; several roots are written
    /// in the flat form since the tree form has a single root).
    pub fn to_json(&self) -> String {
        let mut built: Vec<Option<Value>> = vec![None; self.len()];
        // Children have larger indices: build bottom-up without recursion.
        for i in (0..self.len()).rev() {
            let mut node = self.node_fields(i);
            let kids: Vec<Value> = self.children[i]
                .iter()
                .filter_map(|&c| built[c].take())
                .collect();
            node.insert("children".into(), Value::Array(kids));
            built[i] = Some(Value::Object(node));
        }
        let mut top = Map::new();
        let roots = self.roots();
        if let [root] = roots.as_slice() {
            top.insert("root".into(), built[*root].take().unwrap_or(Value::Null));
        } else {
            let flat = (0..self.len())
                .map(|i| {
                    let mut node = self.node_fields(i);
                    if let Some(p) = self.parents[i] {
                        node.insert("parent".into(), json!(self.names[p]));
                    }
                    Value::Object(node)
                })
                .collect();
            top.insert("controllers".into(), Value::Array(flat));
        }
        let effectors = self
            .fabrik_effectors
            .iter()
            .map(|(limb, e)| (limb.clone(), effector_json(e)))
            .collect::<Map<_, _>>();
        top.insert("fabrik_effectors".into(), Value::Object(effectors));
        if !self.limits.is_empty() {
            top.insert("limits".into(), json!(self.limits));
        }
        if self.root_parent != Mat4::IDENTITY {
            top.insert(
                "root_parent".into(),
                json!(self.root_parent.to_cols_array()),
            );
        }
        format!("{:#}", Value::Object(top))
    }

    fn node_fields(&self, i: usize) -> Map<String, Value> {
        let mut node = Map::new();
        node.insert("name".into(), json!(self.names[i]));
        if let Some(limb) = &self.limbs[i] {
            node.insert("limb".into(), json!(limb));
        }
        if self.separators[i] {
            node.insert("separator".into(), json!(true));
        }
        if self.flags[i] != ControllerFlags::default() {
            node.insert("flags".into(), json!(self.flags[i]));
        }
        let r = &self.rest[i];
        if !self.separators[i] && *r != Transform::IDENTITY {
            node.insert(
                "rest".into(),
                json!({
                    "translation": r.translation.to_array(),
                    "rotation": r.rotation.to_array(),
                    "scale": r.scale.to_array(),
                }),
            );
        }
        node
    }

    /// Joint limits by controller name (empty unless the rig JSON or
    /// [`Rig::set_limits`] gave some).
    pub fn limits(&self) -> &BTreeMap<String, JointLimit> {
        &self.limits
    }

    /// The limit of controller `i`, if it has one.
    pub fn limit(&self, i: usize) -> Option<&JointLimit> {
        self.limits.get(&self.names[i])
    }

    /// Replaces the joint limits, after checking every name and value.
    pub fn set_limits(&mut self, limits: BTreeMap<String, JointLimit>) -> Result<(), ModelError> {
        check_limits(self, &limits)?;
        self.limits = limits;
        Ok(())
    }

    /// Number of controllers.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the rig has no controllers (never true for a built rig).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Controller names, by index.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The name of controller `i`.
    pub fn name(&self, i: usize) -> &str {
        &self.names[i]
    }

    /// Index of the controller with this name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    /// Index of the controller with this name, or a typed error naming it.
    pub fn require(&self, name: &str) -> Result<usize, ModelError> {
        self.index_of(name)
            .ok_or_else(|| ModelError::UnknownController {
                name: name.into(),
                hint: self.hint_for(name),
            })
    }

    /// What to say after "unknown controller `name`": the closest names
    /// (edit distance, ignoring case) and how to list them all.
    pub fn hint_for(&self, name: &str) -> String {
        let wanted = name.to_lowercase();
        let mut scored: Vec<(usize, &str)> = self
            .names
            .iter()
            .map(|n| (edit_distance(&wanted, &n.to_lowercase()), n.as_str()))
            .collect();
        scored.sort();
        let close: Vec<String> = scored
            .iter()
            .take(3)
            .filter(|(d, n)| *d <= n.len().max(wanted.len()) / 2)
            .map(|(_, n)| format!("`{n}`"))
            .collect();
        let listing = format!(
            "the rig has {} controllers; `croquis inspect FILE` lists them",
            self.len()
        );
        match close.as_slice() {
            [] => format!(" ({listing})"),
            _ => format!("; did you mean {}? ({listing})", close.join(", ")),
        }
    }

    /// Parent indices, by index (always smaller than the child's).
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// Parent of controller `i`.
    pub fn parent(&self, i: usize) -> Option<usize> {
        self.parents[i]
    }

    /// Children of controller `i`, in file order.
    pub fn children(&self, i: usize) -> &[usize] {
        &self.children[i]
    }

    /// The limb controller `i` belongs to.
    pub fn limb(&self, i: usize) -> Option<&str> {
        self.limbs[i].as_deref()
    }

    /// Whether controller `i` is a separator (no transform of its own).
    pub fn is_separator(&self, i: usize) -> bool {
        self.separators[i]
    }

    /// Posing options of controller `i`.
    pub fn flags(&self, i: usize) -> ControllerFlags {
        self.flags[i]
    }

    /// Replaces controller `i`'s posing flags (a tool's per-controller
    /// settings); out-of-range indices are ignored.
    pub fn set_flags(&mut self, i: usize, flags: ControllerFlags) {
        if let Some(f) = self.flags.get_mut(i) {
            *f = flags;
        }
    }

    /// Rest transform of controller `i`, relative to its parent.
    pub fn rest(&self, i: usize) -> &Transform {
        &self.rest[i]
    }

    /// All rest transforms, by index.
    pub fn rest_transforms(&self) -> &[Transform] {
        &self.rest
    }

    /// Replaces a rest transform (e.g. from a JSON pose); separators only
    /// accept the identity, and non-finite transforms are refused.
    pub fn set_rest(&mut self, i: usize, rest: Transform) -> Result<(), ModelError> {
        if !rest.is_finite() {
            return Err(ModelError::NonFinite {
                what: format!("rest transform of `{}`", self.names[i]),
            });
        }
        if self.separators[i] && !rest.is_identity(SEPARATOR_EPS) {
            return Err(ModelError::SeparatorWithTransform {
                name: self.names[i].clone(),
            });
        }
        self.rest[i] = rest;
        Ok(())
    }

    /// FABRIK information per limb.
    pub fn fabrik_effectors(&self) -> &BTreeMap<String, FabrikEffector> {
        &self.fabrik_effectors
    }

    /// World matrix of the roots' parent: the transforms of scene nodes
    /// above the controllers (glTF), folded into one. Identity by default.
    pub fn root_parent(&self) -> Mat4 {
        self.root_parent
    }

    /// Sets [`Self::root_parent`].
    pub fn set_root_parent(&mut self, m: Mat4) {
        self.root_parent = m;
    }

    /// Controllers without a parent, in order.
    pub fn roots(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.parents[i].is_none())
            .collect()
    }

    /// Controllers without children (the ends of maximal bodylines).
    pub fn leaves(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.children[i].is_empty())
            .collect()
    }

    /// Number of ancestors of controller `i` (a root has depth 0).
    pub fn depth(&self, i: usize) -> usize {
        self.ancestors(i).count()
    }

    /// Ancestors of `i`, nearest first (`i` itself excluded).
    pub fn ancestors(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        std::iter::successors(self.parents[i], move |&p| self.parents[p])
    }

    /// A parents-first order of all controllers. By construction this is
    /// `0..len`: every parent index is smaller than its children's.
    pub fn topological_order(&self) -> std::ops::Range<usize> {
        0..self.len()
    }

    /// The deepest controller that is an ancestor of (or equal to) both;
    /// `None` when they lie in different trees.
    pub fn common_ancestor(&self, a: usize, b: usize) -> Option<usize> {
        let (mut a, mut b) = (a, b);
        let (mut da, mut db) = (self.depth(a), self.depth(b));
        while da > db {
            a = self.parents[a]?;
            da -= 1;
        }
        while db > da {
            b = self.parents[b]?;
            db -= 1;
        }
        while a != b {
            a = self.parents[a]?;
            b = self.parents[b]?;
        }
        Some(a)
    }

    /// The hierarchy path from `a` to `b`, both included: up from `a` to
    /// their common ancestor, then down to `b` (a bodyline, §2.2). `None`
    /// when they lie in different trees.
    pub fn path(&self, a: usize, b: usize) -> Option<Vec<usize>> {
        let top = self.common_ancestor(a, b)?;
        let mut up = vec![a];
        let mut i = a;
        while i != top {
            i = self.parents[i]?;
            up.push(i);
        }
        let mut down = Vec::new();
        let mut j = b;
        while j != top {
            down.push(j);
            j = self.parents[j]?;
        }
        up.extend(down.into_iter().rev());
        Some(up)
    }

    /// Controllers of a limb, in order.
    pub fn limb_controllers(&self, limb: &str) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.limbs[i].as_deref() == Some(limb))
            .collect()
    }
}

fn effector_json(e: &FabrikEffector) -> Value {
    let mut m = Map::new();
    m.insert("fk_controller".into(), json!(e.fk_controller));
    if let Some(ik) = &e.ik_controller {
        m.insert("ik_controller".into(), json!(ik));
    }
    if let Some(pv) = &e.pole_vector {
        m.insert("pole_vector".into(), json!(pv));
    }
    Value::Object(m)
}

/// Flattens the tree form into specs, parents before children.
fn specs_from_tree(root: NodeJson) -> Vec<ControllerSpec> {
    let mut specs = Vec::new();
    let mut stack = vec![(root, None)];
    while let Some((node, parent)) = stack.pop() {
        let index = specs.len();
        specs.push(ControllerSpec {
            name: node.name,
            parent,
            limb: node.limb,
            separator: node.separator,
            flags: node.flags,
            rest: node
                .rest
                .as_ref()
                .map_or(Transform::IDENTITY, RestJson::to_transform),
        });
        stack.extend(node.children.into_iter().rev().map(|c| (c, Some(index))));
    }
    specs
}

fn specs_from_flat(flat: Vec<FlatJson>) -> Result<Vec<ControllerSpec>, ModelError> {
    let mut by_name = HashMap::with_capacity(flat.len());
    for (i, c) in flat.iter().enumerate() {
        if by_name.insert(c.name.clone(), i).is_some() {
            return Err(ModelError::DuplicateController {
                name: c.name.clone(),
            });
        }
    }
    flat.into_iter()
        .map(|c| {
            let parent = match &c.parent {
                None => None,
                Some(p) => Some(*by_name.get(p).ok_or_else(|| ModelError::UnknownParent {
                    controller: c.name.clone(),
                    parent: p.clone(),
                })?),
            };
            Ok(ControllerSpec {
                rest: c
                    .rest
                    .as_ref()
                    .map_or(Transform::IDENTITY, RestJson::to_transform),
                name: c.name,
                parent,
                limb: c.limb,
                separator: c.separator,
                flags: c.flags,
            })
        })
        .collect()
}

/// Fails with the first controller found on a parent cycle.
fn find_cycle(specs: &[ControllerSpec]) -> Result<(), ModelError> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        New,
        Walking,
        Done,
    }
    let mut state = vec![State::New; specs.len()];
    let mut walk = Vec::new();
    for start in 0..specs.len() {
        let mut i = start;
        loop {
            match state[i] {
                State::Done => break,
                State::Walking => {
                    return Err(ModelError::Cycle {
                        name: specs[i].name.clone(),
                    });
                }
                State::New => {
                    state[i] = State::Walking;
                    walk.push(i);
                    match specs[i].parent {
                        Some(p) => i = p,
                        None => break,
                    }
                }
            }
        }
        for &w in &walk {
            state[w] = State::Done;
        }
        walk.clear();
    }
    Ok(())
}

/// Levenshtein distance between two strings, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitute = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

/// Validates `limits` against `rig`: every name a controller, every limit
/// well formed.
fn check_limits(rig: &Rig, limits: &BTreeMap<String, JointLimit>) -> Result<(), ModelError> {
    for (name, limit) in limits {
        rig.require(name)?;
        if let Some(why) = limit.problem() {
            return Err(ModelError::BadLimit {
                controller: name.clone(),
                why,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const SMALL: &str = r#"{
        "root": {"name": "COG", "children": [
            {"name": "HipL", "limb": "LegL", "children": [{"name": "FootL", "limb": "LegL"}]},
            {"name": "sep", "separator": true, "flags": {"twist": false}, "children": [
                {"name": "Arm", "rest": {"translation": [0, 1, 0]}, "children": []}
            ]}
        ]},
        "fabrik_effectors": {"LegL": {"fk_controller": "FootL", "ik_controller": "FootL_IK"}}
    }"#;

    #[test]
    fn parses_tree_form_parents_first() {
        let rig = Rig::from_json(SMALL).expect("valid rig");
        assert_eq!(
            rig.names(),
            ["COG", "HipL", "FootL", "sep", "Arm"],
            "pre-order"
        );
        for i in rig.topological_order() {
            if let Some(p) = rig.parent(i) {
                assert!(p < i, "parent {p} after child {i}");
            }
        }
        assert!(rig.is_separator(3), "sep is a separator");
        assert!(!rig.flags(3).twist, "flag read");
        assert!(
            rig.flags(0).twist && rig.flags(0).maximal_bodylines,
            "defaults"
        );
        assert_eq!(rig.leaves(), vec![2, 4], "leaves");
        assert_eq!(rig.depth(4), 2, "depth");
        assert_eq!(rig.path(2, 4), Some(vec![2, 1, 0, 3, 4]), "path via COG");
        assert_eq!(rig.path(0, 2), Some(vec![0, 1, 2]), "downward path");
        assert_eq!(rig.path(2, 1), Some(vec![2, 1]), "upward path");
        assert_eq!(rig.rest(4).translation, Vec3::Y, "rest read");
        assert_eq!(rig.limb_controllers("LegL"), vec![1, 2], "limb");
    }

    #[test]
    fn json_round_trip() {
        let rig = Rig::from_json(SMALL).expect("valid rig");
        let again = Rig::from_json(&rig.to_json()).expect("own output parses");
        assert_eq!(rig, again, "round trip");
    }

    #[test]
    fn flat_form_reorders_and_detects_errors() {
        let flat = r#"{"controllers": [
            {"name": "c", "parent": "b"}, {"name": "a"}, {"name": "b", "parent": "a"}
        ]}"#;
        let rig = Rig::from_json(flat).expect("valid flat rig");
        assert_eq!(rig.names(), ["a", "b", "c"], "parents first");

        let cycle = r#"{"controllers": [
            {"name": "r"}, {"name": "x", "parent": "y"}, {"name": "y", "parent": "x"}
        ]}"#;
        assert!(
            matches!(Rig::from_json(cycle), Err(ModelError::Cycle { name }) if name == "x" || name == "y"),
            "cycle"
        );
        let unknown = r#"{"controllers": [{"name": "x", "parent": "nobody"}]}"#;
        assert!(
            matches!(Rig::from_json(unknown), Err(ModelError::UnknownParent { controller, parent })
                if controller == "x" && parent == "nobody"),
            "unknown parent"
        );
    }

    #[test]
    fn typed_errors() {
        let dup = r#"{"root": {"name": "a", "children": [{"name": "a"}]}}"#;
        assert!(
            matches!(Rig::from_json(dup), Err(ModelError::DuplicateController { name }) if name == "a"),
            "duplicate"
        );
        let eff =
            r#"{"root": {"name": "a"}, "fabrik_effectors": {"ArmL": {"fk_controller": "HandL"}}}"#;
        assert!(
            matches!(Rig::from_json(eff), Err(ModelError::UnknownEffectorController { limb, controller })
                if limb == "ArmL" && controller == "HandL"),
            "unknown effector"
        );
        let sep =
            r#"{"root": {"name": "s", "separator": true, "rest": {"translation": [1, 0, 0]}}}"#;
        assert!(
            matches!(
                Rig::from_json(sep),
                Err(ModelError::SeparatorWithTransform { .. })
            ),
            "separator with transform"
        );
        let typo = "{\"root\": {\"name\": \"a\",\n \"seperator\": true}}";
        assert!(
            matches!(Rig::from_json(typo), Err(ModelError::Json { line: 2, .. })),
            "unknown field located"
        );
        assert!(
            matches!(Rig::from_json("{}"), Err(ModelError::RigForm)),
            "no root"
        );
    }

    #[test]
    fn skeleton_any_order_and_cycles() {
        let names: Vec<String> = ["hand", "root", "arm"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let rest = vec![Transform::IDENTITY; 3];
        let rig = Rig::from_skeleton(&names, &[Some(2), None, Some(1)], &rest).expect("tree");
        assert_eq!(rig.names(), ["root", "arm", "hand"], "reordered");
        let err = Rig::from_skeleton(&names, &[Some(2), None, Some(0)], &rest);
        assert!(matches!(err, Err(ModelError::Cycle { .. })), "cycle");
        let err = Rig::from_skeleton(&names, &[Some(7), None, None], &rest);
        assert!(
            matches!(err, Err(ModelError::UnknownParent { .. })),
            "out of range"
        );
        let err = Rig::from_skeleton(&names, &[None], &rest);
        assert!(
            matches!(err, Err(ModelError::LengthMismatch { .. })),
            "lengths"
        );
    }

    #[test]
    fn forests_have_no_common_ancestor() {
        let names: Vec<String> = ["a", "b"].iter().map(|s| s.to_string()).collect();
        let rig = Rig::from_skeleton(&names, &[None, None], &[Transform::IDENTITY; 2]).expect("ok");
        assert_eq!(rig.path(0, 1), None, "different trees");
        let again = Rig::from_json(&rig.to_json()).expect("flat form written");
        assert_eq!(rig, again, "forest round trip");
    }
}
