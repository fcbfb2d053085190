//! `croquis batch JOBS --out DIR`: many re-animation jobs through one
//! engine, their kernel work pooled (the library's [`batch::run`];
//! docs/batch.md). Exit 0 when every job is done or skipped, 2 when some
//! failed, 1 when the manifest itself is invalid.

use crate::CliError;
use croquis_engine::batch::manifest::Manifest;
use croquis_engine::batch::{self, Event, Report, RunOptions, Status};
use croquis_engine::Engine;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ProgressArg {
    /// A progress bar on stderr when it is a terminal.
    Bar,
    /// One JSON line per finished, failed or skipped job on stdout.
    Jsonl,
    /// Only the summary.
    None,
}

/// Arguments of `croquis batch`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  croquis batch jobs.json --out results/            # every job, kernels pooled across jobs\n  \
croquis batch jobs.json --out results/ --resume   # skip the jobs already done\n  \
croquis batch jobs.json --out results/ --shard 2/8 --progress jsonl\n\n\
A manifest lists jobs: {\"jobs\": [{\"id\": \"walk1\", \"input\": \"walk.bvh\", \"edit\": {\"trajectory\": {...}}}]};\n\
each edit takes the same fields as `croquis trajectory` / `croquis pose`."
)]
pub(crate) struct BatchArgs {
    /// The manifest: `.toml` or `.json` (docs/batch.md).
    jobs: PathBuf,
    /// Output folder; job outputs are relative to it.
    #[arg(long)]
    out: PathBuf,
    /// Skip jobs already done from the same inputs (the folder's ledger),
    /// redo the rest.
    #[arg(long)]
    resume: bool,
    /// Run shard K of N (`K/N`, 1-based): every N-th job from the K-th.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Progress display.
    #[arg(long, value_enum, default_value_t = ProgressArg::Bar)]
    progress: ProgressArg,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}` is not K/N"))?;
    let num = |v: &str| v.trim().parse::<usize>().map_err(|e| format!("`{v}`: {e}"));
    let (k, n) = (num(k)?, num(n)?);
    if k == 0 || k > n {
        return Err(format!("shard {k}/{n}: K must be 1..=N"));
    }
    Ok((k, n))
}

/// What the run exits with.
pub(crate) enum Outcome {
    /// Every job done or skipped.
    AllDone,
    /// Some jobs failed.
    SomeFailed,
}

/// Runs the subcommand. A manifest error is a `CliError` (exit 1).
pub(crate) fn run(
    engine: &mut Engine,
    args: &BatchArgs,
    backend: &str,
) -> Result<Outcome, CliError> {
    let manifest = Manifest::load(&args.jobs).map_err(|e| CliError::Usage(e.to_string()))?;
    let options = RunOptions {
        resume: args.resume,
        shard: args.shard,
        backend: backend.to_owned(),
    };
    let jsonl = args.progress == ProgressArg::Jsonl;
    let bar = (args.progress == ProgressArg::Bar && std::io::stderr().is_terminal()).then(|| {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} {msg:8} [{bar:30}] {pos}/{len} frames, {per_sec}, ETA {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    });
    let mut on_event = |event: Event<'_>| match event {
        Event::Planned { frames, .. } => {
            if let Some(b) = &bar {
                b.set_length(frames as u64);
            }
        }
        Event::Stage(name) => {
            if let Some(b) = &bar {
                b.set_message(name);
            }
        }
        Event::Solved(frames) => {
            if let Some(b) = &bar {
                b.inc(frames as u64);
            }
        }
        Event::Finished(outcome) => {
            if let (Some(b), Status::Failed(why)) = (&bar, &outcome.status) {
                b.println(format!("job {}: {why}", outcome.id));
            }
            for warning in &outcome.warnings {
                match &bar {
                    Some(b) => b.println(format!("job {}: warning: {warning}", outcome.id)),
                    None if !jsonl => eprintln!("job {}: warning: {warning}", outcome.id),
                    None => {}
                }
            }
            if jsonl {
                let (status, error) = match &outcome.status {
                    Status::Done => ("done", None),
                    Status::Skipped => ("skipped", None),
                    Status::Failed(e) => ("failed", Some(e.as_str())),
                };
                let line = serde_json::json!({
                    "job": outcome.id, "status": status, "error": error,
                    "files": outcome.files, "frames": outcome.frames, "seconds": outcome.seconds,
                    "warnings": outcome.warnings,
                });
                out!("{line}");
            }
        }
    };
    let report = batch::run(engine, &manifest, &args.out, &options, &mut on_event)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    summary(&report, jsonl);
    let (_, _, failed) = report.counts();
    Ok(if failed == 0 {
        Outcome::AllDone
    } else {
        Outcome::SomeFailed
    })
}

/// The summary table: jobs by status, failures by name, time per stage.
/// On stderr when stdout carries JSON lines.
fn summary(report: &Report, jsonl: bool) {
    let (done, skipped, failed) = report.counts();
    let mut lines = vec![format!(
        "batch: {done} done, {skipped} skipped, {failed} failed; {} kernel batches, {:.3} s in kernels",
        report.kernel_runs,
        report.kernel_time.as_secs_f64()
    )];
    for o in &report.outcomes {
        if let Status::Failed(why) = &o.status {
            lines.push(format!("  failed {}: {why}", o.id));
        }
    }
    let total: f64 = report.stages.iter().map(|s| s.1.as_secs_f64()).sum();
    lines.push(format!("  {:<6} {:>9} {:>6}", "stage", "seconds", "share"));
    for (name, d) in &report.stages {
        let s = d.as_secs_f64();
        lines.push(format!(
            "  {name:<6} {s:>9.3} {:>5.1}%",
            100.0 * s / total.max(1e-9)
        ));
    }
    for line in lines {
        if jsonl {
            eprintln!("{line}");
        } else {
            out!("{line}");
        }
    }
}
