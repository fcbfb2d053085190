//! Batch manifests (docs/batch.md): JSON or TOML, a list of jobs with
//! defaults set once. The whole manifest is read and checked before any
//! work: every problem is reported at once, with its line and job id.

use super::spec::EditSpec;
use crate::import::Up;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

pub use crate::export::OutputFormat;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JobFile {
    id: String,
    input: PathBuf,
    #[serde(default)]
    clip: usize,
    #[serde(default)]
    rig: Option<PathBuf>,
    #[serde(default)]
    up: Up,
    edits: Vec<EditSpec>,
    #[serde(default)]
    output: Option<PathBuf>,
    #[serde(default)]
    format: Option<OutputFormat>,
}

/// One job, checked: paths resolved, output inside the output folder.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Job {
    /// Unique id (names the job in reports and the ledger).
    pub id: String,
    /// The input clip file (resolved against the manifest's folder).
    pub input: PathBuf,
    /// Which animation of the input.
    pub clip: usize,
    /// A rig JSON laid over the input's skeleton ([`crate::model::rig::Rig::overlay`]),
    /// resolved against the manifest's folder.
    pub rig: Option<PathBuf>,
    /// The input's up axis (`"y"`, the default, or `"z"`).
    #[serde(skip_serializing_if = "Up::is_y")]
    pub up: Up,
    /// Edits, applied in order.
    pub edits: Vec<EditSpec>,
    /// Output path relative to the output folder.
    pub output: PathBuf,
    /// Output format.
    pub format: OutputFormat,
    /// Line of the job in the manifest (1-based; 0 when unknown).
    #[serde(skip)]
    pub line: usize,
}

/// A checked manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The jobs, in manifest order.
    pub jobs: Vec<Job>,
    /// The manifest's folder: relative paths in it start here.
    pub folder: PathBuf,
}

/// One problem of a manifest.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// The job, when the problem is one job's.
    pub job: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(line) = self.line {
            write!(f, "line {line}: ")?;
        }
        if let Some(job) = &self.job {
            write!(f, "job `{job}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

/// Every problem of an invalid manifest.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{} problem(s) in {}:\n  {}", problems.len(), path.display(), problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
pub struct ManifestError {
    /// The manifest file.
    pub path: PathBuf,
    /// The problems, in manifest order.
    pub problems: Vec<Problem>,
}

/// Most jobs one manifest may hold: past it, a generated manifest has
/// gone wrong.
pub const MAX_JOBS: usize = 1_000_000;

impl Manifest {
    /// Reads and checks a manifest (`.toml`, else JSON).
    pub fn load(path: &Path) -> Result<Self, ManifestError> {
        let fail = |line, message: String| ManifestError {
            path: path.to_path_buf(),
            problems: vec![Problem {
                line,
                job: None,
                message,
            }],
        };
        let text = std::fs::read_to_string(path).map_err(|e| fail(None, e.to_string()))?;
        let folder = path.parent().map_or_else(PathBuf::new, Path::to_path_buf);
        let toml = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        Self::parse(&text, toml, &folder).map_err(|problems| ManifestError {
            path: path.to_path_buf(),
            problems,
        })
    }

    /// Parses and checks manifest text; relative paths start at `folder`.
    pub fn parse(text: &str, toml: bool, folder: &Path) -> Result<Self, Vec<Problem>> {
        let one = |line, message: String| {
            vec![Problem {
                line,
                job: None,
                message,
            }]
        };
        let value: Value = if toml {
            let table: toml::Table = toml::from_str(text).map_err(|e| {
                let line = e
                    .span()
                    .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
                one(line, e.message().to_owned())
            })?;
            serde_json::to_value(table).map_err(|e| one(None, e.to_string()))?
        } else {
            serde_json::from_str(text).map_err(|e| one(Some(e.line()), e.to_string()))?
        };
        let Value::Object(mut top) = value else {
            return Err(one(Some(1), "a manifest is a table with `jobs`".into()));
        };
        let defaults = match top.remove("defaults") {
            None => Map::new(),
            Some(Value::Object(d)) => d,
            Some(_) => return Err(one(None, "`defaults` must be a table".into())),
        };
        let Some(Value::Array(jobs)) = top.remove("jobs") else {
            return Err(one(None, "a manifest needs a `jobs` list".into()));
        };
        if let Some(key) = top.keys().next() {
            return Err(one(
                None,
                format!("unknown key `{key}` (expected `defaults`, `jobs`)"),
            ));
        }
        if let Some(key) = defaults
            .keys()
            .find(|k| !["clip", "format", "rig", "up", "trajectory", "pose"].contains(&k.as_str()))
        {
            return Err(one(
                None,
                format!(
                    "unknown key `defaults.{key}` (expected clip, format, rig, up, trajectory, pose)"
                ),
            ));
        }
        if jobs.len() > MAX_JOBS {
            return Err(one(
                None,
                format!("{} jobs (at most {MAX_JOBS})", jobs.len()),
            ));
        }
        let mut problems = Vec::new();
        let mut checked = Vec::with_capacity(jobs.len());
        let mut ids = HashSet::new();
        let mut outputs = HashSet::new();
        let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
        for (k, raw) in jobs.into_iter().enumerate() {
            let id = raw
                .get("id")
                .and_then(Value::as_str)
                .map_or_else(|| format!("#{}", k + 1), str::to_owned);
            let nth = seen.entry(id.clone()).or_insert(0usize);
            let line = line_of(text, &id, *nth);
            *nth += 1;
            let mut report = |message: String| {
                problems.push(Problem {
                    line,
                    job: Some(id.clone()),
                    message,
                })
            };
            let job = match with_defaults(raw, &defaults)
                .and_then(|v| serde_json::from_value::<JobFile>(v).map_err(|e| e.to_string()))
            {
                Ok(job) => job,
                Err(e) => {
                    report(e);
                    continue;
                }
            };
            match check_job(job, folder, line.unwrap_or(0)) {
                Ok(job) => {
                    if !ids.insert(job.id.clone()) {
                        report("a job with this id comes earlier".into());
                    } else if !outputs.insert(job.output.clone()) {
                        report(format!(
                            "output {} is another job's output too",
                            job.output.display()
                        ));
                    } else {
                        checked.push(job);
                    }
                }
                Err(messages) => messages.into_iter().for_each(&mut report),
            }
        }
        if problems.is_empty() {
            Ok(Self {
                jobs: checked,
                folder: folder.to_path_buf(),
            })
        } else {
            Err(problems)
        }
    }

    /// The jobs of shard `k` of `n` (1-based): every `n`-th job from the
    /// `k`-th, in manifest order, so that `n` shards cover the manifest
    /// exactly once whatever the jobs' sizes.
    pub fn shard(&self, k: usize, n: usize) -> Vec<&Job> {
        self.jobs
            .iter()
            .enumerate()
            .filter(|(i, _)| n > 0 && i % n == k.wrapping_sub(1))
            .map(|(_, j)| j)
            .collect()
    }
}

/// The line of the `nth` (from 0) `id = "..."` naming `id`.
fn line_of(text: &str, id: &str, nth: usize) -> Option<usize> {
    let quoted = format!("\"{id}\"");
    let single = format!("'{id}'");
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.contains("id") && (l.contains(&quoted) || l.contains(&single)))
        .nth(nth)
        .map(|(i, _)| i + 1)
}

/// `job` with the manifest's defaults filled in (edits get the defaults
/// of their kind, merged table by table).
fn with_defaults(job: Value, defaults: &Map<String, Value>) -> Result<Value, String> {
    let Value::Object(mut job) = job else {
        return Err("a job is a table".into());
    };
    for key in ["clip", "format", "rig"] {
        if let (Some(v), false) = (defaults.get(key), job.contains_key(key)) {
            job.insert(key.into(), v.clone());
        }
    }
    if let Some(Value::Array(edits)) = job.get_mut("edits") {
        for edit in edits.iter_mut() {
            let kind = edit.get("kind").and_then(Value::as_str).unwrap_or_default();
            if let Some(d) = defaults.get(kind) {
                let mut merged = d.clone();
                merge(&mut merged, edit.take());
                *edit = merged;
            }
        }
    }
    Ok(Value::Object(job))
}

/// Deep merge: `over`'s keys win, tables merge key by key.
fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

fn check_job(job: JobFile, folder: &Path, line: usize) -> Result<Job, Vec<String>> {
    let mut problems = Vec::new();
    if job.id.is_empty()
        || job
            .id
            .chars()
            .any(|c| c.is_control() || c == '/' || c == '\\')
    {
        problems.push(format!(
            "id `{}` must be non-empty, without slashes",
            job.id
        ));
    }
    if job.edits.is_empty() {
        problems.push("a job needs at least one edit".into());
    }
    for (k, edit) in job.edits.iter().enumerate() {
        if let EditSpec::Trajectory(t) = edit {
            if let Err(e) = t.check() {
                problems.push(format!("edit {}: {e}", k + 1));
            }
        }
    }
    let input_format = OutputFormat::of_path(&job.input).filter(|f| *f != OutputFormat::Json);
    if input_format.is_none() {
        problems.push(format!(
            "input {} is not a .glb, .gltf or .bvh file",
            job.input.display()
        ));
    }
    let format = job
        .format
        .or_else(|| job.output.as_deref().and_then(OutputFormat::of_path))
        .or(input_format)
        .unwrap_or(OutputFormat::Json);
    let output = job
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}.{}", job.id, format.extension())));
    let inside = output
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
        && output.file_name().is_some();
    if !inside {
        problems.push(format!(
            "output {} must be a relative path inside the output folder",
            output.display()
        ));
    }
    if OutputFormat::of_path(&output) != Some(format) {
        problems.push(format!(
            "output {} does not end in .{} (its format)",
            output.display(),
            format.extension()
        ));
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    Ok(Job {
        id: job.id,
        input: folder.join(job.input),
        clip: job.clip,
        rig: job.rig.map(|r| folder.join(r)),
        up: job.up,
        edits: job.edits,
        output,
        format,
        line,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::batch::spec::EditSpec;

    /// The example of docs/batch.md parses, defaults applied.
    #[test]
    fn the_documented_example_parses() {
        let doc = include_str!("../../../docs/batch.md");
        let start = doc.find("```toml\n").expect("a TOML block") + 8;
        let end = start + doc[start..].find("```").expect("closed");
        let m = Manifest::parse(&doc[start..end], true, Path::new("/m")).expect("valid");
        assert_eq!(m.jobs.len(), 2, "two jobs");
        let walk = &m.jobs[0];
        assert_eq!(
            walk.input,
            Path::new("/m/clips/walk.bvh"),
            "relative to the manifest"
        );
        assert_eq!(walk.format, OutputFormat::Bvh, "default format");
        assert_eq!(walk.edits.len(), 2, "trajectory then pose");
        let EditSpec::Trajectory(t) = &walk.edits[0] else {
            panic!("trajectory first")
        };
        assert_eq!(t.options.rdp_tolerance, 2.0, "defaults merged");
        assert_eq!(
            m.jobs[1].output,
            Path::new("cesium-arm.glb"),
            "default output"
        );
    }

    /// A rig JSON given once in `defaults` reaches every job, resolved
    /// against the manifest's folder; a job's own wins.
    #[test]
    fn a_default_rig_reaches_every_job() {
        let pose = r#""edits": [{"kind": "pose", "frame": 1, "stroke": [[0, 0], [1, 1]]}]"#;
        let text = format!(
            r#"{{"defaults": {{"rig": "rigs/walk.json"}}, "jobs": [{{"id": "a", "input": "a.bvh", {pose}}},
               {{"id": "b", "input": "b.bvh", "rig": "own.json", {pose}}}]}}"#
        );
        let m = Manifest::parse(&text, false, Path::new("/m")).expect("valid");
        assert_eq!(
            m.jobs[0].rig.as_deref(),
            Some(Path::new("/m/rigs/walk.json"))
        );
        assert_eq!(m.jobs[1].rig.as_deref(), Some(Path::new("/m/own.json")));
    }

    #[test]
    fn shards_cover_every_job_once() {
        let jobs: Vec<String> = (0..10)
            .map(|k| format!(r#"{{"id": "j{k}", "input": "a.bvh", "edits": [{{"kind": "pose", "frame": 1, "stroke": [[0, 0], [1, 1]]}}]}}"#))
            .collect();
        let text = format!(r#"{{"jobs": [{}]}}"#, jobs.join(","));
        let m = Manifest::parse(&text, false, Path::new(".")).expect("valid");
        let mut seen: Vec<&str> = (1..=3)
            .flat_map(|k| m.shard(k, 3))
            .map(|j| j.id.as_str())
            .collect();
        seen.sort();
        let mut all: Vec<&str> = m.jobs.iter().map(|j| j.id.as_str()).collect();
        all.sort();
        assert_eq!(seen, all, "each job in exactly one shard");
        assert!(
            m.shard(0, 3).is_empty() && m.shard(4, 3).is_empty(),
            "out of range"
        );
    }
}
