//! `jamflow bench`: benchmarks of the kernels against their speed targets (BENCHMARKS.md).
//!
//! `jamflow bench <what> [--repeats N] [--threads 1,2] [--json]`, `what` one of
//! - `overlap`: ns per [`geom::overlap`] call per shape pair, on overlapping pairs (volume and
//!   all gradients), shallow contacts and rejected pairs (bounding spheres overlap, grains do
//!   not), via [`geom::overlap::bench_support`]; one thread.
//! - `pairs`: the cell-list pair search at N = 400, 1600, 6400 ([`cell::bench_support`]).
//! - `evaluate`: one evaluation of the generalized enthalpy H and its gradient
//!   ([`sim::Enthalpy`] as a [`sim::minimize::Objective`]) of jammed packings of tetrahedra,
//!   cubes and s = 0.5 grains at N = 100, 400, 1600: ns per neighbour-list pair and per
//!   contact, the fitted exponent b of t ∝ N^b, and the speedup of each thread count over the
//!   first (rayon thread pools).
//! - `analysis`: [`analysis::synthetic::bench_analysis`] at N = 1600 on one thread, cold (in a
//!   fresh process, the random S2 baseline not yet memoised) and warm.
//! - `jam`: [`sim::protocol::jam`] of N = 100, 400 tetrahedra at p_ext = 1e-4 (and 1600 with
//!   `--full`): wall time, iterations, evaluations.
//! - `pipeline`: the orchestrator on a generated study of 8404 tiny tasks (no-op run, check,
//!   plan, per-task executor overhead, files per cache entry; `--write-only` writes the study):
//!   see [`super::bench_pipeline`].
//! - `all`: every section above but `pipeline` (and without the `--full` items).
//!
//! Timing on a shared, noisy machine: every number is a median over `--repeats` samples, the
//! variants being compared are interleaved within each repeat (so a burst of load hits all of
//! them alike), and ratios (thread speedups) are medians of per-repeat ratios. Single-thread
//! rows also report the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`, `pipeline::cputime`),
//! which other processes inflate less than wall time. Nothing here asserts on a timing: each row
//! is compared with its target and reported as met or not met.
//!
//! Dense packings for `evaluate`: one jam of N = 100 grains per shape at p_ext = 1e-4 (seed 1,
//! default options), cached as extended XYZ in `--cache` (default `$TMPDIR/jamflow-bench`);
//! N = 400 and 1600 are its 2×2×1 and 4×2×2 periodic supercells, which are jammed states too
//! (every image is force- and torque-balanced, σ_int unchanged) with the same contacts per
//! grain, so the N-scaling measures the code and not a change of structure.
//!
//! Exit codes: 0 after a completed run (targets not met are data, not failures), 1 if a
//! benchmark could not run (a library error), 2 for bad arguments.

mod analysis;
mod evaluate;
mod harness;
mod jam;
mod overlap;
mod pairs;

use std::path::PathBuf;

use serde_json::{json, Value};

use super::BadInput;
use analysis::{analysis_once, bench_analysis};
use evaluate::bench_evaluate;
use harness::{fmt_load, load_average, machine_json, print_table, utc_now};
pub(super) use harness::{Row, Section, Target};
use jam::bench_jam;
use overlap::bench_overlap;
use pairs::bench_pairs;

/// Which benchmark to run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum What {
    /// The overlap kernel per shape pair.
    Overlap,
    /// The cell-list pair search.
    Pairs,
    /// One enthalpy + gradient evaluation of jammed packings.
    Evaluate,
    /// The full analysis of a 1600-grain snapshot.
    Analysis,
    /// Full jams of tetrahedra at p_ext = 1e-4.
    Jam,
    /// The orchestrator on a generated study of thousands of tiny tasks.
    Pipeline,
    /// Every section but pipeline (without the --full items).
    All,
    /// Internal: one cold analysis timing in this fresh process, printed as JSON.
    #[value(hide = true)]
    AnalysisCold,
}

/// Arguments of `jamflow bench`.
#[derive(clap::Args)]
pub struct Args {
    /// What to benchmark.
    #[arg(value_enum)]
    pub what: What,
    /// Samples per measurement (the median is reported). Jams of N ≥ 400 run once.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Thread counts compared in `evaluate` (comma-separated; the first is the baseline).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Print the results as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Include the long items (the N = 1600 jam).
    #[arg(long)]
    pub full: bool,
    /// overlap: seeded pose pairs per class (overlapping, contact, rejected).
    #[arg(long, default_value_t = 512)]
    pub pairs: usize,
    /// overlap: minimum seconds of timing per class and repeat.
    #[arg(long, default_value_t = 0.1, value_parser = super::finite)]
    pub seconds: f64,
    /// Seed of the benchmark inputs.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory caching the jammed packings of `evaluate` (default `$TMPDIR/jamflow-bench`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// pipeline: realizations of the generated study (a multiple of 10; 7 tasks each).
    #[arg(long, default_value_t = 1200)]
    pub realizations: usize,
    /// pipeline: directory of the generated study and its caches (default
    /// `$TMPDIR/jamflow-bench-pipeline/R<realizations>`).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// pipeline: cores of the runs (`-j`).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// pipeline: reuse a complete cache instead of timing a first run from an empty one.
    #[arg(long)]
    pub keep_cache: bool,
    /// pipeline: only write the study (its directory is printed) and exit.
    #[arg(long)]
    pub write_only: bool,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg))
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    if args.repeats == 0 {
        return Err(bad("--repeats must be at least 1".into()));
    }
    if args.threads.is_empty() || args.threads.contains(&0) {
        return Err(bad("--threads must be a list of positive thread counts, e.g. 1,2".into()));
    }
    if args.pairs == 0 {
        return Err(bad("--pairs must be at least 1".into()));
    }
    if !(args.seconds.is_finite() && args.seconds >= 0.0) {
        return Err(bad(format!("--seconds = {} must be finite and >= 0", args.seconds)));
    }
    if args.what == What::Pipeline
        && (args.realizations == 0 || !args.realizations.is_multiple_of(10))
    {
        return Err(bad(format!(
            "--realizations {}: expected a positive multiple of 10 (5 sizes x 2 cells x seeds)",
            args.realizations
        )));
    }
    if args.jobs == 0 || args.jobs > pipeline::cli::MAX_JOBS {
        return Err(bad(format!(
            "--jobs {}: expected 1 to {}",
            args.jobs,
            pipeline::cli::MAX_JOBS
        )));
    }
    if args.what == What::Pipeline && args.write_only {
        let dir = super::bench_pipeline::bench_dir(&args);
        super::bench_pipeline::write_study(&dir, args.realizations)?;
        println!("{}", dir.join("pipeline.yaml").display());
        return Ok(0);
    }
    if args.what == What::AnalysisCold {
        let (wall, cpu) = analysis_once(args.seed)?;
        println!(
            "{}",
            json!({ "wall_seconds": wall, "cpu_seconds": if cpu.is_finite() { json!(cpu) } else { Value::Null } })
        );
        return Ok(0);
    }
    let date = utc_now();
    let load_start = load_average();
    let which: Vec<What> = match args.what {
        What::All => vec![What::Overlap, What::Pairs, What::Evaluate, What::Analysis, What::Jam],
        w => vec![w],
    };
    let mut sections = Vec::new();
    for w in which {
        let s = match w {
            What::Overlap => bench_overlap(&args),
            What::Pairs => bench_pairs(&args),
            What::Evaluate => bench_evaluate(&args),
            What::Analysis => bench_analysis(&args),
            What::Jam => bench_jam(&args),
            What::Pipeline => super::bench_pipeline::bench_pipeline(&args),
            What::All | What::AnalysisCold => unreachable!("expanded above"),
        }?;
        if !args.json {
            eprintln!(
                "bench: {} done in {:.1} s (load {})",
                s.name,
                s.wall_seconds,
                fmt_load(load_average())
            );
        }
        sections.push(s);
    }
    let machine = machine_json(load_start, load_average(), &date);
    if args.json {
        let secs: serde_json::Map<String, Value> = sections
            .iter()
            .map(|s| {
                (
                    s.name.to_string(),
                    json!({
                        "notes": s.notes,
                        "wall_seconds": s.wall_seconds,
                        "rows": s.rows.iter().map(Row::to_json).collect::<Vec<_>>(),
                    }),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "schema": "jamflow.bench/1",
                "machine": machine,
                "args": { "repeats": args.repeats, "threads": args.threads, "full": args.full, "pairs": args.pairs,
                          "seconds": args.seconds, "seed": args.seed, "realizations": args.realizations, "jobs": args.jobs },
                "sections": secs,
            }))?
        );
    } else {
        print_table(&machine, &sections);
    }
    Ok(0)
}
