//! The `timings` table: the machine times of a run's tasks, published beside the data release
//! by the runner's `after_run` hook, not by a task. A task's outputs must depend on its inputs
//! only (byte-identical reruns, the same release bytes and cache keys on every machine), and
//! times do not; so they reach the release here, from what the cache recorded for the run that
//! produced each entry (`pipeline::TaskResult::recorded_seconds`).
//!
//! Written when the run completed the `tables` task (the release it belongs to), one row per
//! task that completed in the run, cached or not; a run of other targets leaves the last
//! release and its timings as they are.

use std::path::Path;

use anyhow::{anyhow, Result};

use pipeline::exec::{Outcome, Summary};
use report::result_tables::TimingRow;
use report::{CsvFormat, Table};

/// Whether `summary` completed the release (`tables`).
fn completed_release(summary: &Summary) -> bool {
    summary.get("tables").is_some_and(|t| {
        matches!(t.outcome, Outcome::Cached | Outcome::CachedByOther | Outcome::Ran { .. })
    })
}

/// The timing rows of the completed tasks of `summary`.
pub fn timing_rows(summary: &Summary) -> Vec<TimingRow> {
    summary
        .tasks
        .iter()
        .filter_map(|t| {
            Some(TimingRow {
                task: t.name.clone(),
                kind: t.kind.as_str().to_string(),
                cache_key: t.key.clone()?,
                wall_s: t.recorded_seconds?,
                cpu_s: t.recorded_cpu_seconds,
            })
        })
        .collect()
}

/// Write `<reports>/data/timings.csv` and `.parquet` if `summary` completed the release.
pub fn publish(summary: &Summary, reports: &Path) -> Result<()> {
    if !completed_release(summary) {
        return Ok(());
    }
    let dir = reports.join("data");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow!("{}: {e}", dir.display()))?;
    let t = Table::from_rows(&timing_rows(summary));
    t.write_csv(&dir, CsvFormat::default()).map_err(|e| anyhow!("writing the timings: {e}"))?;
    t.write_parquet(&dir).map_err(|e| anyhow!("writing the timings: {e}"))?;
    Ok(())
}
