//! The edits a batch job applies, as written in a manifest, and how each
//! becomes a tool request.

use crate::model::camera::{framing_camera, Camera, CameraTrack};
use crate::model::clip::Clip;
use crate::model::rig::Rig;
use crate::model::stroke::StrokeSample;
use crate::tools::bodyline::EndSet;
use crate::tools::chain::{ChainOptions, ChainStop};
use crate::tools::contact::{
    edit_with_contacts, position, Character, Contact, ContactMode, ContactTo,
};
use crate::tools::fabrik::FabrikOptions;
use crate::tools::fabrik_restart::{DEFAULT_RESTARTS, MAX_RESTARTS};
use crate::tools::posing::{LoaPoseOptions, Mapping, RootTranslation};
use crate::tools::sketch_pose::SketchOptions;
use crate::tools::trajectory::space::offset_stroke;
use crate::tools::trajectory::{EditOptions, EditRequest, FollowOptions, Space};
use croquis_reference::kernel::Runner;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Viewport of the camera generated for a job without a camera file (the
/// CLI's too): stroke pixels are in it.
pub const VIEWPORT: Vec2 = Vec2::new(1280.0, 720.0);

/// One edit of a job, applied in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EditSpec {
    /// A trajectory edit (report §5; `croquis trajectory`).
    Trajectory(TrajectorySpec),
    /// A line-of-action pose keyed at one frame (report §2; `croquis pose`).
    Pose(PoseSpec),
}

/// Where a followed chain stops (see [`ChainStop`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainStopSpec {
    /// The limb: below the nearest separator or branching ancestor.
    #[default]
    Branch,
    /// Below the nearest separator, else the root.
    Separator,
    /// The root.
    Root,
}

fn yes() -> bool {
    true
}

/// A trajectory edit: the controllers' new path over `first..=last`, from
/// a stroke file or the first controller's own trail shifted by `offset`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Controllers to edit; the stroke is the first one's.
    pub controllers: Vec<String>,
    /// First frame of the interval.
    pub first: i32,
    /// Last frame of the interval.
    pub last: i32,
    /// Current frame (default: `first`).
    #[serde(default)]
    pub current: Option<i32>,
    /// Redraw the first controller's trail shifted by `[dx, dy]` pixels.
    #[serde(default)]
    pub offset: Option<[f32; 2]>,
    /// Or a stroke JSON file (`[{"x","y","t","frame"?}]`), relative to the
    /// manifest.
    #[serde(default)]
    pub stroke: Option<PathBuf>,
    /// Camera JSON, relative to the manifest (default: a camera framing
    /// the clip over the interval, [`VIEWPORT`]).
    #[serde(default)]
    pub camera: Option<PathBuf>,
    /// Drawing space (default global).
    #[serde(default)]
    pub space: Option<Space>,
    /// Annex A.2 options (`rdp_tolerance`, `keep_existing_keyframes`, ...).
    #[serde(default)]
    pub options: EditOptions,
    /// Whether FK ends carry their chain by FABRIK (default true).
    #[serde(default = "yes")]
    pub follow: bool,
    /// Where followed chains stop.
    #[serde(default)]
    pub chain_stop: ChainStopSpec,
    /// Or this base controller.
    #[serde(default)]
    pub chain_base: Option<String>,
    /// Solve followed chains in FABRIK's fast mode (within 1e-4 of the
    /// chain's reach of exact; default exact). Left out of the written
    /// spec when off, so existing manifests keep their digests.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fast_ik: bool,
    /// Solve followed chains without the rig's joint limits (default: the
    /// rig JSON's `limits` are kept). Left out of the written spec when off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ignore_limits: bool,
    /// Most restarts of a limited frame that stalls short of its target
    /// (default [`DEFAULT_RESTARTS`], at most [`MAX_RESTARTS`]; 0: none).
    /// Left out of the written spec when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ik_restarts: Option<u32>,
    /// Controllers held on world points over frame ranges while the edit
    /// is made (a planted foot, a hand on a prop; docs/contacts.md). A job
    /// with contacts is solved on its own, not pooled. Left out of the
    /// written spec when empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<PointContactSpec>,
}

/// One contact of a job's trajectory edit: `controller` held on `point`
/// (world space, the clip's units) over `frames` = `[first, last]`, inside
/// the edit's interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointContactSpec {
    /// The controller that holds on, by name (it ends a chain).
    pub controller: String,
    /// Where it is held; left out, where the controller is at `frames[0]`
    /// before the edit (a planted foot stays planted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f32; 3]>,
    /// `[first, last]` frames the contact is on.
    pub frames: [i32; 2],
}

impl PointContactSpec {
    /// The contact on the job's only character, playing `clip`.
    fn contact(&self, rig: &Rig, clip: &Clip) -> Result<Contact, String> {
        let controller = rig.require(&self.controller).map_err(|e| e.to_string())?;
        let point = match self.point {
            Some(p) => Vec3::from(p),
            None => position(rig, clip, controller, self.frames[0]),
        };
        Ok(Contact {
            character: 0,
            controller,
            to: ContactTo::Point(point),
            first: self.frames[0],
            last: self.frames[1],
            mode: ContactMode::Follow,
        })
    }
}

/// A line-of-action pose: the stroke's ends choose the bodyline, the
/// stroke poses it, the pose is keyed at `frame`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Frame to pose and key.
    pub frame: f32,
    /// The line of action, pixels `[x, y]` in the job's camera.
    pub stroke: Vec<[f32; 2]>,
    /// Camera JSON, relative to the manifest (default: a camera framing
    /// the clip around `frame`).
    #[serde(default)]
    pub camera: Option<PathBuf>,
    /// Replace the stroke by its cubic Bézier fit (§2.3.1).
    #[serde(default)]
    pub fit: bool,
    /// Squash and stretch.
    #[serde(default)]
    pub stretch: bool,
    /// Keep the root in place.
    #[serde(default)]
    pub in_place: bool,
}

/// What a spec needs besides the rig and clip: files it names, read once
/// when the manifest is checked.
#[derive(Clone, Debug, Default)]
pub struct SpecFiles {
    /// The stroke file's samples.
    pub stroke: Option<Vec<StrokeSample>>,
    /// The camera file's camera.
    pub camera: Option<Camera>,
}

/// Reads the files `spec` names, relative to `folder`.
pub fn read_files(spec: &EditSpec, folder: &Path) -> Result<SpecFiles, String> {
    fn json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }
    let (stroke, camera) = match spec {
        EditSpec::Trajectory(t) => (t.stroke.as_ref(), t.camera.as_ref()),
        EditSpec::Pose(p) => (None, p.camera.as_ref()),
    };
    let camera = camera
        .map(|c| Camera::from_file(&folder.join(c)))
        .transpose()?;
    Ok(SpecFiles {
        stroke: stroke.map(|s| json(&folder.join(s))).transpose()?,
        camera,
    })
}

impl PoseSpec {
    /// The pose tool's options this entry asks for (maximal bodylines).
    pub fn options(&self) -> SketchOptions {
        SketchOptions {
            fit: self.fit,
            ends: EndSet::Maximal,
            pose: LoaPoseOptions {
                squash_stretch: self.stretch,
                root: if self.in_place {
                    RootTranslation::None
                } else {
                    RootTranslation::Starts
                },
                lock_axis: None,
                twist: None,
                mapping: Mapping::ArcLength,
            },
        }
    }
}

impl TrajectorySpec {
    /// Checks what can be checked without the clip.
    pub fn check(&self) -> Result<(), String> {
        if self.controllers.is_empty() {
            return Err("a trajectory edit needs `controllers`".into());
        }
        match (&self.offset, &self.stroke) {
            (Some(_), Some(_)) => Err("give `offset` or `stroke`, not both".into()),
            (None, None) => Err("a trajectory edit needs `offset` or `stroke`".into()),
            (Some(o), None) if !o.iter().all(|v| v.is_finite()) => {
                Err(format!("offset {o:?} is not finite"))
            }
            _ if self.ik_restarts.is_some_and(|n| n > MAX_RESTARTS) => Err(format!(
                "`ik_restarts` is {:?}: at most {MAX_RESTARTS}",
                self.ik_restarts
            )),
            _ if !self.contacts.is_empty()
                && (!self.follow || self.options.output != Default::default()) =>
            {
                Err(
                    "`contacts` are held by the followed chains: they need `follow` \
                     and a clip output (not a layer)"
                        .into(),
                )
            }
            _ => Ok(()),
        }
    }

    /// The edit made with its [`contacts`](Self::contacts) held at every
    /// frame (`tools::contact`, the job's clip as its only character): the
    /// re-keyed clip.
    pub fn solve_with_contacts<R: Runner>(
        &self,
        runner: &mut R,
        rig: &Rig,
        clip: &Clip,
        files: &SpecFiles,
    ) -> Result<Clip, String> {
        let (request, follow) = self.request(rig, clip, files)?;
        let follow = follow.ok_or("`contacts` need the edited controllers' chains followed")?;
        let contacts = self
            .contacts
            .iter()
            .map(|c| c.contact(rig, clip))
            .collect::<Result<Vec<_>, _>>()?;
        let characters = [Character { rig, clip }];
        let mut solved = edit_with_contacts(runner, &characters, 0, &request, &follow, &contacts)
            .map_err(|e| e.to_string())?;
        solved.solved[0]
            .take()
            .map(|f| f.clip)
            .ok_or_else(|| "the edit moved nothing".into())
    }

    /// The tool request and, when chains follow, their options.
    pub fn request(
        &self,
        rig: &Rig,
        clip: &Clip,
        files: &SpecFiles,
    ) -> Result<(EditRequest, Option<FollowOptions>), String> {
        let current = self.current.unwrap_or(self.first);
        let range = (self.first.min(current), self.last.max(current));
        let camera = CameraTrack::fixed(match &files.camera {
            Some(c) => *c,
            None => framing_camera(rig, clip, range, VIEWPORT),
        });
        let space = self.space.clone().unwrap_or(Space::Global);
        let stroke = match (&files.stroke, self.offset) {
            (Some(s), _) => s.clone(),
            (None, Some(offset)) => offset_stroke(
                rig,
                clip,
                &[],
                &self.controllers[0],
                (self.first, self.last, current),
                &camera,
                &space,
                offset,
                self.options.record_trajectory,
            )
            .map_err(|e| e.to_string())?,
            (None, None) => return Err("no stroke".into()),
        };
        let mut follows = self.follow && self.options.output == Default::default();
        for name in &self.controllers {
            let c = rig.require(name).map_err(|e| e.to_string())?;
            follows &= rig.parent(c).is_some();
        }
        let follow = follows
            .then(|| -> Result<FollowOptions, String> {
                let stop = match (&self.chain_base, self.chain_stop) {
                    (Some(name), _) => ChainStop::At(rig.require(name).map_err(|e| e.to_string())?),
                    (None, ChainStopSpec::Branch) => ChainStop::Branch,
                    (None, ChainStopSpec::Separator) => ChainStop::Separator,
                    (None, ChainStopSpec::Root) => ChainStop::Root,
                };
                Ok(FollowOptions {
                    chain: ChainOptions { stop },
                    rdp_percent: self.options.rdp_tolerance,
                    fabrik: FabrikOptions {
                        fast: self.fast_ik,
                        limits: !self.ignore_limits,
                        restarts: self.ik_restarts.unwrap_or(DEFAULT_RESTARTS),
                        ..FabrikOptions::default()
                    },
                })
            })
            .transpose()?;
        let request = EditRequest {
            controllers: self.controllers.clone(),
            first_frame: self.first,
            last_frame: self.last,
            current_frame: current,
            stroke,
            camera,
            space,
            options: self.options,
        };
        Ok((request, follow))
    }
}
