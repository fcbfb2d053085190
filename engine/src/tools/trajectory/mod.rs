//! Animating controllers by drawing their trajectories (report §5, annex
//! A.2).
//!
//! An [`EditRequest`] names the controller(s), the edit interval, the
//! stroke, the camera and the options of annex A.2. [`EditPlan::new`]
//! validates it, spreads the stroke over the frames ([`timing`]), builds the
//! drawing space of every frame ([`space`]) and the batch of kernel 1
//! (frames × controllers, `kernels::unproject`); the batch can run on any
//! backend (a host with the engine runs it on the GPU), then
//! [`EditPlan::finish`] turns the per-frame constraints into keys
//! ([`keys`]) in a new clip or an additive layer. The base clip is never
//! changed. [`edit`] does all of it through a [`Runner`]; [`edit_following`]
//! also carries an FK end's chain along by FABRIK (§5.5, [`follow`]).
//!
//! Several controllers: the stroke is the new trail of the first one; the
//! others keep their screen offset to it at every frame (they move as a
//! group). Translation curves are what is edited; rotations are left as
//! they are. For an FK end (hand, foot) the per-frame world targets
//! ([`EditResult::targets_at`]) are what the chain solver (FABRIK, §5.5)
//! follows in [`edit_following`].

pub mod error;
pub mod follow;
pub mod keys;
pub mod space;
pub mod timing;

pub use error::TrajectoryError;
pub use follow::{FollowOptions, FollowPlan, FollowResult};
pub use space::{Space, Trail};
pub use timing::Timing;

use crate::model::camera::CameraTrack;
use crate::model::clip::{Clip, Layer};
use crate::model::rig::Rig;
use crate::model::stroke::{Stroke, StrokeSample};
use croquis_reference::kernel::Runner;
use croquis_reference::kernels::unproject::Unproject;
use croquis_reference::layout::{
    UnprojectFrame, UnprojectItem, UnprojectOut, UnprojectParams, MODE_AXIS_LINE, MODE_AXIS_PLANE,
    MODE_CAMERA_PLANE,
};
use glam::{Mat4, Vec2, Vec3, Vec4Swizzles};
use keys::{KeyMode, OldChannel, RebuiltCurves};
use serde::{Deserialize, Serialize};

/// Axes along which the controller may not move (annex A.2 "Use axis
/// X/Y/Z/Local"). One locked axis: the motion stays in the plane normal to
/// it; two: along the remaining axis; three are refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisLock {
    /// Lock X.
    pub x: bool,
    /// Lock Y.
    pub y: bool,
    /// Lock Z.
    pub z: bool,
    /// The axes are the controller's own (its world rotation at each
    /// frame) rather than the scene's.
    pub local: bool,
}

impl AxisLock {
    fn locked(&self) -> [bool; 3] {
        [self.x, self.y, self.z]
    }
}

/// Where the edit is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum EditOutput {
    /// A copy of the clip with the controller's curves replaced.
    #[default]
    NewClip,
    /// An additive layer of translation offsets on top of the clip.
    Layer,
}

/// The options of annex A.2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EditOptions {
    /// Record mode: the samples carry their frames, which give the
    /// interval (§5.2).
    pub record_trajectory: bool,
    /// Time the motion by the stroke's timestamps (no effect in record mode).
    pub keep_drawing_rhythm: bool,
    /// The interval starts at the current frame (no effect in record mode).
    pub start_at_current_frame: bool,
    /// Keep only the key frames already set, fitting their tangents.
    pub keep_existing_keyframes: bool,
    /// With keep-keys, add keys where the error stays above the tolerance.
    pub allow_keyframe_addition: bool,
    /// RDP / key-addition tolerance in percent (see [`keys`]).
    pub rdp_tolerance: f32,
    /// Locked axes.
    pub lock: AxisLock,
    /// New clip or additive layer.
    pub output: EditOutput,
}

impl Default for EditOptions {
    fn default() -> Self {
        Self {
            record_trajectory: false,
            keep_drawing_rhythm: false,
            start_at_current_frame: false,
            keep_existing_keyframes: false,
            allow_keyframe_addition: false,
            rdp_tolerance: 5.0,
            lock: AxisLock::default(),
            output: EditOutput::NewClip,
        }
    }
}

impl EditOptions {
    /// The timing these options select.
    pub fn timing(&self) -> Timing {
        match (self.record_trajectory, self.keep_drawing_rhythm) {
            (true, _) => Timing::Record,
            (false, true) => Timing::Rhythm,
            (false, false) => Timing::Uniform,
        }
    }
}

/// One trajectory edit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EditRequest {
    /// Controllers to edit; the stroke is the first one's new trail.
    pub controllers: Vec<String>,
    /// First frame of the edit interval (the timeline selection).
    pub first_frame: i32,
    /// Last frame of the edit interval.
    pub last_frame: i32,
    /// The current frame: the reference of the local and dynamic spaces,
    /// the camera of the global ones, and the start with
    /// `start_at_current_frame`.
    pub current_frame: i32,
    /// The stroke as captured.
    pub stroke: Vec<StrokeSample>,
    /// The camera, static ([`CameraTrack::fixed`]) or animated.
    pub camera: CameraTrack,
    /// The space the stroke is drawn in.
    pub space: Space,
    /// Annex A.2 options.
    #[serde(default)]
    pub options: EditOptions,
}

/// A validated edit with its kernel-1 batch, before the keys are built:
/// its [`EditSetup`] with the rig and clips it was built for.
#[derive(Clone, Debug)]
pub struct EditPlan<'a> {
    rig: &'a Rig,
    clip: &'a Clip,
    layers: &'a [Layer],
    setup: EditSetup,
}

/// What an edit needs besides its stroke, built once: the per-frame
/// drawing spaces, the old trails and the kernel items but for their
/// pixels. [`EditSetup::restroke`] gives it a new stroke without
/// re-sampling the clip (what a host previewing every pen move needs).
#[derive(Clone, Debug)]
pub struct EditSetup {
    options: EditOptions,
    controllers: Vec<usize>,
    first: i32,
    clip_range: (f32, f32),
    rows: Vec<UnprojectFrame>,
    items: Vec<UnprojectItem>,
    /// Old layered parent-local translation, per controller per frame.
    old_local: Vec<Vec<Vec3>>,
    old_trails: Vec<Trail>,
    /// Per item: its controller's screen offset to the first controller
    /// (zero where either was behind the camera).
    offsets: Vec<Vec2>,
    stroke: Stroke,
    primary: Vec<Vec2>,
}

/// What one edited controller became.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerEdit {
    /// Controller index in the rig.
    pub controller: usize,
    /// New world position per frame (kernel 1's output): the targets a
    /// chain solver follows.
    pub targets: Vec<Vec3>,
    /// New parent-local position per frame (the constraints of §5.4).
    pub constraints: Vec<Vec3>,
    /// Kernel flags per frame (0 = unprojected; else the old position was
    /// kept, see `layout::UNPROJECT_*`).
    pub flags: Vec<u32>,
    /// The trail before the edit, in the edit's space.
    pub old_trail: Trail,
    /// The stroke point given to each frame.
    pub stroke: Vec<Vec2>,
    /// The trail of the edited animation (after key reduction).
    pub new_trail: Trail,
    /// The rebuilt curves and their key report.
    pub keys: RebuiltCurves,
}

/// The edited animation.
#[derive(Clone, Debug, PartialEq)]
pub enum EditedAnimation {
    /// A new clip (the base with the edited curves).
    Clip(Clip),
    /// An additive layer to apply after the request's layers.
    Layer(Layer),
}

/// The result of an edit.
#[derive(Clone, Debug, PartialEq)]
pub struct EditResult {
    /// The edited animation; the base clip is untouched.
    pub animation: EditedAnimation,
    /// First frame of the edit interval.
    pub first_frame: i32,
    /// Per edited controller, in request order.
    pub controllers: Vec<ControllerEdit>,
}

impl EditResult {
    /// Fails when keep-keys (without key addition) left a controller with
    /// no key in the interval: its stroke would change nothing. A chain
    /// follow does not use these keys, so only translation edits check.
    pub fn check_kept_keys(&self, rig: &Rig, options: &EditOptions) -> Result<(), TrajectoryError> {
        if !options.keep_existing_keyframes || options.allow_keyframe_addition {
            return Ok(());
        }
        match self
            .controllers
            .iter()
            .find(|c| c.keys.interval_keys.is_empty())
        {
            Some(c) => Err(TrajectoryError::NoKeyToKeep {
                controller: rig.name(c.controller).to_owned(),
                first: self.first_frame,
                last: self.first_frame + c.targets.len() as i32 - 1,
            }),
            None => Ok(()),
        }
    }

    /// Frames in the edit interval.
    pub fn frame_count(&self) -> usize {
        self.controllers.first().map_or(0, |c| c.targets.len())
    }

    /// Each edited controller's per-frame world targets, for the chain
    /// solver (§5.5).
    pub fn effector_targets(&self) -> Vec<crate::tools::fabrik::EffectorTargets> {
        self.controllers
            .iter()
            .map(|c| crate::tools::fabrik::EffectorTargets {
                controller: c.controller,
                targets: c.targets.clone(),
            })
            .collect()
    }

    /// The world targets `(controller, position)` at `frame`, for a chain
    /// solver run frame by frame; empty outside the interval.
    pub fn targets_at(&self, frame: i32) -> Vec<(usize, Vec3)> {
        let k = frame - self.first_frame;
        if k < 0 {
            return Vec::new();
        }
        self.controllers
            .iter()
            .filter_map(|c| c.targets.get(k as usize).map(|&p| (c.controller, p)))
            .collect()
    }

    /// World matrices of the edited animation at `frame` (`base` and
    /// `layers` are the edit's inputs; a `Layer` edit is applied last).
    pub fn sample_world(&self, rig: &Rig, base: &Clip, layers: &[Layer], frame: f32) -> Vec<Mat4> {
        sample_edited(&self.animation, rig, base, layers, frame)
    }
}

fn sample_edited(
    animation: &EditedAnimation,
    rig: &Rig,
    base: &Clip,
    layers: &[Layer],
    frame: f32,
) -> Vec<Mat4> {
    match animation {
        EditedAnimation::Clip(c) => c.sample_layered(rig, layers, frame),
        EditedAnimation::Layer(l) => {
            let mut all = layers.to_vec();
            all.push(l.clone());
            base.sample_layered(rig, &all, frame)
        }
    }
    .world_matrices(rig)
}

/// Checks that `first..=last` is an interval of the frames `clip_range`
/// animates, before any per-frame work (a range from user input may span
/// billions of frames).
fn check_interval(clip_range: (f32, f32), first: i32, last: i32) -> Result<(), TrajectoryError> {
    if first > last {
        return Err(TrajectoryError::IntervalReversed { first, last });
    }
    if first == last {
        return Err(TrajectoryError::SingleFrame { frame: first });
    }
    if (first as f32) < clip_range.0 || (last as f32) > clip_range.1 {
        return Err(TrajectoryError::IntervalOutsideClip {
            first,
            last,
            clip_first: clip_range.0,
            clip_last: clip_range.1,
        });
    }
    Ok(())
}

/// Checks every camera of the track can project (see [`Camera::check`](crate::model::camera::Camera::check)).
fn check_cameras(track: &CameraTrack) -> Result<(), TrajectoryError> {
    for (k, camera) in track.cameras.iter().enumerate() {
        camera.check().map_err(|source| TrajectoryError::Camera {
            frame: track.first_frame + k as i32,
            source,
        })?;
    }
    Ok(())
}

/// Checks the controllers: known, distinct, not separators, not nested.
fn resolve_controllers(rig: &Rig, names: &[String]) -> Result<Vec<usize>, TrajectoryError> {
    if names.is_empty() {
        return Err(TrajectoryError::NoController);
    }
    let mut out: Vec<usize> = Vec::with_capacity(names.len());
    for name in names {
        let i = rig
            .index_of(name)
            .ok_or_else(|| TrajectoryError::UnknownController {
                name: name.clone(),
                hint: rig.hint_for(name),
            })?;
        if out.contains(&i) {
            return Err(TrajectoryError::DuplicateController { name: name.clone() });
        }
        if rig.is_separator(i) {
            return Err(TrajectoryError::SeparatorNotEditable { name: name.clone() });
        }
        out.push(i);
    }
    for &i in &out {
        if let Some(a) = rig.ancestors(i).find(|a| out.contains(a)) {
            return Err(TrajectoryError::NestedControllers {
                controller: rig.name(i).into(),
                ancestor: rig.name(a).into(),
            });
        }
    }
    Ok(out)
}

/// Kernel mode and world axis of controller `c` at one frame.
fn lock_axis(lock: &AxisLock, world: &Mat4) -> (u32, Vec3) {
    let locked = lock.locked();
    let axis = |i: usize| {
        let e = Vec3::AXES[i];
        if lock.local {
            let a = world.col(i).xyz().normalize_or_zero();
            if a == Vec3::ZERO {
                e
            } else {
                a
            }
        } else {
            e
        }
    };
    match locked.iter().filter(|&&l| l).count() {
        0 => (MODE_CAMERA_PLANE, Vec3::ZERO),
        1 => (
            MODE_AXIS_PLANE,
            axis(locked.iter().position(|&l| l).unwrap_or(0)),
        ),
        _ => (
            MODE_AXIS_LINE,
            axis(locked.iter().position(|&l| !l).unwrap_or(0)),
        ),
    }
}

impl<'a> EditPlan<'a> {
    /// Validates `request` against the rig and clip (with `layers` applied
    /// on top of the clip) and builds the kernel batch.
    pub fn new(
        rig: &'a Rig,
        clip: &'a Clip,
        layers: &'a [Layer],
        request: &EditRequest,
    ) -> Result<Self, TrajectoryError> {
        Ok(Self {
            rig,
            clip,
            layers,
            setup: EditSetup::new(rig, clip, layers, request)?,
        })
    }

    /// The setup behind the plan.
    pub fn setup(&self) -> &EditSetup {
        &self.setup
    }

    /// Builds the keys from the kernel's outputs (one per item, from any
    /// backend) and writes the edited animation.
    pub fn finish(&self, outputs: &[UnprojectOut]) -> Result<EditResult, TrajectoryError> {
        self.setup.finish(self.rig, self.clip, self.layers, outputs)
    }
}

impl std::ops::Deref for EditPlan<'_> {
    type Target = EditSetup;
    fn deref(&self) -> &EditSetup {
        &self.setup
    }
}

/// The interval a request covers: in record mode the recorded frames of
/// its stroke, else its own (or from the current frame).
fn request_interval(request: &EditRequest, stroke: &Stroke) -> Result<(i32, i32), TrajectoryError> {
    if request.options.record_trajectory {
        let samples = stroke.samples();
        let frame = |index: usize| {
            samples[index]
                .frame
                .ok_or(TrajectoryError::RecordFrameMissing { index })
        };
        Ok((frame(0)?, frame(samples.len() - 1)?))
    } else if request.options.start_at_current_frame {
        Ok((request.current_frame, request.last_frame))
    } else {
        Ok((request.first_frame, request.last_frame))
    }
}

impl EditSetup {
    /// Validates `request` against the rig and clip (with `layers` applied
    /// on top of the clip) and builds the kernel batch for its stroke.
    pub fn new(
        rig: &Rig,
        clip: &Clip,
        layers: &[Layer],
        request: &EditRequest,
    ) -> Result<Self, TrajectoryError> {
        let stroke = Stroke::new(request.stroke.clone())?;
        let options = request.options;
        let tol = options.rdp_tolerance;
        if !(0.0..=100.0).contains(&tol) {
            return Err(TrajectoryError::InvalidTolerance { value: tol });
        }
        if options.lock.locked().iter().all(|&l| l) {
            return Err(TrajectoryError::AllAxesLocked);
        }
        let controllers = resolve_controllers(rig, &request.controllers)?;
        let clip_range = clip.frame_range().ok_or(TrajectoryError::EmptyClip)?;

        let (first, last) = request_interval(request, &stroke)?;
        check_interval(clip_range, first, last)?;
        check_cameras(&request.camera)?;
        let n = (last - first + 1) as usize;

        if let Space::Local { relative_to } = &request.space {
            if let Some(r) = rig.index_of(relative_to) {
                let moved = controllers
                    .iter()
                    .any(|&c| c == r || rig.ancestors(r).any(|a| a == c));
                if moved {
                    return Err(TrajectoryError::ReferenceEdited {
                        name: relative_to.clone(),
                    });
                }
            }
        }

        let reference = request.current_frame;
        let poses: Vec<_> = (first..=last)
            .map(|f| clip.sample_layered(rig, layers, f as f32))
            .collect();
        let world: Vec<Vec<Mat4>> = poses.iter().map(|p| p.world_matrices(rig)).collect();
        let world_ref = clip
            .sample_layered(rig, layers, reference as f32)
            .world_matrices(rig);
        let rows = space::space_frames(
            rig,
            &request.space,
            &request.camera,
            first,
            reference,
            &world,
            &world_ref,
        )?;

        let old_trails: Vec<Trail> = controllers
            .iter()
            .map(|&c| {
                let p: Vec<Vec3> = world.iter().map(|w| w[c].w_axis.xyz()).collect();
                space::trail(&rows, first, &p)
            })
            .collect();
        let mut items = Vec::with_capacity(n * controllers.len());
        let mut offsets = Vec::with_capacity(n * controllers.len());
        for (ci, &c) in controllers.iter().enumerate() {
            for (k, w) in world.iter().enumerate() {
                let parent = rig.parent(c).map_or(rig.root_parent(), |p| w[p]);
                let (mode, axis) = lock_axis(&options.lock, &w[c]);
                let (own, lead) = (&old_trails[ci].points[k], &old_trails[0].points[k]);
                offsets.push(if own.flags == 0 && lead.flags == 0 {
                    Vec2::from(own.pixel) - Vec2::from(lead.pixel)
                } else {
                    Vec2::ZERO
                });
                items.push(UnprojectItem {
                    parent_inv: parent.inverse(),
                    position: w[c].w_axis.xyz().to_array(),
                    frame: k as u32,
                    axis: axis.to_array(),
                    mode,
                    pixel: [0.0; 2],
                    pad: [0; 2],
                });
            }
        }
        let old_local = controllers
            .iter()
            .map(|&c| {
                poses
                    .iter()
                    .map(|p| p.local_of(rig, c).translation)
                    .collect()
            })
            .collect();
        let mut setup = Self {
            options,
            controllers,
            first,
            clip_range,
            rows,
            items,
            old_local,
            old_trails,
            offsets,
            stroke,
            primary: Vec::with_capacity(n),
        };
        setup.place_stroke()?;
        Ok(setup)
    }

    /// Gives the edit a new stroke: only the items' pixels change. Fails
    /// on a stroke [`Stroke::new`] refuses, and in record mode on one whose
    /// recorded frames are not this setup's interval (a new interval needs
    /// a new setup); the setup then keeps no stroke until one succeeds.
    /// Allocates nothing once the stroke storage is large enough.
    pub fn restroke(&mut self, samples: &[StrokeSample]) -> Result<(), TrajectoryError> {
        self.stroke.refill(samples)?;
        self.place_stroke()
    }

    /// The edited controllers, in request order.
    pub fn controllers(&self) -> &[usize] {
        &self.controllers
    }

    /// The interval a request would give this setup, to tell whether
    /// [`EditSetup::restroke`] can take its stroke.
    pub fn interval(&self) -> (i32, i32) {
        (self.first, self.first + self.rows.len() as i32 - 1)
    }

    /// Spreads the stroke over the frames and writes the items' pixels.
    fn place_stroke(&mut self) -> Result<(), TrajectoryError> {
        let n = self.rows.len();
        let timing = self.options.timing();
        timing::frame_points_into(&self.stroke, timing, n, &mut self.primary)?;
        if timing == Timing::Record {
            let recorded = self.stroke.samples()[0].frame;
            if recorded != Some(self.first) || self.primary.len() != n {
                self.primary.clear();
                return Err(TrajectoryError::RecordIntervalChanged {
                    first: self.first,
                    last: self.first + n as i32 - 1,
                });
            }
        }
        for (k, (item, offset)) in self.items.iter_mut().zip(&self.offsets).enumerate() {
            item.pixel = (self.primary[k % n] + *offset).to_array();
        }
        Ok(())
    }

    /// Push constants of the batch.
    pub fn params(&self) -> UnprojectParams {
        UnprojectParams {
            frame_count: self.rows.len() as u32,
            pad: [0; 3],
        }
    }

    /// The frame table (binding 0).
    pub fn table(&self) -> &[UnprojectFrame] {
        &self.rows
    }

    /// The items, controller-major: item `c · frames + k` is controller `c`
    /// at frame `first + k`.
    pub fn items(&self) -> &[UnprojectItem] {
        &self.items
    }

    /// First frame of the interval.
    pub fn first_frame(&self) -> i32 {
        self.first
    }

    /// The edit's annex A.2 options.
    pub fn options(&self) -> &EditOptions {
        &self.options
    }

    /// Frames in the interval.
    pub fn frame_count(&self) -> usize {
        self.rows.len()
    }

    /// Runs kernel 1 through `runner`: one output per item.
    pub fn run<R: Runner>(&self, runner: &mut R) -> Result<Vec<UnprojectOut>, TrajectoryError> {
        let mut out = vec![UnprojectOut::default(); self.items.len()];
        runner.run::<Unproject>(&self.params(), &self.rows, &self.items, &mut out)?;
        Ok(out)
    }

    /// Builds the keys from the kernel's outputs (one per item, from any
    /// backend) and writes the edited animation; `rig`, `clip` and
    /// `layers` are the ones the setup was built for.
    pub fn finish(
        &self,
        rig: &Rig,
        clip: &Clip,
        layers: &[Layer],
        outputs: &[UnprojectOut],
    ) -> Result<EditResult, TrajectoryError> {
        if outputs.len() != self.items.len() {
            return Err(TrajectoryError::OutputCount {
                expected: self.items.len(),
                got: outputs.len(),
            });
        }
        let n = self.frame_count();
        let mode = if self.options.keep_existing_keyframes {
            KeyMode::KeepKeys {
                add: self.options.allow_keyframe_addition,
            }
        } else {
            KeyMode::Rdp
        };
        let mut new_clip = clip.clone();
        let mut layer = Layer::new("trajectory");
        let mut rebuilt = Vec::with_capacity(self.controllers.len());
        for (ci, &c) in self.controllers.iter().enumerate() {
            let outs = &outputs[ci * n..(ci + 1) * n];
            let constraints: Vec<Vec3> = outs.iter().map(|o| Vec3::from(o.local)).collect();
            let rest = rig.rest(c).translation;
            let base = clip.track(c).map(|t| &t.translation);
            let base_ch: [OldChannel<'_>; 3] =
                std::array::from_fn(|a| match base.and_then(|b| b[a].as_ref()) {
                    Some(curve) => OldChannel::Curve(curve),
                    None => OldChannel::Constant(rest[a]),
                });
            let existing = keys::union_key_frames(&base_ch);
            let (old_ch, targets): ([OldChannel<'_>; 3], Vec<Vec3>) = match self.options.output {
                EditOutput::NewClip => {
                    let t = (0..n)
                        .map(|k| {
                            let f = (self.first + k as i32) as f32;
                            let base_v = Vec3::from_array(base_ch.map(|ch| ch.eval(f)));
                            base_v + constraints[k] - self.old_local[ci][k]
                        })
                        .collect();
                    (base_ch, t)
                }
                EditOutput::Layer => (
                    [OldChannel::Constant(0.0); 3],
                    (0..n)
                        .map(|k| constraints[k] - self.old_local[ci][k])
                        .collect(),
                ),
            };
            let keys = keys::rebuild(
                old_ch,
                &existing,
                self.first,
                &targets,
                self.clip_range,
                mode,
                self.options.rdp_tolerance,
            )?;
            let [x, y, z] = keys.curves.clone();
            let translation = [Some(x), Some(y), Some(z)];
            match self.options.output {
                EditOutput::NewClip => new_clip.track_mut(c).translation = translation,
                EditOutput::Layer => layer.track_mut(c).translation = translation,
            }
            rebuilt.push((c, outs, constraints, keys));
        }
        let animation = match self.options.output {
            EditOutput::NewClip => EditedAnimation::Clip(new_clip),
            EditOutput::Layer => EditedAnimation::Layer(layer),
        };
        let new_world: Vec<Vec<Mat4>> = (0..n)
            .map(|k| {
                let f = (self.first + k as i32) as f32;
                sample_edited(&animation, rig, clip, layers, f)
            })
            .collect();
        let controllers = rebuilt
            .into_iter()
            .enumerate()
            .map(|(ci, (c, outs, constraints, keys))| {
                let p: Vec<Vec3> = new_world.iter().map(|w| w[c].w_axis.xyz()).collect();
                ControllerEdit {
                    controller: c,
                    targets: outs.iter().map(|o| Vec3::from(o.world)).collect(),
                    constraints,
                    flags: outs.iter().map(|o| o.flags).collect(),
                    old_trail: self.old_trails[ci].clone(),
                    stroke: self.items[ci * n..(ci + 1) * n]
                        .iter()
                        .map(|i| Vec2::from(i.pixel))
                        .collect(),
                    new_trail: space::trail(&self.rows, self.first, &p),
                    keys,
                }
            })
            .collect();
        Ok(EditResult {
            animation,
            first_frame: self.first,
            controllers,
        })
    }
}

/// Validates, unprojects through `runner` and builds the keys: one whole
/// translation edit (the controllers move alone).
pub fn edit<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    clip: &Clip,
    layers: &[Layer],
    request: &EditRequest,
) -> Result<EditResult, TrajectoryError> {
    let plan = EditPlan::new(rig, clip, layers, request)?;
    let out = plan.run(runner)?;
    let result = plan.finish(&out)?;
    result.check_kept_keys(rig, &request.options)?;
    Ok(result)
}

/// A trajectory edit whose controllers' chains followed them (§5.5).
#[derive(Clone, Debug, PartialEq)]
pub struct FollowedEdit {
    /// The translation edit: per-frame targets, strokes, trails.
    pub edit: EditResult,
    /// The chains' solve: the base clip with their rotations re-keyed.
    pub follow: FollowResult,
}

/// The whole §5.5 path: the stroke is unprojected into per-frame targets
/// (kernel 1), the edited FK ends' chains are placed by FABRIK at every
/// frame (kernel 2, all ends in one chain tree), the solved positions
/// become parent rotations and those are reduced to keys. The ends'
/// translations are left as they were, so every bone keeps its length.
/// `request.options.output` must be a new clip (a layer of rotation keys
/// is not offered).
pub fn edit_following<R: Runner>(
    runner: &mut R,
    rig: &Rig,
    clip: &Clip,
    layers: &[Layer],
    request: &EditRequest,
    follow: &FollowOptions,
) -> Result<FollowedEdit, TrajectoryError> {
    if request.options.output == EditOutput::Layer {
        return Err(TrajectoryError::FollowNeedsClip);
    }
    let edit = edit(runner, rig, clip, layers, request)?;
    let plan = FollowPlan::new(rig, clip, layers, &edit, follow)?;
    let solved = plan.run(runner)?;
    let follow = plan.finish(&solved)?;
    Ok(FollowedEdit { edit, follow })
}
