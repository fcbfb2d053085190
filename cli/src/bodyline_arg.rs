//! `--bodyline START..END` or `--bodyline B.json` (what `croquis select
//! --save-bodyline` writes): the bodyline a stroke already chose, handed to
//! `pose`, `trajectory` and `surface` so the next command poses or edits
//! exactly what `select` picked.

use crate::{write_new, CliError};
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::bodyline::Bodyline;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file `select --save-bodyline` writes: one entry per selected piece.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BodylineFile {
    /// `"croquis-bodylines"`.
    pub format: String,
    /// The picks, in the order `select` printed them.
    pub picks: Vec<PickJson>,
}

/// One selected bodyline.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PickJson {
    /// The character's name in the scene.
    pub character: String,
    /// The frame of the selected instance (current frame or ghost).
    pub frame: f32,
    /// 0: the current frame; k > 0: the k-th ghost.
    pub ghost: usize,
    /// Bodyline score (pixels).
    pub score: f32,
    /// The bodyline's controllers, start first.
    pub bodyline: Vec<String>,
}

const FORMAT: &str = "croquis-bodylines";

/// Writes the picks for a later `--bodyline FILE`.
pub(crate) fn save(path: &Path, picks: Vec<PickJson>) -> Result<(), CliError> {
    let file = BodylineFile {
        format: FORMAT.into(),
        picks,
    };
    write_new(
        path,
        &serde_json::to_string_pretty(&file).unwrap_or_default(),
    )
}

/// The bodyline `spec` names on `rig`: `START..END` controller names, or a
/// `.json` file from `select --save-bodyline` holding one pick.
pub(crate) fn parse(rig: &Rig, spec: &str) -> Result<Bodyline, CliError> {
    let (start, end) = if spec.ends_with(".json") {
        from_file(Path::new(spec))?
    } else {
        let (a, b) = spec.split_once("..").ok_or_else(|| {
            CliError::Usage(format!(
                "--bodyline `{spec}`: give START..END controller names (e.g. `FootL..Head`) or a file from `croquis select --save-bodyline`"
            ))
        })?;
        (a.trim().to_string(), b.trim().to_string())
    };
    let start = rig.require(&start)?;
    let end = rig.require(&end)?;
    Bodyline::between(rig, start, end)
        .map_err(|e| CliError::Usage(format!("--bodyline `{spec}`: {e}")))
}

fn from_file(path: &Path) -> Result<(String, String), CliError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CliError::Io(name.clone(), e))?;
    let file: BodylineFile =
        serde_json::from_str(&text).map_err(|e| CliError::Json(name.clone(), e))?;
    if file.format != FORMAT {
        return Err(CliError::Usage(format!(
            "{name}: format `{}` is not `{FORMAT}`",
            file.format
        )));
    }
    let ends = |p: &PickJson| match (p.bodyline.first(), p.bodyline.last()) {
        (Some(a), Some(b)) => Ok((a.clone(), b.clone())),
        _ => Err(CliError::Usage(format!("{name}: an empty bodyline"))),
    };
    match file.picks.as_slice() {
        [one] => ends(one),
        picks => {
            let listed: Vec<String> = picks
                .iter()
                .filter_map(|p| {
                    Some(format!(
                        "{}: {}..{}",
                        p.character,
                        p.bodyline.first()?,
                        p.bodyline.last()?
                    ))
                })
                .collect();
            Err(CliError::Usage(format!(
                "{name} holds {} picks; give one as --bodyline START..END ({})",
                picks.len(),
                listed.join(", ")
            )))
        }
    }
}
