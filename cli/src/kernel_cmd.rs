//! `croquis kernel NAME`: run one kernel on a JSON batch, or run every
//! backend on it and compare (CPU-vs-GPU equivalence evidence on a user's
//! own data).
//!
//! Batch JSON: `{"params": {..}, "table": [{..}, ..], "items": [{..}, ..]}`
//! with the field names of the kernel's Pod types (see `docs/batches.md`).
//! Output JSON: `{"backend": "..", "outputs": [{..}, ..]}`.

use crate::CliError;
use croquis_engine::kernels;
use croquis_engine::Kernel;
use croquis_engine::{Engine, Ran};
use serde::Deserialize;
use std::path::Path;

/// Every kernel the CLI can run, by shader name.
pub(crate) const KERNELS: &[&str] = &[
    kernels::project::Project::NAME,
    kernels::fabrik::Fabrik::NAME,
    kernels::score::Score::NAME,
    kernels::surface::Surface::NAME,
    kernels::unproject::Unproject::NAME,
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields, bound = "")]
struct Batch<K: Kernel> {
    params: K::Params,
    table: Vec<K::Table>,
    items: Vec<K::Item>,
}

/// What to do with the batch.
pub(crate) enum Mode {
    /// Run on one backend and write the outputs.
    Run(Ran),
    /// Run on every backend and compare against the kernel's tolerance.
    Compare,
}

/// Runs kernel `name`; returns the JSON to print or write, and whether the
/// comparison passed.
pub(crate) fn run(
    engine: &Engine,
    name: &str,
    input: &Path,
    mode: Mode,
) -> Result<(String, bool), CliError> {
    match name {
        "project" => run_kernel::<kernels::project::Project>(engine, input, mode),
        "fabrik" => run_kernel::<kernels::fabrik::Fabrik>(engine, input, mode),
        "surface" => run_kernel::<kernels::surface::Surface>(engine, input, mode),
        "score" => run_kernel::<kernels::score::Score>(engine, input, mode),
        "unproject" => run_kernel::<kernels::unproject::Unproject>(engine, input, mode),
        other => Err(CliError::Usage(format!(
            "unknown kernel `{other}`; known: {}",
            KERNELS.join(", ")
        ))),
    }
}

fn run_kernel<K: Kernel>(
    engine: &Engine,
    input: &Path,
    mode: Mode,
) -> Result<(String, bool), CliError> {
    let text =
        std::fs::read_to_string(input).map_err(|e| CliError::Io(input.display().to_string(), e))?;
    let batch: Batch<K> =
        serde_json::from_str(&text).map_err(|e| CliError::Json(input.display().to_string(), e))?;
    let len = croquis_engine::kernel::output_len::<K>(&batch.params, &batch.items)
        .map_err(|e| CliError::Run(e.into()))?;
    let mut session = engine.session::<K>(&batch.table)?;
    let has_gpu = session.has_gpu();
    let mut run_on = |ran: Ran| -> Result<Vec<K::Out>, CliError> {
        let mut out = vec![bytemuck::Zeroable::zeroed(); len];
        session.run_on(ran, &batch.params, &batch.items, &mut out)?;
        Ok(out)
    };
    match mode {
        Mode::Run(ran) => {
            let outputs = run_on(ran)?;
            let json = serde_json::json!({ "backend": format!("{ran:?}"), "outputs": outputs });
            Ok((json.to_string(), true))
        }
        Mode::Compare => {
            let seq = run_on(Ran::CpuSeq)?;
            let mut report = serde_json::Map::new();
            let mut pass = true;
            let mut others = vec![Ran::CpuRayon, Ran::Cpu];
            if has_gpu {
                others.push(Ran::Vulkan);
            } else {
                report.insert("vulkan".into(), "unavailable: no Vulkan device".into());
                pass = false;
            }
            for ran in others {
                let out = run_on(ran)?;
                let worst = seq
                    .iter()
                    .zip(&out)
                    .map(|(a, b)| K::difference(a, b))
                    .fold(0.0f32, |m, d| if d > m || d.is_nan() { d } else { m });
                let ok = worst <= K::tolerance();
                pass &= ok;
                report.insert(
                    format!("{ran:?}").to_lowercase(),
                    serde_json::json!({ "max_abs_difference": worst, "tolerance": K::tolerance(), "pass": ok }),
                );
            }
            let json = serde_json::json!({ "kernel": K::NAME, "outputs": seq.len(), "against_cpu_seq": report, "pass": pass });
            Ok((
                serde_json::to_string_pretty(&json).unwrap_or_default(),
                pass,
            ))
        }
    }
}
