//! A resident editing session for hosts that scrub (DCC plugins, game
//! editors): opened once with its runner warm, holding several
//! characters, answering every pen move and every scrubbed frame without
//! rebuilding anything.
//!
//! - [`Session::load_path`] / [`Session::load_bytes`] add a character (a
//!   glTF or BVH scene and one of its animations);
//! - [`Session::preview_trajectory`] solves a trajectory edit over its
//!   interval (unprojection, FABRIK follow) for the current stroke; a new
//!   stroke for the same edit re-runs only the kernels (see [`preview`]),
//!   and a frame's rotations are formed when it is posed. Keys are not
//!   reduced yet;
//! - [`Session::pose_at`] writes the world matrix of every controller at a
//!   frame into the caller's buffer: the preview's pose inside its
//!   interval, the committed clip elsewhere;
//! - [`Session::commit`] reduces the preview to keys in the character's
//!   clip (the same keys `croquis trajectory` writes), [`Session::undo`] /
//!   [`Session::redo`] walk the edit stack, [`Session::export`] writes the
//!   character through [`crate::export`];
//! - [`Session::pose_by_stroke`] keys a line-of-action pose (report §2)
//!   as one edit of the stack; [`Session::pose_line`] does the same with
//!   pins and IK constraints, and further lines at the same frame keep
//!   what the earlier ones posed (§8) until [`Session::end_lines`]; [`Session::select`] tells which character
//!   (or ghost) and bodyline a stroke means (§3, §6);
//! - [`Session::commit_with_contacts`] makes a trajectory edit with
//!   contacts held between characters (§3.3, docs/contacts.md) and commits
//!   every character it moved.
//!
//! Steady state allocates nothing: a preview of an edit already set up and
//! `pose_at` reuse the storage of the call before (checked by a counting
//! allocator in the tests, on the CPU route; a Vulkan run's driver calls
//! may allocate).
//!
//! Threads: a `Session` is `Send` when its runner is (the [`Engine`] is),
//! so it can live on a host's editing thread; it is not shared. A render
//! thread reads a [`Snapshot`] instead: the committed rig and clip behind
//! `Arc`s, `Send + Sync`, posed without the session.

mod contacts;
mod error;
mod keys;
pub mod preview;

pub use contacts::{ContactCommit, PoseContactCommit};
pub use error::SessionError;
pub use keys::{Channel, EditedChannels, LocalKeys};
pub use preview::PreviewInfo;

use crate::batch::spec::{SpecFiles, TrajectorySpec};
use crate::export::{self, ExportOptions, Exported};
use crate::import::{self, ImportOptions, ImportedScene};
use crate::model::camera::Camera;
use crate::model::clip::Clip;
use crate::model::pose::Pose;
use crate::model::rig::Rig;
use crate::model::stroke::Stroke;
use crate::tools::bodyline::EndSet;
use crate::tools::ghost::{instances, ScreenSpaceOffset};
use crate::tools::hold::Holds;
use crate::tools::pose_steps::{PoseSteps, Step};
use crate::tools::select::{pick, Pick, Scene, SceneCharacter};
use crate::tools::sketch_pose::SketchOptions;
use crate::tools::trajectory::{EditRequest, FollowOptions};
use crate::{Engine, EngineOptions};
use croquis_reference::kernel::Runner;
use glam::{Mat4, Vec2};
use preview::Preview;
use std::path::Path;
use std::sync::Arc;

/// Most edits the undo stack keeps per character; older ones are dropped.
pub const MAX_UNDO: usize = 64;

/// What a scene's bytes are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// Binary glTF, or a `.gltf` whose buffers are embedded.
    Gltf,
    /// BVH text.
    Bvh,
}

/// One loaded character: its scene, the clip being edited, its edits.
#[derive(Debug)]
struct Character {
    scene: ImportedScene,
    rig: Arc<Rig>,
    /// Index of the edited animation in the scene (what export replaces).
    source_clip: usize,
    clip: Arc<Clip>,
    undo: Vec<Arc<Clip>>,
    redo: Vec<Arc<Clip>>,
}

/// A trajectory edit as a host describes it: the request (with the
/// current stroke) and, when the edited FK ends carry their chains, the
/// follow options ([`Session::trajectory_edit`] builds both from the
/// batch manifest's description).
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryEdit {
    /// The tool request; its stroke changes on every pen move.
    pub request: EditRequest,
    /// `Some` for the chain follow (§5.5), `None` for a translation edit.
    pub follow: Option<FollowOptions>,
}

/// The committed state of one character, for another thread to pose.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// The rig.
    pub rig: Arc<Rig>,
    /// The committed clip.
    pub clip: Arc<Clip>,
}

impl Snapshot {
    /// World matrices of every controller at `frame` into `world` (one
    /// per controller), using `pose` as storage.
    pub fn pose_at(
        &self,
        frame: f32,
        pose: &mut Pose,
        world: &mut [Mat4],
    ) -> Result<(), SessionError> {
        check_frame(frame)?;
        check_len(&self.rig, world.len())?;
        clip_pose(&self.rig, &self.clip, frame, pose, world);
        Ok(())
    }
}

/// The committed clip's world matrices at `frame`, `pose` as storage.
fn clip_pose(rig: &Rig, clip: &Clip, frame: f32, pose: &mut Pose, world: &mut [Mat4]) {
    clip.sample_layered_into(rig, &[], frame, pose);
    pose.world_matrices_into(rig, world);
}

/// A resident editing session over runner `R` (the [`Engine`] by default).
pub struct Session<R: Runner = Engine> {
    runner: R,
    characters: Vec<Character>,
    preview: Option<Preview>,
    /// Storage `pose_at` reuses.
    scratch: Pose,
    setups: u64,
    /// The multi-line pose in progress: (character, frame, its steps).
    lines: Option<(usize, f32, PoseSteps)>,
}

impl Session<Engine> {
    /// A session over an engine opened with `options` (device and
    /// pipelines warm; the CPU when no device opens under `Auto`).
    pub fn open(options: &EngineOptions) -> Result<Self, SessionError> {
        Ok(Self::new(Engine::new(options)?))
    }
}

impl<R: Runner> Session<R> {
    /// A session over `runner`.
    pub fn new(runner: R) -> Self {
        Self {
            runner,
            characters: Vec::new(),
            preview: None,
            lines: None,
            scratch: Pose { local: Vec::new() },
            setups: 0,
        }
    }

    /// The runner (e.g. the engine, to read where steps ran).
    pub fn runner_mut(&mut self) -> &mut R {
        &mut self.runner
    }

    /// Adds the character of a `.glb`, `.gltf` or `.bvh` file, editing its
    /// animation `clip`; returns its handle.
    pub fn load_path(&mut self, path: &Path, clip: usize) -> Result<usize, SessionError> {
        self.load_path_with(path, clip, &ImportOptions::default())
    }

    /// [`Self::load_path`] with import options (a Z-up file's `up`).
    pub fn load_path_with(
        &mut self,
        path: &Path,
        clip: usize,
        options: &ImportOptions,
    ) -> Result<usize, SessionError> {
        let scene = import::load(path, options)?;
        self.add(scene, clip)
    }

    /// Adds the character of a scene held in memory (`name` names it in
    /// messages); returns its handle.
    pub fn load_bytes(
        &mut self,
        bytes: &[u8],
        format: SceneFormat,
        name: &str,
        clip: usize,
    ) -> Result<usize, SessionError> {
        let scene = match format {
            SceneFormat::Gltf => import::gltf::from_slice(bytes, &ImportOptions::default())?,
            SceneFormat::Bvh => {
                let text = std::str::from_utf8(bytes).map_err(|e| {
                    crate::model::error::ModelError::Bvh {
                        line: 1,
                        message: format!("{name}: not UTF-8 text ({e})"),
                    }
                })?;
                import::bvh::parse(text, name)?
            }
        };
        self.add(scene, clip)
    }

    /// Adds a scene built in code or imported already.
    pub fn add(&mut self, scene: ImportedScene, clip: usize) -> Result<usize, SessionError> {
        let edited = scene
            .clips
            .get(clip)
            .cloned()
            .ok_or(SessionError::NoSuchClip {
                index: clip,
                clips: scene.clips.len(),
            })?;
        scene.check_editable(clip)?;
        self.characters.push(Character {
            rig: Arc::new(scene.rig.clone()),
            scene,
            source_clip: clip,
            clip: Arc::new(edited),
            undo: Vec::new(),
            redo: Vec::new(),
        });
        Ok(self.characters.len() - 1)
    }

    /// Puts a new scene in place of a character (a host re-reading its
    /// armature after the user changed it): the handle stays, its edit
    /// stack and any preview of it are dropped.
    pub fn replace(
        &mut self,
        character: usize,
        scene: ImportedScene,
        clip: usize,
    ) -> Result<(), SessionError> {
        self.character(character)?;
        self.add(scene, clip)?;
        self.lines = None;
        if let Some(new) = self.characters.pop() {
            if let Some(slot) = self.characters.get_mut(character) {
                *slot = new;
            }
        }
        if self
            .preview
            .as_ref()
            .is_some_and(|p| p.character == character)
        {
            self.preview = None;
        }
        Ok(())
    }

    /// How many edit setups previews have built: a moved stroke builds
    /// none, a new edit (interval, controllers, camera, options) one.
    pub fn setups(&self) -> u64 {
        self.setups
    }

    /// Characters loaded.
    pub fn len(&self) -> usize {
        self.characters.len()
    }

    /// Whether no character is loaded.
    pub fn is_empty(&self) -> bool {
        self.characters.is_empty()
    }

    fn character(&self, index: usize) -> Result<&Character, SessionError> {
        self.characters
            .get(index)
            .ok_or(SessionError::UnknownCharacter {
                index,
                count: self.characters.len(),
            })
    }

    /// The rig of a character.
    pub fn rig(&self, character: usize) -> Result<&Rig, SessionError> {
        Ok(&self.character(character)?.rig)
    }

    /// The committed clip of a character.
    pub fn clip(&self, character: usize) -> Result<&Clip, SessionError> {
        Ok(&self.character(character)?.clip)
    }

    /// The committed state of a character, for a render thread.
    pub fn snapshot(&self, character: usize) -> Result<Snapshot, SessionError> {
        let c = self.character(character)?;
        Ok(Snapshot {
            rig: c.rig.clone(),
            clip: c.clip.clone(),
        })
    }

    /// The edit a batch manifest's trajectory entry describes (its
    /// `stroke` and `offset` are ignored: the host draws the stroke), on
    /// the character's committed clip; `camera` is the host's view (`None`:
    /// a camera framing the clip, as the CLI's default).
    pub fn trajectory_edit(
        &self,
        character: usize,
        spec: &TrajectorySpec,
        camera: Option<Camera>,
    ) -> Result<TrajectoryEdit, SessionError> {
        let c = self.character(character)?;
        let files = SpecFiles {
            stroke: Some(Vec::new()),
            camera,
        };
        let (request, follow) = spec
            .request(&c.rig, &c.clip, &files)
            .map_err(SessionError::Setup)?;
        Ok(TrajectoryEdit { request, follow })
    }

    /// Solves `edit` on a character for its current stroke. The same edit
    /// with a new stroke re-runs only the kernels and the poses; another
    /// edit (or character) is set up first. On an error the preview is
    /// dropped and `pose_at` shows the committed clip.
    pub fn preview_trajectory(
        &mut self,
        character: usize,
        edit: &TrajectoryEdit,
    ) -> Result<PreviewInfo, SessionError> {
        let follow = edit.follow.as_ref();
        let warm = match self.preview.take() {
            Some(p) if p.fits(character, &edit.request, follow) => p,
            _ => {
                let c = self.character(character)?;
                let p = Preview::new(character, &c.rig, &c.clip, &edit.request, follow)?;
                self.setups += 1;
                p
            }
        };
        let preview = self.preview.insert(warm);
        let ran = preview.run(&mut self.runner, &edit.request.stroke);
        if ran.is_err() {
            self.preview = None;
        }
        ran
    }

    /// Drops the preview (a host's "cancel"); `pose_at` shows the clip.
    pub fn cancel_preview(&mut self) {
        self.preview = None;
    }

    /// World matrices of every controller of a character at `frame` into
    /// `world` (exactly one per controller, column-major glam matrices):
    /// the preview's pose at the nearest whole frame of its interval, the
    /// committed clip's elsewhere.
    pub fn pose_at(
        &mut self,
        character: usize,
        frame: f32,
        world: &mut [Mat4],
    ) -> Result<(), SessionError> {
        check_frame(frame)?;
        let c = self
            .characters
            .get(character)
            .ok_or(SessionError::UnknownCharacter {
                index: character,
                count: self.characters.len(),
            })?;
        check_len(&c.rig, world.len())?;
        let shown = match &mut self.preview {
            Some(p) if p.character == character => p.pose_into(&c.rig, frame, &mut self.scratch),
            _ => false,
        };
        if shown {
            self.scratch.world_matrices_into(&c.rig, world);
        } else {
            clip_pose(&c.rig, &c.clip, frame, &mut self.scratch, world);
        }
        Ok(())
    }

    /// Writes the preview into its character's clip with its keys reduced
    /// (the committed clip is the one `croquis trajectory` writes for the
    /// same edit); the previous clip goes on the undo stack.
    pub fn commit(&mut self) -> Result<usize, SessionError> {
        let preview = self.preview.as_ref().ok_or(SessionError::NothingToCommit)?;
        let character = preview.character;
        let c = self.character(character)?;
        let edited = preview.commit(&c.rig, &c.clip)?;
        self.push_edit(character, edited);
        Ok(character)
    }

    /// Keys a line-of-action pose (report §2: the stroke's ends choose the
    /// bodyline, the stroke poses it) at `frame` of a character, seen by
    /// `camera`, as one edit of the stack.
    pub fn pose_by_stroke(
        &mut self,
        character: usize,
        frame: f32,
        camera: &Camera,
        points: &[Vec2],
        options: &SketchOptions,
    ) -> Result<usize, SessionError> {
        Ok(self
            .pose_line(character, frame, camera, points, options, &Holds::default())?
            .0)
    }

    /// Keys the pose a line of action draws at `frame` of a character
    /// (bodyline chosen by the stroke's ends), with `holds` kept in place,
    /// as one edit; returns the channels keyed and what the line did. A
    /// further line on the same character and frame continues the pose:
    /// what earlier lines posed stays posed ([`PoseSteps`]); any other
    /// edit, undo, redo or [`Session::end_lines`] starts afresh.
    pub fn pose_line(
        &mut self,
        character: usize,
        frame: f32,
        camera: &Camera,
        points: &[Vec2],
        options: &SketchOptions,
        holds: &Holds,
    ) -> Result<(usize, Step), SessionError> {
        check_frame(frame)?;
        let c = self.character(character)?;
        let (rig, mut clip) = (c.rig.clone(), Clip::clone(&c.clip));
        let mut steps = match self.lines.take() {
            Some((ch, f, steps)) if ch == character && f == frame => steps,
            _ => PoseSteps::new(clip.sample(&rig, frame)),
        };
        let step = steps.step(&mut self.runner, &rig, camera, points, None, options, holds)?;
        let keyed = clip.key_pose(&rig, frame, steps.pose())?;
        self.push_edit(character, clip);
        self.lines = Some((character, frame, steps));
        Ok((keyed, step))
    }

    /// Ends the multi-line pose: the next line starts from the clip.
    pub fn end_lines(&mut self) {
        self.lines = None;
    }

    /// Which loaded character, and which bodyline, a stroke drawn at
    /// `frame` through `camera` means (report §3.1): every character is
    /// scored at once (kernel 3). Each character's poses at `ghosts` are
    /// candidates too, drawn with `offset` (§6; e.g. its key frames,
    /// [`crate::tools::ghost::keyframes`]), and [`Pick::ghost`] says which
    /// one won (0: the current frame, then `ghosts` in order).
    pub fn select(
        &mut self,
        frame: f32,
        camera: &Camera,
        points: &[Vec2],
        ends: EndSet,
        ghosts: &[f32],
        offset: ScreenSpaceOffset,
    ) -> Result<Pick, SessionError> {
        check_frame(frame)?;
        let stroke =
            Stroke::from_points(points).map_err(crate::tools::bodyline::SelectError::from)?;
        let characters = self
            .characters
            .iter()
            .enumerate()
            .map(|(i, c)| SceneCharacter {
                name: format!("character {i}"),
                rig: Rig::clone(&c.rig),
                instances: instances(&c.rig, &c.clip, frame, ghosts, offset),
            })
            .collect();
        let scene = Scene {
            camera: *camera,
            characters,
        };
        Ok(pick(&mut self.runner, &scene, &stroke, ends)?)
    }

    fn push_edit(&mut self, character: usize, clip: Clip) {
        self.preview = None;
        self.lines = None;
        if let Some(c) = self.characters.get_mut(character) {
            let old = std::mem::replace(&mut c.clip, Arc::new(clip));
            c.undo.push(old);
            if c.undo.len() > MAX_UNDO {
                c.undo.remove(0);
            }
            c.redo.clear();
        }
    }

    /// Takes back a character's last edit; false when there is none.
    pub fn undo(&mut self, character: usize) -> Result<bool, SessionError> {
        self.step(character, true)
    }

    /// Redoes the last edit taken back; false when there is none.
    pub fn redo(&mut self, character: usize) -> Result<bool, SessionError> {
        self.step(character, false)
    }

    fn step(&mut self, character: usize, back: bool) -> Result<bool, SessionError> {
        self.character(character)?;
        let Some(c) = self.characters.get_mut(character) else {
            return Ok(false);
        };
        let (from, to) = if back {
            (&mut c.undo, &mut c.redo)
        } else {
            (&mut c.redo, &mut c.undo)
        };
        let Some(clip) = from.pop() else {
            return Ok(false);
        };
        to.push(std::mem::replace(&mut c.clip, clip));
        self.lines = None;
        if self
            .preview
            .as_ref()
            .is_some_and(|p| p.character == character)
        {
            self.preview = None;
        }
        Ok(true)
    }

    /// Writes a character's committed clip into a new file (never over an
    /// existing one) through [`export::write`]: into its source file's
    /// document (glTF) or channel layout (BVH) where it has one.
    pub fn export(
        &self,
        character: usize,
        path: &Path,
        options: &ExportOptions,
    ) -> Result<Exported, SessionError> {
        let c = self.character(character)?;
        let options = ExportOptions {
            source_clip: c.source_clip,
            ..options.clone()
        };
        Ok(export::write(&c.scene, &c.clip, &[], &options, path)?)
    }
}

fn check_frame(frame: f32) -> Result<(), SessionError> {
    if frame.is_finite() {
        Ok(())
    } else {
        Err(SessionError::Frame(frame))
    }
}

fn check_len(rig: &Rig, got: usize) -> Result<(), SessionError> {
    if got == rig.len() {
        Ok(())
    } else {
        Err(SessionError::BufferSize {
            expected: rig.len(),
            got,
        })
    }
}
