//! `croquis kernel NAME`: run one kernel on a JSON batch, or run every
//! backend on it and compare (CPU-vs-GPU equivalence evidence on a user's
//! own data).
//!
//! Batch JSON: `{"params": {..}, "table": [{..}, ..], "items": [{..}, ..]}`
//! with the field names of the kernel's Pod types (see `docs/batches.md`),
//! or `"items_file": "items.bin"` instead of `items`: the rows as raw
//! little-endian Pod bytes (the `#[repr(C)]` layout), so a 10⁷-item batch
//! costs its Pod size, not a JSON tree. Output JSON: `{"backend": "..",
//! "outputs": [{..}, ..]}`, or with `--output O.bin` the raw output rows.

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
    #[serde(default)]
    items: Option<Vec<K::Item>>,
    /// Raw item rows, relative to the batch file.
    #[serde(default)]
    items_file: Option<std::path::PathBuf>,
}

/// Where the outputs go: JSON text, or raw rows into a `.bin` file.
pub(crate) enum Output {
    /// JSON, printed or written to this file.
    Json(Option<std::path::PathBuf>),
    /// Raw little-endian output rows.
    Raw(std::path::PathBuf),
}

/// Raw Pod rows from a file whose length must be a whole number of rows,
/// read straight into the rows (no second copy of the bytes).
fn raw_rows<T: bytemuck::Pod>(path: &Path) -> Result<Vec<T>, CliError> {
    use std::io::Read;
    let name = path.display().to_string();
    let io = |e| CliError::Io(name.clone(), e);
    let mut file = std::fs::File::open(path).map_err(io)?;
    let bytes = file.metadata().map_err(io)?.len();
    let size = std::mem::size_of::<T>() as u64;
    if bytes % size != 0 {
        return Err(CliError::Usage(format!(
            "{name}: {bytes} bytes is not a whole number of {size}-byte rows"
        )));
    }
    let count = usize::try_from(bytes / size)
        .map_err(|_| CliError::Usage(format!("{name}: too many rows for this machine")))?;
    let mut rows = vec![T::zeroed(); count];
    file.read_exact(bytemuck::cast_slice_mut::<T, u8>(&mut rows))
        .map_err(io)?;
    Ok(rows)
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
    output: &Output,
) -> Result<(String, bool), CliError> {
    match name {
        "project" => run_kernel::<kernels::project::Project>(engine, input, mode, output),
        "fabrik" => run_kernel::<kernels::fabrik::Fabrik>(engine, input, mode, output),
        "surface" => run_kernel::<kernels::surface::Surface>(engine, input, mode, output),
        "score" => run_kernel::<kernels::score::Score>(engine, input, mode, output),
        "unproject" => run_kernel::<kernels::unproject::Unproject>(engine, input, mode, output),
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
    output: &Output,
) -> Result<(String, bool), CliError> {
    let text =
        std::fs::read_to_string(input).map_err(|e| CliError::Io(input.display().to_string(), e))?;
    let batch: Batch<K> =
        serde_json::from_str(&text).map_err(|e| CliError::Json(input.display().to_string(), e))?;
    let items = match (batch.items, &batch.items_file) {
        (Some(items), None) => items,
        (None, Some(file)) => raw_rows(&input.parent().unwrap_or(Path::new(".")).join(file))?,
        _ => {
            return Err(CliError::Usage(format!(
                "{}: give exactly one of `items` and `items_file`",
                input.display()
            )))
        }
    };
    let batch = (batch.params, batch.table, items);
    let (params, table, items) = (&batch.0, &batch.1, &batch.2);
    let len = croquis_engine::kernel::output_len::<K>(params, items)
        .map_err(|e| CliError::Run(e.into()))?;
    let mut session = engine.session::<K>(table)?;
    let has_gpu = session.has_gpu();
    let works = items.len();
    let mut run_on = |ran: Ran| -> Result<Vec<K::Out>, CliError> {
        let mut out = vec![bytemuck::Zeroable::zeroed(); len];
        crate::progress::step(&format!("{} on {ran} ({works} items)", K::NAME), || {
            session.run_on(ran, params, items, &mut out)
        })?;
        Ok(out)
    };
    match (mode, output) {
        (Mode::Run(ran), Output::Raw(path)) => {
            let outputs = run_on(ran)?;
            croquis_engine::export::write_new(path, bytemuck::cast_slice(&outputs))
                .map_err(|e| CliError::Io(path.display().to_string(), e))?;
            let json = serde_json::json!({ "backend": format!("{ran:?}"), "outputs": outputs.len(),
                "file": path.display().to_string(), "row_bytes": std::mem::size_of::<K::Out>() });
            Ok((json.to_string(), true))
        }
        (Mode::Run(ran), Output::Json(_)) => {
            let outputs = run_on(ran)?;
            let json = serde_json::json!({ "backend": format!("{ran:?}"), "outputs": outputs });
            Ok((json.to_string(), true))
        }
        (Mode::Compare, _) => {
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
