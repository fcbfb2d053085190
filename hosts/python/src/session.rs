//! `croquis.Session`: the engine's host session ([`croquis_engine::session`])
//! for Python. Solves run with the GIL released; the session is behind a
//! mutex, so a second Python thread waits rather than racing it.

use crate::arrays::{
    array, matrix, matrix_rows, points, rows, transform_row, transforms, Array, Floats,
};
use crate::camera::Camera;
use crate::errors::{argument, session as session_error, CroquisError};
use croquis_engine::batch::spec::{PoseSpec, TrajectorySpec, VIEWPORT};
use croquis_engine::export::{AnimationSlot, ExportOptions, Format};
use croquis_engine::import::samples::SampledSkeleton;
use croquis_engine::import::{ImportOptions, ImportedScene};
use croquis_engine::model::camera::framing_camera;
use croquis_engine::model::stroke::StrokeSample;
use croquis_engine::session::{self, Channel, SceneFormat, TrajectoryEdit};
use croquis_engine::tools::bodyline::EndSet;
use croquis_engine::tools::ghost::ScreenSpaceOffset;
use croquis_engine::tools::hold::Holds;
use croquis_engine::EngineOptions;
use glam::{Mat4, Vec2};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// Seconds between stroke samples given without times (60 Hz, a pen's
/// usual rate).
const SAMPLE_PERIOD: f32 = 1.0 / 60.0;

struct Inner {
    session: session::Session,
    world: Vec<Mat4>,
}

/// A resident editing session: characters, their edit stacks, the warm
/// runner (see docs/python.md).
#[pyclass(module = "croquis")]
pub(crate) struct Session {
    inner: Mutex<Inner>,
}

/// A trajectory edit set up on one character; `Session.preview` gives it
/// each new stroke.
#[pyclass(module = "croquis")]
pub(crate) struct Edit {
    character: usize,
    inner: TrajectoryEdit,
}

impl Session {
    /// The session; `&mut self` (PyO3's exclusive borrow) means no other
    /// thread is inside it, so the mutex is never waited on: it only makes
    /// the class `Sync`. A second thread calling in meanwhile gets
    /// PyO3's "already borrowed" error rather than a deadlock.
    fn inner(&mut self) -> PyResult<&mut Inner> {
        self.inner
            .get_mut()
            .map_err(|_| CroquisError::new_err("the session was poisoned by an earlier panic"))
    }
}

#[pymethods]
impl Edit {
    /// The character edited.
    #[getter]
    fn character(&self) -> usize {
        self.character
    }

    /// First frame of the interval.
    #[getter]
    fn first(&self) -> i32 {
        self.inner.request.first_frame
    }

    /// Last frame of the interval.
    #[getter]
    fn last(&self) -> i32 {
        self.inner.request.last_frame
    }

    /// Controllers whose trail is redrawn (the stroke is the first one's).
    #[getter]
    fn controllers(&self) -> Vec<String> {
        self.inner.request.controllers.clone()
    }

    /// Whether the edited ends carry their chains by FABRIK.
    #[getter]
    fn follow(&self) -> bool {
        self.inner.follow.is_some()
    }
}

#[pymethods]
impl Session {
    /// Opens a session; `backend` is `auto`, `cpu`, `cpu-seq`,
    /// `cpu-rayon` or `vulkan` (default: `CROQUIS_BACKEND`, else auto).
    #[new]
    #[pyo3(signature = (backend = None))]
    fn new(py: Python<'_>, backend: Option<&str>) -> PyResult<Self> {
        let mut options = EngineOptions::from_env()
            .map_err(|e| session_error(session::SessionError::Engine(e)))?;
        if let Some(name) = backend {
            options.backend = name.parse().map_err(argument)?;
        }
        let session = py
            .detach(|| session::Session::open(&options))
            .map_err(session_error)?;
        Ok(Self {
            inner: Mutex::new(Inner {
                session,
                world: Vec::new(),
            }),
        })
    }

    /// Messages the Khronos validation layer reported since the last call
    /// (with `CROQUIS_VALIDATION=1`); empty on a clean run or the CPU.
    fn take_validation_messages(&mut self) -> PyResult<Vec<String>> {
        Ok(self
            .inner()?
            .session
            .runner_mut()
            .take_validation_messages())
    }

    /// Characters loaded.
    fn __len__(&mut self) -> PyResult<usize> {
        Ok(self.inner()?.session.len())
    }

    /// Loads a glTF (`.glb`, `.gltf`) or BVH file's animation `clip`
    /// (`up`: the file's up axis, `"y"` or `"z"`); returns the
    /// character's handle.
    #[pyo3(signature = (path, clip = 0, up = "y"))]
    fn load_path(
        &mut self,
        py: Python<'_>,
        path: PathBuf,
        clip: usize,
        up: &str,
    ) -> PyResult<usize> {
        let options = ImportOptions {
            up: up.parse().map_err(argument)?,
            ..ImportOptions::default()
        };
        let inner = self.inner()?;
        py.detach(|| inner.session.load_path_with(&path, clip, &options))
            .map_err(session_error)
    }

    /// Loads a scene from bytes; `format` is `gltf` (binary or embedded)
    /// or `bvh`.
    #[pyo3(signature = (data, format, name = "scene", clip = 0))]
    fn load_bytes(
        &mut self,
        data: &[u8],
        format: &str,
        name: &str,
        clip: usize,
    ) -> PyResult<usize> {
        let format = match format {
            "gltf" | "glb" => SceneFormat::Gltf,
            "bvh" => SceneFormat::Bvh,
            other => return Err(argument(format!("format `{other}` is not gltf or bvh"))),
        };
        self.inner()?
            .session
            .load_bytes(data, format, name, clip)
            .map_err(session_error)
    }

    /// Adds a host's skeleton sampled once per frame: `parents[i]` is the
    /// index of `names[i]`'s parent (-1 for a root), `rest` is `(n, 10)`
    /// local rest transforms, `locals` is `(frames, n, 10)` local
    /// transforms from `first_frame` on, `root` the 4×4 world matrix above
    /// the roots. Controllers are reordered parents-first: use
    /// `controllers()` for their order in every later call.
    /// With `replace`, the scene takes the place of that character
    /// (its edit stack is dropped) and its handle is returned.
    #[pyo3(signature = (names, parents, rest, locals, first_frame, frame_rate, root = None, name = "action", replace = None))]
    #[allow(clippy::too_many_arguments)]
    fn add_sampled(
        &mut self,
        names: Vec<String>,
        parents: Vec<i64>,
        rest: Floats<'_>,
        locals: Floats<'_>,
        first_frame: f32,
        frame_rate: f32,
        root: Option<Floats<'_>>,
        name: &str,
        replace: Option<usize>,
    ) -> PyResult<usize> {
        let n = names.len();
        let parents = parents
            .iter()
            .map(|&p| match p {
                -1 => Ok(None),
                p => usize::try_from(p)
                    .map(Some)
                    .map_err(|_| argument(format!("parent {p} is neither -1 nor an index"))),
            })
            .collect::<PyResult<Vec<_>>>()?;
        let (rest_n, rest) = rows(&rest, "rest", &[10])?;
        if rest_n != n || parents.len() != n {
            return Err(argument(format!(
                "{n} names, {} parents and {rest_n} rest transforms: one each per controller",
                parents.len()
            )));
        }
        let (_, locals) = rows(&locals, "locals", &[n, 10])?;
        let root = root.map_or(Ok(Mat4::IDENTITY), |m| matrix(&m, "root"))?;
        let (rest, locals) = (transforms(&rest), transforms(&locals));
        let scene = ImportedScene::from_samples(&SampledSkeleton {
            name,
            names: &names,
            parents: &parents,
            rest: &rest,
            first_frame,
            frame_rate,
            locals: &locals,
            root_parent: root,
        })
        .map_err(|e| session_error(e.into()))?;
        let session = &mut self.inner()?.session;
        match replace {
            Some(ch) => session.replace(ch, scene, 0).map(|()| ch),
            None => session.add(scene, 0),
        }
        .map_err(session_error)
    }

    /// Controller names of a character, in the order every array uses.
    fn controllers(&mut self, character: usize) -> PyResult<Vec<String>> {
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        Ok(rig.names().to_vec())
    }

    /// Parent index of each controller (-1 for a root).
    fn parents(&mut self, character: usize) -> PyResult<Vec<i64>> {
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        Ok(rig
            .parents()
            .iter()
            .map(|p| p.map_or(-1, |p| p as i64))
            .collect())
    }

    /// Local rest transforms `(n, 10)`.
    fn rest<'py>(&mut self, py: Python<'py>, character: usize) -> PyResult<Array<'py>> {
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        let values = rig
            .rest_transforms()
            .iter()
            .flat_map(transform_row)
            .collect();
        array(py, values, &[rig.len(), 10])
    }

    /// The 4×4 world matrix above the character's roots.
    fn root<'py>(&mut self, py: Python<'py>, character: usize) -> PyResult<Array<'py>> {
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        array(py, matrix_rows(&rig.root_parent()).to_vec(), &[4, 4])
    }

    /// First and last key frames of the character's clip (None when it
    /// has no keys) and its frame rate.
    fn frame_range(&mut self, character: usize) -> PyResult<(Option<(f32, f32)>, f32)> {
        let inner = self.inner()?;
        let clip = inner.session.clip(character).map_err(session_error)?;
        Ok((clip.frame_range(), clip.frame_rate()))
    }

    /// The camera the CLI draws a character's frames `[first, last]`
    /// through (1280×720, framing the clip over those frames).
    fn framing_camera(&mut self, character: usize, first: i32, last: i32) -> PyResult<Camera> {
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        let clip = inner.session.clip(character).map_err(session_error)?;
        Ok(Camera {
            inner: framing_camera(rig, clip, (first, last), VIEWPORT),
        })
    }

    /// A trajectory edit from a batch manifest's trajectory entry (a dict
    /// or its JSON: `controllers`, `first`, `last`, `space`, `options`,
    /// `follow`, `chain_stop`, ...; docs/batch.md), seen by `camera`
    /// (default: a camera framing the clip, as the CLI's).
    #[pyo3(signature = (character, spec, camera = None))]
    fn trajectory_edit(
        &mut self,
        py: Python<'_>,
        character: usize,
        spec: &Bound<'_, PyAny>,
        camera: Option<Camera>,
    ) -> PyResult<Edit> {
        let json = if let Ok(text) = spec.cast::<PyString>() {
            text.to_str()?.to_owned()
        } else {
            py.import("json")?
                .call_method1("dumps", (spec,))?
                .extract::<String>()?
        };
        let spec: TrajectorySpec =
            serde_json::from_str(&json).map_err(|e| argument(format!("trajectory edit: {e}")))?;
        let inner = self.inner()?;
        let rig = inner.session.rig(character).map_err(session_error)?;
        for c in &spec.controllers {
            rig.require(c).map_err(|e| argument(e.to_string()))?;
        }
        let edit = inner
            .session
            .trajectory_edit(character, &spec, camera.map(|c| c.inner))
            .map_err(session_error)?;
        Ok(Edit {
            character,
            inner: edit,
        })
    }

    /// Solves `edit` for `stroke`: `(n, 2)` pixels, `(n, 3)` with capture
    /// times in seconds, or `(n, 4)` with the frame that was playing
    /// (record mode; NaN for none). Returns `{first_frame, frames,
    /// max_end_error}`; `pose_at` shows the preview until `commit`.
    fn preview<'py>(
        &mut self,
        py: Python<'py>,
        mut edit: PyRefMut<'_, Edit>,
        stroke: Floats<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let samples = stroke_samples(&stroke)?;
        let edit = &mut *edit;
        edit.inner.request.stroke = samples;
        let inner = self.inner()?;
        let info = py
            .detach(|| {
                inner
                    .session
                    .preview_trajectory(edit.character, &edit.inner)
            })
            .map_err(session_error)?;
        let out = PyDict::new(py);
        out.set_item("first_frame", info.first_frame)?;
        out.set_item("frames", info.frames)?;
        out.set_item("max_end_error", info.max_end_error)?;
        Ok(out)
    }

    /// Drops the preview.
    fn cancel_preview(&mut self) -> PyResult<()> {
        self.inner()?.session.cancel_preview();
        Ok(())
    }

    /// World matrices `(n, 4, 4)` (math layout) of every controller at
    /// `frame`: the preview inside its interval, the clip elsewhere.
    /// Written into `out` when given (float32, C-contiguous, that shape).
    #[pyo3(signature = (character, frame, out = None))]
    fn pose_at<'py>(
        &mut self,
        py: Python<'py>,
        character: usize,
        frame: f32,
        out: Option<Bound<'py, PyArrayDyn<f32>>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let inner = self.inner()?;
        let n = inner.session.rig(character).map_err(session_error)?.len();
        inner.world.resize(n, Mat4::IDENTITY);
        inner
            .session
            .pose_at(character, frame, &mut inner.world)
            .map_err(session_error)?;
        let out = match out {
            Some(a) if a.shape() == [n, 4, 4] && a.is_c_contiguous() => a,
            Some(a) => {
                return Err(argument(format!(
                "out must be a C-contiguous float32 array of shape ({n}, 4, 4); it has shape {:?}",
                a.shape()
            )))
            }
            None => array(py, vec![0.0; n * 16], &[n, 4, 4])?,
        };
        {
            let mut rw = out.try_readwrite()?;
            let slots = rw.as_slice_mut()?;
            for (slot, m) in slots.chunks_exact_mut(16).zip(&inner.world) {
                slot.copy_from_slice(&matrix_rows(m));
            }
        }
        Ok(out)
    }

    /// Writes the preview into its character's clip with its keys reduced;
    /// returns the character.
    fn commit(&mut self, py: Python<'_>) -> PyResult<usize> {
        let inner = self.inner()?;
        py.detach(|| inner.session.commit()).map_err(session_error)
    }

    /// Solves `edit` for `stroke` with `contacts` held and commits every
    /// character it moved (docs/contacts.md): a list of dicts
    /// `{"character", "controller", "to": {"character", "controller"} or
    /// {"point": [x, y, z]}, "frames": [first, last], "mode": "follow" or
    /// "halfway"}`, characters by handle. Returns `{moved, contact_error}`:
    /// the handles moved (each undone apart) and, per contact, the largest
    /// distance between the held end and where it is held.
    fn commit_with_contacts<'py>(
        &mut self,
        py: Python<'py>,
        mut edit: PyRefMut<'_, Edit>,
        stroke: Floats<'py>,
        contacts: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let samples = stroke_samples(&stroke)?;
        let edit = &mut *edit;
        edit.inner.request.stroke = samples;
        let inner = self.inner()?;
        let contacts = read_contacts(py, &inner.session, contacts)?;
        let done = py
            .detach(|| {
                inner
                    .session
                    .commit_with_contacts(edit.character, &edit.inner, &contacts)
            })
            .map_err(session_error)?;
        let out = PyDict::new(py);
        out.set_item("moved", done.moved)?;
        out.set_item("contact_error", done.contact_error)?;
        Ok(out)
    }

    /// Takes back a character's last edit; False when there is none.
    fn undo(&mut self, character: usize) -> PyResult<bool> {
        self.inner()?.session.undo(character).map_err(session_error)
    }

    /// Redoes the last edit taken back; False when there is none.
    fn redo(&mut self, character: usize) -> PyResult<bool> {
        self.inner()?.session.redo(character).map_err(session_error)
    }

    /// Controllers whose track the character's last edit changed.
    fn edited_controllers(&mut self, character: usize) -> PyResult<Vec<usize>> {
        let edited = self.inner()?.session.edited(character);
        Ok(edited
            .map_err(session_error)?
            .iter()
            .map(|e| e.controller)
            .collect())
    }

    /// The channels the character's last edit changed, by controller:
    /// `{controller: ["translation", "rotation", "scale"]}` (those that
    /// changed).
    fn edited_channels(
        &mut self,
        character: usize,
    ) -> PyResult<BTreeMap<usize, Vec<&'static str>>> {
        let edited = self.inner()?.session.edited(character);
        Ok(edited
            .map_err(session_error)?
            .iter()
            .map(|e| {
                let names = [
                    (e.translation, "translation"),
                    (e.rotation, "rotation"),
                    (e.scale, "scale"),
                ];
                let changed = names.iter().filter(|(c, _)| *c).map(|(_, n)| *n);
                (e.controller, changed.collect())
            })
            .collect())
    }

    /// A controller's committed keys with frames in `[first, last]` (the
    /// keys of `channels`, default all): `{frames (k,), locals (k, 10),
    /// translation_slopes (k, 2, 3), scale_slopes (k, 2, 3)}` (slopes per
    /// frame, arriving and leaving each key).
    #[pyo3(signature = (character, controller, first, last, channels = None))]
    fn keys_between<'py>(
        &mut self,
        py: Python<'py>,
        character: usize,
        controller: usize,
        first: f32,
        last: f32,
        channels: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let channels = channels
            .unwrap_or_default()
            .iter()
            .map(|c| match c.as_str() {
                "translation" => Ok(Channel::Translation),
                "rotation" => Ok(Channel::Rotation),
                "scale" => Ok(Channel::Scale),
                other => Err(argument(format!(
                    "channel `{other}` is not translation, rotation or scale"
                ))),
            })
            .collect::<PyResult<Vec<_>>>()?;
        let keys = self
            .inner()?
            .session
            .keys_between(character, controller, (first, last), &channels)
            .map_err(session_error)?;
        let k = keys.frames.len();
        let slopes = |s: &[[glam::Vec3; 2]]| -> Vec<f32> {
            s.iter()
                .flat_map(|[a, b]| a.to_array().into_iter().chain(b.to_array()))
                .collect()
        };
        let out = PyDict::new(py);
        out.set_item("frames", array(py, keys.frames.clone(), &[k])?)?;
        let locals = keys.locals.iter().flat_map(transform_row).collect();
        out.set_item("locals", array(py, locals, &[k, 10])?)?;
        out.set_item(
            "translation_slopes",
            array(py, slopes(&keys.translation_slopes), &[k, 2, 3])?,
        )?;
        out.set_item(
            "scale_slopes",
            array(py, slopes(&keys.scale_slopes), &[k, 2, 3])?,
        )?;
        Ok(out)
    }

    /// Poses a character at `frame` with a line of action (`(n, 2)`
    /// pixels through `camera`; its ends choose the bodyline) and keys the
    /// pose there; returns the keys written.
    #[pyo3(signature = (character, frame, camera, stroke, fit = false, stretch = false, in_place = false))]
    #[allow(clippy::too_many_arguments)]
    fn pose_by_stroke(
        &mut self,
        py: Python<'_>,
        character: usize,
        frame: f32,
        camera: Camera,
        stroke: Floats<'_>,
        fit: bool,
        stretch: bool,
        in_place: bool,
    ) -> PyResult<usize> {
        let stroke = points(&stroke, "stroke")?;
        let options = pose_options(frame, &stroke, fit, stretch, in_place);
        let inner = self.inner()?;
        py.detach(|| {
            inner
                .session
                .pose_by_stroke(character, frame, &camera.inner, &stroke, &options)
        })
        .map_err(session_error)
    }

    /// [`pose_by_stroke`](Self::pose_by_stroke) while `contacts` (the
    /// dicts of `commit_with_contacts`) that are on at `frame` hold other
    /// characters to the posed one (docs/contacts.md): every character the
    /// line or a contact moved is keyed at `frame`, each undone apart.
    /// Returns `{moved, contact_error, out_of_reach}`: the handles keyed
    /// (the posed one first), per contact the distance between its held
    /// end and where it is held (None when off at `frame`), and the
    /// `(character, controller)` ends their chains could not bring there.
    #[pyo3(signature = (character, frame, camera, stroke, contacts, fit = false, stretch = false, in_place = false))]
    #[allow(clippy::too_many_arguments)]
    fn pose_with_contacts<'py>(
        &mut self,
        py: Python<'py>,
        character: usize,
        frame: f32,
        camera: Camera,
        stroke: Floats<'py>,
        contacts: &Bound<'py, PyAny>,
        fit: bool,
        stretch: bool,
        in_place: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let stroke = points(&stroke, "stroke")?;
        let options = pose_options(frame, &stroke, fit, stretch, in_place);
        let inner = self.inner()?;
        let contacts = read_contacts(py, &inner.session, contacts)?;
        let done = py
            .detach(|| {
                inner.session.pose_line_with_contacts(
                    character,
                    frame,
                    &camera.inner,
                    &stroke,
                    &options,
                    &Holds::default(),
                    &contacts,
                )
            })
            .map_err(session_error)?;
        let out = PyDict::new(py);
        out.set_item("moved", done.moved)?;
        out.set_item("contact_error", done.contact_error)?;
        out.set_item("out_of_reach", done.out_of_reach)?;
        Ok(out)
    }

    /// Which character, ghost and bodyline a stroke drawn at `frame`
    /// means: `{character, ghost, piece, controllers, score}`. `ghosts`
    /// are extra frames whose poses are candidates too, drawn `offset`
    /// pixels per frame apart; `ends` is `maximal` or `all`.
    #[pyo3(signature = (frame, camera, stroke, ends = "maximal", ghosts = Vec::new(), offset = (4.0, 0.0)))]
    #[allow(clippy::too_many_arguments)]
    fn select<'py>(
        &mut self,
        py: Python<'py>,
        frame: f32,
        camera: Camera,
        stroke: Floats<'py>,
        ends: &str,
        ghosts: Vec<f32>,
        offset: (f32, f32),
    ) -> PyResult<Bound<'py, PyDict>> {
        let stroke = points(&stroke, "stroke")?;
        let ends = match ends {
            "maximal" => EndSet::Maximal,
            "all" => EndSet::All,
            other => return Err(argument(format!("ends `{other}` is not maximal or all"))),
        };
        let offset = ScreenSpaceOffset {
            per_frame: Vec2::new(offset.0, offset.1),
        };
        let inner = self.inner()?;
        let pick = py
            .detach(|| {
                inner
                    .session
                    .select(frame, &camera.inner, &stroke, ends, &ghosts, offset)
            })
            .map_err(session_error)?;
        let out = PyDict::new(py);
        out.set_item("character", pick.character)?;
        out.set_item("ghost", pick.ghost)?;
        out.set_item("piece", pick.piece)?;
        out.set_item(
            "controllers",
            pick.selection.bodyline.controllers().to_vec(),
        )?;
        out.set_item("score", pick.selection.score)?;
        Ok(out)
    }

    /// Writes a character into a new file (never over an existing one):
    /// its source file's format and document where it came from a file.
    /// Returns the paths written, main file first.
    fn export(&mut self, character: usize, path: PathBuf) -> PyResult<Vec<PathBuf>> {
        let inner = self.inner()?;
        let done = inner
            .session
            .export(character, &path, &export_options(&path)?)
            .map_err(session_error)?;
        Ok(done.files)
    }
}

/// Stroke samples from an `(n, 2|3|4)` array.
fn stroke_samples(a: &Floats<'_>) -> PyResult<Vec<StrokeSample>> {
    let width = match a.as_array().shape() {
        [_, w @ 2..=4] => *w,
        shape => {
            return Err(argument(format!(
                "stroke must have shape (n, 2), (n, 3) or (n, 4); it has shape {shape:?}"
            )))
        }
    };
    let (_, v) = rows(a, "stroke", &[width])?;
    v.chunks_exact(width)
        .enumerate()
        .map(|(i, p)| {
            let frame = match p.get(3) {
                Some(f) if f.is_nan() => None,
                Some(&f) if f.fract() == 0.0 && f.abs() < 1e9 => Some(f as i32),
                Some(f) => {
                    return Err(argument(format!(
                        "stroke sample {i}: frame {f} is not whole"
                    )))
                }
                None => None,
            };
            Ok(StrokeSample {
                x: p[0],
                y: p[1],
                t: p.get(2).copied().unwrap_or(i as f32 * SAMPLE_PERIOD),
                frame,
            })
        })
        .collect()
}

/// Export options for `path`: its extension names the format; the edited
/// animation replaces the source's.
fn export_options(path: &std::path::Path) -> PyResult<ExportOptions> {
    let format = Format::from_path(path).ok_or_else(|| {
        argument(format!(
            "{}: the extension names the format (.glb, .gltf or .bvh)",
            path.display()
        ))
    })?;
    Ok(ExportOptions {
        format,
        source_clip: 0,
        slot: AnimationSlot::Replace,
    })
}

/// Contact dicts (docs/contacts.md) as `json.dumps` writes them, read by
/// the engine's one reader.
fn read_contacts(
    py: Python<'_>,
    session: &session::Session,
    contacts: &Bound<'_, PyAny>,
) -> PyResult<Vec<croquis_engine::tools::contact::Contact>> {
    let json = py
        .import("json")?
        .call_method1("dumps", (contacts,))?
        .extract::<String>()?;
    session.contacts_from_json(&json).map_err(session_error)
}

/// The sketch options of a pose call, as a batch pose spec reads them.
fn pose_options(
    frame: f32,
    stroke: &[Vec2],
    fit: bool,
    stretch: bool,
    in_place: bool,
) -> croquis_engine::tools::sketch_pose::SketchOptions {
    PoseSpec {
        frame,
        stroke: stroke.iter().map(|p| p.to_array()).collect(),
        camera: None,
        fit,
        stretch,
        in_place,
    }
    .options()
}
