//! The `tables` task kind: the data release. Every aggregate's tables are concatenated and
//! written by `report::release::write_release` as `<table>.csv` and `<table>.parquet` (rows
//! sorted by each table's keys, so the bytes depend on the rows only) with the per-
//! configuration `summary` and the data dictionary `README.md` (published to `reports/data/`).

use std::path::Path;

use anyhow::{anyhow, Result};

use pipeline::{InputArtifact, TaskSpec};

use super::util::load_table;

/// Write the release of every study feeding `task`.
pub fn tables(_task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let mut all = Vec::new();
    for spec in report::tables::all_specs() {
        if spec.name == report::summary::SummaryRow::SPEC.name {
            continue; // derived by write_release from `packings`
        }
        all.push(load_table(inputs, spec)?);
    }
    report::release::write_release(out, &all).map_err(|e| anyhow!("writing the release: {e}"))?;
    Ok(())
}
