//! The real task runner of the pipeline: the nine task kinds of `pipeline::TaskKind` on the
//! engine (`sim`), the analysis, and the report crate.
//!
//! | kind | module | outputs |
//! | --- | --- | --- |
//! | jam, relax | [`engine`] | `packing.xyz`, `state.json` |
//! | phi_j | [`phi_j`] | `phi_j.json` |
//! | shear | [`shear`] | `shear.json`, `step_<t>.xyz`, `packing.xyz` |
//! | analyze, analyze_shear | [`analyze`] | `analysis.json`; `shear_analysis.json` |
//! | aggregate | [`aggregate`] | `<table>.parquet`, `thumbnails.json`, `shear.json` |
//! | figure | [`figures`] | `fig<id>.svg` |
//! | tables | [`tables`] | `<table>.csv`, `<table>.parquet`, `summary.*`, `README.md` |
//! | report | [`tables`] | `REPORT.md` |
//!
//! Determinism: every output depends only on the task's parameters and input files, never on
//! time, paths or thread counts, so a rerun is byte-identical and early cutoff works. Timings
//! are not in any output: the executor records each task's wall and CPU time in the cache
//! manifest, and after a run that completed the release the runner publishes them as the
//! `timings` table beside it ([`timings`]), which no task reads.
//!
//! Code fingerprints per kind are computed by `build.rs` over the sources each kind runs; the
//! report kind shares the tables kind's (its code is the report crate and `tables.rs`).

// The five modules marked `#[rustfmt::skip]` feed the code fingerprints of the paper run's
// jams, rungs and shear steps (build.rs): until the paper release they stay byte for byte as
// they are, since rustfmt moves spaces between tokens, which the fingerprints count. After the
// release, remove the marks (and the lint exceptions, which wait on code changes there) and
// run `cargo fmt --all`.
pub mod aggregate;
pub mod analyze;
#[rustfmt::skip]
pub mod engine;
pub mod figures;
pub mod records;
#[rustfmt::skip]
pub mod phi_j;
#[rustfmt::skip]
#[expect(clippy::neg_cmp_op_on_partial_ord, reason = "frozen until the paper release: `!(p > 0.0)` is meant to be true for NaN")]
pub mod shear;
#[rustfmt::skip]
pub mod state_json;
pub mod tables;
pub mod timings;
#[rustfmt::skip]
#[expect(dead_code, reason = "frozen until the paper release: `recorded_seconds` has no caller (the timings table reads `TaskResult::recorded_seconds`)")]
pub mod util;

use std::path::Path;

use pipeline::{InputArtifact, RunContext, TaskError, TaskKind, TaskRunner, TaskSpec};

/// The runner of the `jamflow` binary.
#[derive(Debug, Default, Clone, Copy)]
pub struct Runner;

impl TaskRunner for Runner {
    fn code_fingerprint(&self, kind: TaskKind) -> String {
        match kind {
            TaskKind::Jam | TaskKind::Relax => env!("JAMFLOW_FP_ENGINE"),
            TaskKind::PhiJ => env!("JAMFLOW_FP_PHI_J"),
            TaskKind::Shear => env!("JAMFLOW_FP_SHEAR"),
            TaskKind::Analyze | TaskKind::AnalyzeShear => env!("JAMFLOW_FP_ANALYSIS"),
            TaskKind::Aggregate => env!("JAMFLOW_FP_AGGREGATE"),
            TaskKind::Figure => env!("JAMFLOW_FP_FIGURE"),
            TaskKind::Tables | TaskKind::Report => env!("JAMFLOW_FP_TABLES"),
        }
        .to_string()
    }

    fn run(
        &self,
        task: &TaskSpec,
        inputs: &[InputArtifact],
        out: &Path,
        _ctx: &RunContext,
    ) -> Result<(), TaskError> {
        let r = match task.kind {
            TaskKind::Jam => engine::jam(task, out),
            TaskKind::Relax => engine::relax(task, inputs, out),
            TaskKind::PhiJ => phi_j::phi_j(task, inputs, out),
            TaskKind::Shear => shear::shear(task, inputs, out),
            TaskKind::Analyze => analyze::analyze(task, inputs, out),
            TaskKind::AnalyzeShear => analyze::analyze_shear(task, inputs, out),
            TaskKind::Aggregate => aggregate::aggregate(task, inputs, out),
            TaskKind::Figure => figures::figure(task, inputs, out),
            TaskKind::Tables => tables::tables(task, inputs, out),
            TaskKind::Report => tables::report(task, inputs, out),
        };
        r.map_err(|e| format!("{e:#}").into())
    }

    fn after_run(
        &self,
        _plan: &pipeline::Plan,
        summary: &pipeline::Summary,
        reports: &Path,
    ) -> Result<(), TaskError> {
        timings::publish(summary, reports).map_err(|e| format!("{e:#}").into())
    }
}
