//! Batch re-animation: many jobs (a clip, its edits, an output) through
//! one runner, their kernel work pooled (docs/batch.md).
//!
//! [`run`] goes by stages, each over every job at once: inputs are read
//! and loaded on all cores; then, edit by edit, every job's trajectory
//! unprojection is one kernel-1 batch and every FABRIK problem of one chain
//! shape one kernel-2 batch ([`pool`]); outputs are encoded on all cores
//! and written atomically, each job recorded in the [`ledger`]. A job that
//! fails (unreadable input, unknown controller, a stroke out of the
//! camera) is reported and dropped; the others go on.

pub mod ledger;
pub mod manifest;
pub mod pool;
pub mod spec;

use crate::export::{self, AnimationSlot, ExportOptions, Format};
use crate::import::{self, ImportOptions, ImportedScene, Up};
use crate::model::camera::framing_camera;
use crate::model::clip::Clip;
use crate::tools::sketch_pose::pose_by_stroke;
use crate::tools::trajectory::follow::FollowPlan;
use crate::tools::trajectory::{EditPlan, EditedAnimation, FollowOptions};
use croquis_reference::kernel::Runner;
use glam::Vec2;
use ledger::{Entry, Ledger, State};
use manifest::{Job, Manifest, OutputFormat};
use rayon::prelude::*;
use spec::{EditSpec, PoseSpec, SpecFiles};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How a batch runs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Skip jobs whose outputs the ledger records as done from the same
    /// inputs; redo the rest.
    pub resume: bool,
    /// Run shard `k` of `n` (1-based) only.
    pub shard: Option<(usize, usize)>,
    /// Names the backend in the input digest, so that a resume with
    /// another backend redoes the jobs.
    pub backend: String,
}

/// What became of a job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// Its outputs are written.
    Done,
    /// Skipped by `--resume`: done before from the same inputs.
    Skipped,
    /// It failed, and why.
    Failed(String),
}

/// A job's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct JobOutcome {
    /// Job id.
    pub id: String,
    /// What became of it.
    pub status: Status,
    /// Files written (relative to the output folder).
    pub files: Vec<PathBuf>,
    /// Frames its edits solved.
    pub frames: usize,
    /// Seconds from the start of the run until the job ended.
    pub seconds: f64,
    /// What the reader let pass in the job's input (lenient reading).
    pub warnings: Vec<String>,
}

/// What a run reports as it goes.
#[derive(Clone, Debug)]
pub enum Event<'a> {
    /// Jobs to run (after the shard and resume) and frames to solve.
    Planned {
        /// Jobs.
        jobs: usize,
        /// Frames over all edits.
        frames: usize,
    },
    /// A stage started.
    Stage(&'static str),
    /// Frames solved since the last event.
    Solved(usize),
    /// A job ended.
    Finished(&'a JobOutcome),
}

/// A run's report.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// One outcome per job of the shard, in manifest order.
    pub outcomes: Vec<JobOutcome>,
    /// Wall time per stage, in order.
    pub stages: Vec<(&'static str, Duration)>,
    /// Kernel batches run.
    pub kernel_runs: usize,
    /// Time inside the kernel runs (part of the `solve` stage).
    pub kernel_time: Duration,
}

impl Report {
    /// Jobs with each status: (done, skipped, failed).
    pub fn counts(&self) -> (usize, usize, usize) {
        let n = |f: fn(&Status) -> bool| self.outcomes.iter().filter(|o| f(&o.status)).count();
        (
            n(|s| *s == Status::Done),
            n(|s| *s == Status::Skipped),
            n(|s| matches!(s, Status::Failed(_))),
        )
    }
}

/// What stops a whole run (a job's failure does not).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The output folder or its ledger cannot be used.
    #[error("{path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// `--shard K/N` out of range.
    #[error("shard {0}/{1}: K must be 1..=N")]
    Shard(usize, usize),
}

/// A runner that adds up the time its runs take.
struct Timed<'r, R> {
    runner: &'r mut R,
    time: Duration,
}

impl<R: Runner> Runner for Timed<'_, R> {
    fn run<K: croquis_reference::kernel::Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<croquis_reference::kernel::Ran, croquis_reference::kernel::RunError> {
        let start = Instant::now();
        let ran = self.runner.run::<K>(params, table, items, out);
        self.time += start.elapsed();
        ran
    }
}

/// Jobs saved per ledger sync.
const SAVE_CHUNK: usize = 16;

/// A job's output files and their bytes.
type Files = Vec<(PathBuf, Vec<u8>)>;

/// A job being worked on.
struct Work<'m> {
    job: &'m Job,
    scene: Arc<ImportedScene>,
    clip: Clip,
    files: Vec<SpecFiles>,
    digest: String,
    frames: usize,
}

/// The ledger file of a run: one per shard, so shards can share a folder.
pub fn ledger_path(out: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    match shard {
        Some((k, n)) => out.join(format!("croquis-batch.{k}-of-{n}.jsonl")),
        None => out.join("croquis-batch.jsonl"),
    }
}

/// Runs the manifest's jobs (or one shard of them) into `out`.
pub fn run<R: Runner>(
    runner: &mut R,
    manifest: &Manifest,
    out: &Path,
    options: &RunOptions,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<Report, BatchError> {
    let started = Instant::now();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| BatchError::Io { path, source }
    };
    let jobs: Vec<&Job> = match options.shard {
        Some((k, n)) if k == 0 || k > n => return Err(BatchError::Shard(k, n)),
        Some((k, n)) => manifest.shard(k, n),
        None => manifest.jobs.iter().collect(),
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let ledger_file = ledger_path(out, options.shard);
    let mut ledger = Ledger::open(&ledger_file).map_err(io(&ledger_file))?;
    let mut report = Report::default();
    let mut stage_start = Instant::now();
    let end_stage = |report: &mut Report, name: &'static str, start: &mut Instant| {
        report.stages.push((name, start.elapsed()));
        *start = Instant::now();
    };
    let mut outcomes: HashMap<String, JobOutcome> = HashMap::new();
    let finish = |outcomes: &mut HashMap<String, JobOutcome>,
                  id: &str,
                  status: Status,
                  files: Vec<PathBuf>,
                  frames: usize,
                  warnings: Vec<String>,
                  on_event: &mut dyn FnMut(Event<'_>)| {
        let outcome = JobOutcome {
            id: id.to_owned(),
            status,
            files,
            frames,
            seconds: started.elapsed().as_secs_f64(),
            warnings,
        };
        on_event(Event::Finished(&outcome));
        outcomes.insert(id.to_owned(), outcome);
    };
    let fail = |outcomes: &mut HashMap<String, JobOutcome>,
                id: &str,
                why: String,
                on_event: &mut dyn FnMut(Event<'_>)| {
        finish(
            outcomes,
            id,
            Status::Failed(why),
            Vec::new(),
            0,
            Vec::new(),
            on_event,
        )
    };

    // Read and digest every input on all cores.
    on_event(Event::Stage("read"));
    let mut paths: Vec<&Path> = jobs
        .iter()
        .flat_map(|j| std::iter::once(j.input.as_path()).chain(j.rig.as_deref()))
        .collect();
    paths.sort();
    paths.dedup();
    let input_digests: HashMap<&Path, Result<String, String>> = paths
        .par_iter()
        .map(|&p| {
            let bytes = std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
            (p, bytes.map(|b| ledger::digest(&[&b])))
        })
        .collect();
    let read: Vec<Result<(Vec<SpecFiles>, String), String>> = jobs
        .par_iter()
        .map(|job| {
            let mut input = input_digests[job.input.as_path()].clone()?;
            if let Some(rig) = &job.rig {
                input.push_str(&input_digests[rig.as_path()].clone()?);
            }
            read_job(job, &manifest.folder, &options.backend, &input)
        })
        .collect();
    let mut ready = Vec::new();
    for (job, read) in jobs.iter().zip(read) {
        let resumed = read.and_then(|(files, digest)| {
            let skip = prepare_outputs(job, out, &digest, options.resume, &mut ledger)?;
            Ok((files, digest, skip))
        });
        match resumed {
            Err(e) => fail(&mut outcomes, &job.id, e, on_event),
            Ok((_, _, true)) => {
                let files = output_files(job);
                finish(
                    &mut outcomes,
                    &job.id,
                    Status::Skipped,
                    files,
                    0,
                    Vec::new(),
                    on_event,
                );
            }
            Ok((files, digest, false)) => ready.push((*job, files, digest)),
        }
    }
    end_stage(&mut report, "read", &mut stage_start);

    on_event(Event::Stage("load"));
    let mut inputs: Vec<InputKey<'_>> = ready
        .iter()
        .map(|(j, ..)| (j.input.as_path(), j.rig.as_deref(), j.up))
        .collect();
    inputs.sort();
    inputs.dedup();
    let loaded: HashMap<InputKey<'_>, Result<Arc<ImportedScene>, String>> = inputs
        .par_iter()
        .map(|&(p, rig, up)| ((p, rig, up), load_input(p, rig, up).map(Arc::new)))
        .collect();
    let mut work: Vec<Work<'_>> = Vec::new();
    for (job, files, digest) in ready {
        let scene = loaded
            .get(&(job.input.as_path(), job.rig.as_deref(), job.up))
            .cloned()
            .unwrap_or_else(|| Err("not loaded".into()));
        let checked = scene.and_then(|scene| {
            let clip = scene.clips.get(job.clip).cloned().ok_or_else(|| {
                format!(
                    "{} has {} animation(s); clip {} does not exist",
                    job.input.display(),
                    scene.clips.len(),
                    job.clip
                )
            })?;
            scene.check_editable(job.clip).map_err(|e| e.to_string())?;
            Ok((scene, clip))
        });
        match checked {
            Ok((scene, clip)) => work.push(Work {
                job,
                frames: job.edits.iter().map(edit_frames).sum(),
                scene,
                clip,
                files,
                digest,
            }),
            Err(e) => fail(&mut outcomes, &job.id, e, on_event),
        }
    }
    on_event(Event::Planned {
        jobs: work.len(),
        frames: work.iter().map(|w| w.frames).sum(),
    });
    end_stage(&mut report, "load", &mut stage_start);

    // Edit by edit, every job at once.
    let rounds = work.iter().map(|w| w.job.edits.len()).max().unwrap_or(0);
    let mut failed: HashMap<usize, String> = HashMap::new();
    for k in 0..rounds {
        on_event(Event::Stage("solve"));
        let mut timed = Timed {
            runner: &mut *runner,
            time: Duration::ZERO,
        };
        let (runs, errors) = trajectory_round(&mut timed, &mut work, k, &failed, on_event);
        report.kernel_time += timed.time;
        report.kernel_runs += runs;
        failed.extend(errors);
        let (runs, errors) = pose_round(runner, &mut work, k, &failed);
        report.kernel_runs += runs;
        failed.extend(errors);
    }
    end_stage(&mut report, "solve", &mut stage_start);

    on_event(Event::Stage("save"));
    // In chunks: the chunk's `writing` lines (one sync), its files encoded
    // and written on all cores, its `done` lines (one sync), its events.
    let order: Vec<usize> = (0..work.len()).collect();
    for chunk in order.chunks(SAVE_CHUNK) {
        let mut ready = Vec::new();
        for &i in chunk {
            match failed.remove(&i) {
                Some(e) => fail(&mut outcomes, &work[i].job.id, e, on_event),
                None => ready.push(i),
            }
        }
        let writing = ready.iter().map(|&i| Entry {
            job: work[i].job.id.clone(),
            state: State::Writing,
            digest: None,
            files: output_files(work[i].job),
        });
        if let Err(e) = ledger.append_all(writing) {
            for &i in &ready {
                fail(
                    &mut outcomes,
                    &work[i].job.id,
                    format!("ledger: {e}"),
                    on_event,
                );
            }
            continue;
        }
        let saved: Vec<Result<Vec<PathBuf>, String>> = ready
            .par_iter()
            .map(|&i| encode(&work[i]).and_then(|files| save(out, &files)))
            .collect();
        let done = ready.iter().zip(&saved).filter_map(|(&i, r)| {
            r.as_ref().ok().map(|files| Entry {
                job: work[i].job.id.clone(),
                state: State::Done,
                digest: Some(work[i].digest.clone()),
                files: files.clone(),
            })
        });
        let recorded = ledger.append_all(done).map_err(|e| format!("ledger: {e}"));
        for (&i, result) in ready.iter().zip(saved) {
            let w = &work[i];
            match result.and_then(|files| recorded.clone().map(|()| files)) {
                Ok(files) => finish(
                    &mut outcomes,
                    &w.job.id,
                    Status::Done,
                    files,
                    w.frames,
                    w.scene.warnings.clone(),
                    on_event,
                ),
                Err(e) => fail(&mut outcomes, &w.job.id, e, on_event),
            }
        }
    }
    end_stage(&mut report, "save", &mut stage_start);
    report.outcomes = jobs.iter().filter_map(|j| outcomes.remove(&j.id)).collect();
    Ok(report)
}

/// Frames a spec solves (for progress).
fn edit_frames(edit: &EditSpec) -> usize {
    match edit {
        EditSpec::Trajectory(t) => (i64::from(t.last) - i64::from(t.first) + 1).max(0) as usize,
        EditSpec::Pose(_) => 1,
    }
}

/// A job's spec files and its input digest (the job as written, the
/// input file's digest, the spec files' bytes, the backend, the version).
fn read_job(
    job: &Job,
    folder: &Path,
    backend: &str,
    input: &str,
) -> Result<(Vec<SpecFiles>, String), String> {
    let files = job
        .edits
        .iter()
        .enumerate()
        .map(|(k, e)| spec::read_files(e, folder).map_err(|m| format!("edit {}: {m}", k + 1)))
        .collect::<Result<Vec<_>, _>>()?;
    let spec = serde_json::to_vec(job).map_err(|e| e.to_string())?;
    let mut named = Vec::new();
    for edit in &job.edits {
        let (stroke, camera) = match edit {
            EditSpec::Trajectory(t) => (t.stroke.as_ref(), t.camera.as_ref()),
            EditSpec::Pose(p) => (None, p.camera.as_ref()),
        };
        for path in stroke.into_iter().chain(camera) {
            named.push(std::fs::read(folder.join(path)).unwrap_or_default());
        }
    }
    let mut parts: Vec<&[u8]> = vec![
        &spec,
        input.as_bytes(),
        backend.as_bytes(),
        env!("CARGO_PKG_VERSION").as_bytes(),
    ];
    parts.extend(named.iter().map(Vec::as_slice));
    Ok((files, ledger::digest(&parts)))
}

/// A job's files, relative to the output folder: the output and, for
/// `.gltf`, its `.bin`.
fn output_files(job: &Job) -> Vec<PathBuf> {
    let mut files = vec![job.output.clone()];
    if job.format == OutputFormat::Gltf {
        files.push(job.output.with_extension("bin"));
    }
    files
}

/// Whether the job can be skipped (resume, done from the same inputs);
/// otherwise clears what a killed run of it left, and fails when a file
/// at its outputs is not the batch's own.
fn prepare_outputs(
    job: &Job,
    out: &Path,
    digest: &str,
    resume: bool,
    ledger: &mut Ledger,
) -> Result<bool, String> {
    let files = output_files(job);
    let exists: Vec<&PathBuf> = files.iter().filter(|f| out.join(f).exists()).collect();
    let last = ledger.last(&job.id);
    if resume {
        if let Some(e) = last {
            let all = files.iter().all(|f| out.join(f).exists());
            if e.state == State::Done
                && e.digest.as_deref() == Some(digest)
                && all
                && e.files == files
            {
                return Ok(true);
            }
        }
    }
    let ours: Vec<&PathBuf> = last
        .filter(|_| resume)
        .map(|e| e.files.iter().collect())
        .unwrap_or_default();
    let listed = last.is_some_and(|e| e.files.iter().any(|f| exists.contains(&f)));
    for f in &exists {
        if !ours.contains(f) {
            let why = if listed {
                "is an earlier run's output (give --resume to skip done jobs)"
            } else {
                "is not this batch's output"
            };
            return Err(format!(
                "{} exists and {why}; outputs are never overwritten",
                out.join(f).display()
            ));
        }
    }
    for f in exists {
        std::fs::remove_file(out.join(f)).map_err(|e| format!("{}: {e}", out.join(f).display()))?;
    }
    Ok(false)
}

/// Runs edit `k` of every job whose edit `k` is a trajectory: one pooled
/// kernel-1 run, one pooled kernel-2 run per chain shape. Returns the
/// kernel runs and the jobs that failed.
fn trajectory_round<R: Runner>(
    runner: &mut R,
    work: &mut [Work<'_>],
    k: usize,
    failed: &HashMap<usize, String>,
    on_event: &mut dyn FnMut(Event<'_>),
) -> (usize, Vec<(usize, String)>) {
    let mut errors = Vec::new();
    let mut runs = 0;
    let fail = |i: usize, e: &dyn std::fmt::Display| (i, Err(format!("edit {}: {e}", k + 1)));
    // Per job on all cores: the request, its plan; then the pooled run.
    type Planned<'a> = Result<(EditPlan<'a>, Option<FollowOptions>), String>;
    let planned: Vec<(usize, Planned<'_>)> = work
        .par_iter()
        .enumerate()
        .filter(|(i, _)| !failed.contains_key(i))
        .filter_map(|(i, w)| match w.job.edits.get(k) {
            Some(EditSpec::Trajectory(spec)) if spec.contacts.is_empty() => Some((i, spec, w)),
            _ => None,
        })
        .map(|(i, spec, w)| {
            let plan =
                spec.request(&w.scene.rig, &w.clip, &w.files[k])
                    .and_then(|(request, follow)| {
                        EditPlan::new(&w.scene.rig, &w.clip, &[], &request)
                            .map(|plan| (plan, follow))
                            .map_err(|e| e.to_string())
                    });
            (i, plan)
        })
        .collect();
    let mut results: Vec<(usize, Result<Clip, String>)> = Vec::new();
    let mut plans = Vec::new();
    for (i, plan) in planned {
        match plan {
            Ok((plan, follow)) => plans.push((i, plan, follow)),
            Err(e) => results.push(fail(i, &e)),
        }
    }
    let refs: Vec<&EditPlan<'_>> = plans.iter().map(|p| &p.1).collect();
    let pooled = pool::unproject(runner, &refs);
    let outs = or_alone(pooled, &mut runs, refs.len(), |k| {
        refs[k].run(runner).map_err(|e| e.to_string())
    });
    // Keys (or the follow plan) per job on all cores.
    enum Next<'a> {
        Done(Result<Clip, String>),
        Follow(Box<FollowPlan<'a>>),
    }
    let next: Vec<(usize, Next<'_>)> = plans
        .par_iter()
        .zip(outs)
        .map(|((i, plan, follow), out)| {
            let w = &work[*i];
            let edited = out.and_then(|o| plan.finish(&o).map_err(|e| e.to_string()));
            let next = match (edited, follow) {
                (Err(e), _) => Next::Done(Err(e)),
                (Ok(edit), Some(options)) => {
                    match FollowPlan::new(&w.scene.rig, &w.clip, &[], &edit, options) {
                        Ok(f) => Next::Follow(Box::new(f)),
                        Err(e) => Next::Done(Err(e.to_string())),
                    }
                }
                (Ok(edit), None) => {
                    Next::Done(match edit.check_kept_keys(&w.scene.rig, plan.options()) {
                        Err(e) => Err(e.to_string()),
                        Ok(()) => match edit.animation {
                            EditedAnimation::Clip(c) => Ok(c),
                            EditedAnimation::Layer(l) => w
                                .clip
                                .baked(&w.scene.rig, std::slice::from_ref(&l))
                                .map_err(|e| e.to_string()),
                        },
                    })
                }
            };
            (*i, next)
        })
        .collect();
    let mut follows = Vec::new();
    for (i, n) in next {
        match n {
            Next::Done(Ok(c)) => results.push((i, Ok(c))),
            Next::Done(Err(e)) => results.push(fail(i, &e)),
            Next::Follow(f) => follows.push((i, *f)),
        }
    }
    let refs: Vec<&FollowPlan<'_>> = follows.iter().map(|f| &f.1).collect();
    let pooled = pool::fabrik(runner, &refs);
    let solved = or_alone(pooled, &mut runs, refs.len(), |k| {
        refs[k].run(runner).map_err(|e| e.to_string())
    });
    let finished: Vec<(usize, Result<Clip, String>)> = follows
        .par_iter()
        .zip(solved)
        .map(|((i, plan), out)| {
            let clip = out
                .and_then(|o| plan.finish(&o).map_err(|e| e.to_string()))
                .map(|f| f.clip)
                .map_err(|e| format!("edit {}: {e}", k + 1));
            (*i, clip)
        })
        .collect();
    results.extend(finished);
    drop(follows);
    drop(plans);
    // Jobs with contacts, each on its own: their followers' targets come
    // from their own solve, which a pooled run cannot interleave.
    for (i, w) in work.iter().enumerate() {
        if let Some(EditSpec::Trajectory(spec)) = w.job.edits.get(k) {
            if !spec.contacts.is_empty() && !failed.contains_key(&i) {
                runs += 2;
                let clip = spec.solve_with_contacts(runner, &w.scene.rig, &w.clip, &w.files[k]);
                results.push(match clip {
                    Ok(c) => (i, Ok(c)),
                    Err(e) => fail(i, &e),
                });
            }
        }
    }
    for (i, clip) in results {
        match clip {
            Ok(c) => {
                on_event(Event::Solved(edit_frames(&work[i].job.edits[k])));
                work[i].clip = c;
            }
            Err(e) => errors.push((i, e)),
        }
    }
    (runs, errors)
}

/// The pooled run's outputs per plan or, when the pooled run failed, each
/// of the `count` plans run alone by `alone` (pooled or not, a job's
/// outputs are the same; alone, each failure is its own job's).
fn or_alone<T>(
    pooled: Result<Vec<Vec<T>>, croquis_reference::kernel::RunError>,
    runs: &mut usize,
    count: usize,
    mut alone: impl FnMut(usize) -> Result<Vec<T>, String>,
) -> Vec<Result<Vec<T>, String>> {
    match pooled {
        Ok(outs) => {
            *runs += usize::from(count > 0);
            outs.into_iter().map(Ok).collect()
        }
        Err(_) => {
            *runs += count;
            (0..count).map(&mut alone).collect()
        }
    }
}

/// Runs edit `k` of every job whose edit `k` is a pose.
fn pose_round<R: Runner>(
    runner: &mut R,
    work: &mut [Work<'_>],
    k: usize,
    failed: &HashMap<usize, String>,
) -> (usize, Vec<(usize, String)>) {
    let mut errors = Vec::new();
    let mut runs = 0;
    for (i, w) in work.iter_mut().enumerate() {
        let Some(EditSpec::Pose(spec)) = w.job.edits.get(k) else {
            continue;
        };
        if failed.contains_key(&i) {
            continue;
        }
        runs += 1;
        if let Err(e) = pose_job(runner, &w.scene, &mut w.clip, spec, &w.files[k]) {
            errors.push((i, format!("edit {}: {e}", k + 1)));
        }
    }
    (runs, errors)
}

/// One line-of-action pose, keyed into `clip`.
fn pose_job<R: Runner>(
    runner: &mut R,
    scene: &ImportedScene,
    clip: &mut Clip,
    spec: &PoseSpec,
    files: &SpecFiles,
) -> Result<(), String> {
    let rig = &scene.rig;
    let frame = spec.frame;
    let near = frame.round() as i32;
    let camera = match &files.camera {
        Some(c) => *c,
        None => framing_camera(rig, clip, (near, near), spec::VIEWPORT),
    };
    let pose = clip.sample(rig, frame);
    let points: Vec<Vec2> = spec.stroke.iter().map(|&p| Vec2::from(p)).collect();
    let options = spec.options();
    let drawn = pose_by_stroke(runner, rig, &pose, &camera, &points, &options)
        .map_err(|e| e.to_string())?;
    clip.key_pose(rig, frame, &drawn.posed.pose)
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The job's files and their bytes.
fn encode(w: &Work<'_>) -> Result<Files, String> {
    let format = match w.job.format {
        OutputFormat::Glb => Format::Glb,
        OutputFormat::Gltf => Format::Gltf,
        OutputFormat::Bvh => Format::Bvh,
        OutputFormat::Json => {
            let text = serde_json::to_vec_pretty(&w.clip).map_err(|e| e.to_string())?;
            return Ok(vec![(w.job.output.clone(), text)]);
        }
    };
    let options = ExportOptions {
        format,
        source_clip: w.job.clip,
        slot: AnimationSlot::Replace,
    };
    let bin = w.job.output.with_extension("bin");
    let bin_name = bin
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("clip.bin");
    let encoded =
        export::encode(&w.scene, &w.clip, &[], &options, bin_name).map_err(|e| e.to_string())?;
    let mut files = vec![(w.job.output.clone(), encoded.main)];
    if let Some((_, bytes)) = encoded.companion {
        files.push((bin, bytes));
    }
    Ok(files)
}

/// Writes a job's files (companion first, each atomically); returns
/// their names.
fn save(out: &Path, files: &[(PathBuf, Vec<u8>)]) -> Result<Vec<PathBuf>, String> {
    for (path, bytes) in files.iter().rev() {
        let full = out.join(path);
        if let Some(parent) = path.parent() {
            export::create_folders_inside(out, parent)
                .map_err(|e| format!("{}: {e}", full.display()))?;
        }
        export::write_new(&full, bytes).map_err(|e| format!("{}: {e}", full.display()))?;
    }
    Ok(files.iter().map(|(p, _)| p.clone()).collect())
}

/// An input file, the rig JSON laid over it and its up axis: jobs sharing
/// all three share one load.
type InputKey<'a> = (&'a Path, Option<&'a Path>, Up);

/// A job's input with its rig JSON (if any) laid over the skeleton.
fn load_input(path: &Path, rig: Option<&Path>, up: Up) -> Result<ImportedScene, String> {
    let options = ImportOptions {
        up,
        ..ImportOptions::default()
    };
    let mut scene = import::load(path, &options).map_err(|e| e.to_string())?;
    if let Some(rig) = rig {
        let at = |e: crate::model::error::ModelError| format!("rig {}: {e}", rig.display());
        let metadata = crate::model::rig::Rig::from_json_file(rig).map_err(at)?;
        scene.rig = scene.rig.overlay(&metadata).map_err(at)?;
    }
    Ok(scene)
}
