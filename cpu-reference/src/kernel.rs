//! The seam every data-parallel kernel goes through.
//!
//! A kernel is a pure function from one *work item* (a fixed number of input
//! rows) to a fixed number of output rows, with read access to a resident
//! *table* (cameras, rest chains…) and batch-wide parameters. The same
//! `#[repr(C)]` Pod types feed the CPU drivers below and the compute shader
//! `shaders/<NAME>.comp`, so a host can keep the table resident on a device
//! and send only the items that changed.

use crate::layout::FieldLayout;
use bytemuck::Pod;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// What every Pod batch row needs: GPU layout, thread safety, JSON batches.
pub trait Row: Pod + Send + Sync + FieldLayout + Serialize + DeserializeOwned {}
impl<T: Pod + Send + Sync + FieldLayout + Serialize + DeserializeOwned> Row for T {}

/// One data-parallel kernel: its Pod batch layout and its per-item function.
pub trait Kernel: Sized + 'static {
    /// Shader stem: the GPU twin lives in `shaders/<NAME>.comp`.
    const NAME: &'static str;
    /// Batch-wide parameters (push constants on the GPU).
    type Params: Row;
    /// Resident rows shared by every item (binding 0 on the GPU).
    type Table: Row;
    /// Input rows (binding 1 on the GPU).
    type Item: Row;
    /// Output rows (binding 2 on the GPU).
    type Out: Row;

    /// Input rows consumed by one work item (one GPU invocation).
    fn inputs_per_work(_params: &Self::Params) -> usize {
        1
    }

    /// Output rows produced by one work item.
    fn outputs_per_work(_params: &Self::Params) -> usize {
        1
    }

    /// The compile-time variant of the shader this batch should run on
    /// the resident `table`, as `(NAME, value)`, if the shader declares
    /// variants (`// croquis:variants NAME=…`, see `shaders/build.rs`): the
    /// GPU backend then runs the build with `#define NAME value`, falling
    /// back to the plain build when no such variant was compiled. `None`
    /// (the default) runs the plain build. A variant may serve only the
    /// tables this says it fits, so that it need not carry the general code.
    fn variant(_params: &Self::Params, _table: &[Self::Table]) -> Option<(&'static str, u32)> {
        None
    }

    /// Checks the batch-wide parameters against the resident table, before
    /// any backend runs: a count that disagrees with the table would make
    /// the shader read past it. Item indices past the table are not an
    /// error here: each kernel flags those items on every backend.
    fn check_table(_params: &Self::Params, _table: &[Self::Table]) -> Result<(), BatchError> {
        Ok(())
    }

    /// Checks the input rows' values before any backend runs (none by
    /// default): for kernels whose arithmetic overflows on some inputs.
    fn check_items(_params: &Self::Params, _items: &[Self::Item]) -> Result<(), BatchError> {
        Ok(())
    }

    /// What [`Kernel::run_cpu_fast`] runs, for logs ("rayon" by default).
    const CPU_DRIVER: &'static str = "rayon";

    /// The kernel's fastest CPU driver, bit-identical to [`Kernel::eval`]
    /// item by item: rayon over `eval` unless a kernel has better (FABRIK
    /// runs SIMD blocks). Only [`CpuRunner::Fast`] calls it, once the batch
    /// passed [`validate`], so it does not check it again (a second scan of
    /// the items cost a fifth of a short FABRIK batch).
    fn run_cpu_fast(
        params: &Self::Params,
        table: &[Self::Table],
        input: &[Self::Item],
        out: &mut [Self::Out],
    ) -> Result<(), BatchError> {
        par_eval::<Self>(params, table, input, out);
        Ok(())
    }

    /// Largest absolute difference per output scalar that CPU and GPU may
    /// show on the same batch (used by `croquis kernel --compare`).
    fn tolerance() -> f32;

    /// Largest absolute difference between two outputs' scalars; infinite
    /// when a discrete field (flag, index) differs.
    fn difference(a: &Self::Out, b: &Self::Out) -> f32;

    /// The per-item function: reads `input` (one work item's rows) and writes
    /// `out` (its output rows).
    fn eval(
        params: &Self::Params,
        table: &[Self::Table],
        input: &[Self::Item],
        out: &mut [Self::Out],
    );
}

/// Why a batch cannot run.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum BatchError {
    /// The item count is not a whole number of work items.
    #[error(
        "kernel {kernel}: {items} input rows is not a multiple of {per_work} rows per work item"
    )]
    RaggedInput {
        /// Kernel name.
        kernel: &'static str,
        /// Input rows given.
        items: usize,
        /// Rows one work item needs.
        per_work: usize,
    },
    /// The output slice does not match the work count.
    #[error("kernel {kernel}: output holds {got} rows, the batch writes {expected}")]
    OutputSize {
        /// Kernel name.
        kernel: &'static str,
        /// Rows expected.
        expected: usize,
        /// Rows given.
        got: usize,
    },
    /// The batch asks for more output than any caller should allocate.
    #[error("kernel {kernel}: {works} work items × {per_work} output rows is past the {max_bytes}-byte bound on one batch's output")]
    OutputTooLarge {
        /// Kernel name.
        kernel: &'static str,
        /// Work items.
        works: usize,
        /// Output rows per work item.
        per_work: usize,
        /// The bound, [`MAX_OUTPUT_BYTES`].
        max_bytes: usize,
    },
    /// An input row holds a value the kernel cannot compute with.
    #[error("kernel {kernel}: items[{row}].{field} is {value}, expected a finite value of magnitude at most {max:e}")]
    ItemValue {
        /// Kernel name.
        kernel: &'static str,
        /// The row.
        row: usize,
        /// The field.
        field: &'static str,
        /// The offending value.
        value: f32,
        /// The largest magnitude accepted.
        max: f32,
    },
    /// A per-work row count of zero cannot describe a batch.
    #[error("kernel {kernel}: parameters give zero rows per work item")]
    EmptyWork {
        /// Kernel name.
        kernel: &'static str,
    },
    /// A count in the parameters disagrees with the table's rows.
    #[error("kernel {kernel}: params.{field} is {params} but the table holds {table} rows")]
    TableCount {
        /// Kernel name.
        kernel: &'static str,
        /// The parameter.
        field: &'static str,
        /// Its value.
        params: usize,
        /// Rows in the table.
        table: usize,
    },
    /// A real-valued parameter is NaN, infinite or out of its range.
    #[error("kernel {kernel}: params.{field} is {value}, expected {expected}")]
    ParamValue {
        /// Kernel name.
        kernel: &'static str,
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f32,
        /// What it takes.
        expected: &'static str,
    },
    /// A table row breaks a rule of the kernel's table layout.
    #[error("kernel {kernel}: table[{row}]: {problem}")]
    TableRow {
        /// Kernel name.
        kernel: &'static str,
        /// The row.
        row: usize,
        /// The rule it breaks.
        problem: &'static str,
    },
    /// A parameter is past what the kernel supports.
    #[error("kernel {kernel}: params.{field} is {value}, at most {max} is supported")]
    ParamRange {
        /// Kernel name.
        kernel: &'static str,
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: u64,
        /// The largest value supported.
        max: u64,
    },
}

/// The seam's one validation of a batch, run by every runner before any
/// backend sees it: the parameters against the table
/// ([`Kernel::check_table`]) and the row counts ([`work_count`]). Returns
/// the number of work items.
pub fn validate<K: Kernel>(
    params: &K::Params,
    table: &[K::Table],
    input: &[K::Item],
    out_len: usize,
) -> Result<usize, BatchError> {
    K::check_table(params, table)?;
    let works = work_count::<K>(params, input, out_len)?;
    K::check_items(params, input)?;
    Ok(works)
}

/// A table-length check for [`Kernel::check_table`]: `params.field` must
/// equal the table's rows.
pub fn table_count<K: Kernel>(
    field: &'static str,
    params: u32,
    table: usize,
) -> Result<(), BatchError> {
    if params as usize == table {
        Ok(())
    } else {
        Err(BatchError::TableCount {
            kernel: K::NAME,
            field,
            params: params as usize,
            table,
        })
    }
}

/// Most output bytes one batch may ask for (2 GiB): parameters decoded
/// from a file size the output their caller allocates, so they are bounded.
pub const MAX_OUTPUT_BYTES: usize = 1 << 31;

/// Output rows a batch writes: what a caller allocates before a run.
/// Refuses a ragged input, a zero per-work count and an output past
/// [`MAX_OUTPUT_BYTES`].
pub fn output_len<K: Kernel>(params: &K::Params, input: &[K::Item]) -> Result<usize, BatchError> {
    let per_in = K::inputs_per_work(params);
    let per_out = K::outputs_per_work(params);
    if per_in == 0 || per_out == 0 {
        return Err(BatchError::EmptyWork { kernel: K::NAME });
    }
    if input.len() % per_in != 0 {
        return Err(BatchError::RaggedInput {
            kernel: K::NAME,
            items: input.len(),
            per_work: per_in,
        });
    }
    let works = input.len() / per_in;
    works
        .checked_mul(per_out)
        .filter(|rows| rows.saturating_mul(std::mem::size_of::<K::Out>()) <= MAX_OUTPUT_BYTES)
        .ok_or(BatchError::OutputTooLarge {
            kernel: K::NAME,
            works,
            per_work: per_out,
            max_bytes: MAX_OUTPUT_BYTES,
        })
}

/// Number of work items in `input`, checking `out` has room for all of them.
pub fn work_count<K: Kernel>(
    params: &K::Params,
    input: &[K::Item],
    out_len: usize,
) -> Result<usize, BatchError> {
    let expected = output_len::<K>(params, input)?;
    if out_len != expected {
        return Err(BatchError::OutputSize {
            kernel: K::NAME,
            expected,
            got: out_len,
        });
    }
    Ok(input.len() / K::inputs_per_work(params))
}

/// A batch that passed [`validate`], with its work count: a runner that
/// checks a batch at its seam hands this on ([`CpuRunner::run_checked`]),
/// so no layer below checks it again (the item scan reads the whole
/// batch: at 100 000 chains of 16 joints, about a tenth of a FABRIK run).
pub struct Checked<'a, K: Kernel> {
    params: &'a K::Params,
    table: &'a [K::Table],
    items: &'a [K::Item],
    works: usize,
}

impl<'a, K: Kernel> Checked<'a, K> {
    /// Validates the batch for an output of `out_len` rows ([`validate`]).
    pub fn new(
        params: &'a K::Params,
        table: &'a [K::Table],
        items: &'a [K::Item],
        out_len: usize,
    ) -> Result<Self, BatchError> {
        let works = validate::<K>(params, table, items, out_len)?;
        Ok(Self {
            params,
            table,
            items,
            works,
        })
    }

    /// Work items in the batch.
    pub fn works(&self) -> usize {
        self.works
    }

    /// The batch's parameters.
    pub fn params(&self) -> &'a K::Params {
        self.params
    }

    /// The batch's item rows.
    pub fn items(&self) -> &'a [K::Item] {
        self.items
    }
}

/// Runs a kernel on one thread: the reference order.
fn seq_eval<K: Kernel>(
    params: &K::Params,
    table: &[K::Table],
    input: &[K::Item],
    out: &mut [K::Out],
) {
    let (per_in, per_out) = (K::inputs_per_work(params), K::outputs_per_work(params));
    for (i, o) in input
        .chunks_exact(per_in)
        .zip(out.chunks_exact_mut(per_out))
    {
        K::eval(params, table, i, o);
    }
}

/// Runs a kernel with rayon over the same per-item function.
fn par_eval<K: Kernel>(
    params: &K::Params,
    table: &[K::Table],
    input: &[K::Item],
    out: &mut [K::Out],
) {
    let (per_in, per_out) = (K::inputs_per_work(params), K::outputs_per_work(params));
    input
        .par_chunks_exact(per_in)
        .zip(out.par_chunks_exact_mut(per_out))
        .with_min_len(256)
        .for_each(|(i, o)| K::eval(params, table, i, o));
}

/// Where a batch ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ran {
    /// CPU, the per-item function on one thread (the reference order).
    CpuSeq,
    /// CPU, the per-item function under rayon.
    CpuRayon,
    /// CPU, the kernel's fastest driver ([`Kernel::run_cpu_fast`]).
    Cpu,
    /// The Vulkan device.
    Vulkan,
}

impl std::fmt::Display for Ran {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::CpuSeq => "cpu-seq",
            Self::CpuRayon => "cpu-rayon",
            Self::Cpu => "cpu",
            Self::Vulkan => "vulkan",
        })
    }
}

/// Why a [`Runner`] could not run a batch.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The batch is inconsistent; no backend ran it.
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// The backend failed (device lost, allocation, …).
    #[error("{backend} backend: {source}")]
    Backend {
        /// Which backend.
        backend: &'static str,
        /// Its error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The one way any code runs a kernel batch: every tool takes a runner, so
/// every tool runs on every backend. Implemented by [`CpuRunner`] here and
/// by the engine (Vulkan, routed by size, tables kept resident).
pub trait Runner {
    /// Runs kernel `K` on `items` with the resident `table`, writing
    /// `out` (exactly [`Kernel::outputs_per_work`] rows per work item);
    /// returns where it ran.
    fn run<K: Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<Ran, RunError>;
}

impl<R: Runner> Runner for &mut R {
    fn run<K: Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<Ran, RunError> {
        (**self).run::<K>(params, table, items, out)
    }
}

/// The CPU reference as a runner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CpuRunner {
    /// The per-item function on one thread: the reference order.
    Seq,
    /// The per-item function under rayon.
    Rayon,
    /// Each kernel's fastest CPU driver ([`Kernel::run_cpu_fast`]).
    #[default]
    Fast,
}

impl CpuRunner {
    /// What this runner reports as [`Ran`].
    pub fn ran(self) -> Ran {
        match self {
            Self::Seq => Ran::CpuSeq,
            Self::Rayon => Ran::CpuRayon,
            Self::Fast => Ran::Cpu,
        }
    }

    /// Runs a batch checked already into `out`, which must have the
    /// length it was checked for (only the lengths are compared again).
    pub fn run_checked<K: Kernel>(
        self,
        batch: &Checked<K>,
        out: &mut [K::Out],
    ) -> Result<Ran, RunError> {
        let &Checked {
            params,
            table,
            items,
            ..
        } = batch;
        work_count::<K>(params, items, out.len())?;
        match self {
            Self::Seq => seq_eval::<K>(params, table, items, out),
            Self::Rayon => par_eval::<K>(params, table, items, out),
            Self::Fast => K::run_cpu_fast(params, table, items, out)?,
        }
        Ok(self.ran())
    }
}

impl Runner for CpuRunner {
    fn run<K: Kernel>(
        &mut self,
        params: &K::Params,
        table: &[K::Table],
        items: &[K::Item],
        out: &mut [K::Out],
    ) -> Result<Ran, RunError> {
        self.run_checked(&Checked::<K>::new(params, table, items, out.len())?, out)
    }
}
