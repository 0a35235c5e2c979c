//! The `tables` task kind: the data release. Every aggregate's tables are concatenated and
//! written by `report::release::write_release` as `<table>.csv` and `<table>.parquet` (rows
//! sorted by each table's keys, so the bytes depend on the rows only) with the per-
//! configuration `summary` and the data dictionary `README.md` (published to `reports/data/`).
//! The `timings` table is not among them: machine times are no function of the inputs, so
//! `jamflow run` writes it beside the release ([`super::timings`]).
//!
//! The `report` task kind lives here too (it shares this kind's code fingerprint, the report
//! crate and this file): `REPORT.md`, the paper's numbers beside ours from the same aggregate
//! tables, by `report::report_md` (published to `reports/`).

use std::path::Path;

use anyhow::{anyhow, Context, Result};

use pipeline::task::{AggregateParams, ReportParams};
use pipeline::{InputArtifact, TaskSpec};
use report::compare::{jammed_rows, Yield};
use report::result_tables::{LadderRow, MethodRow, PackingRow, ShearRow, TimingRow};
use report::{Table, Value as Cell};

use super::records::{self, ShearHistoryRecord};
use super::util::load_table;

/// Write the release of every study feeding `task`.
pub fn tables(_task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let mut all = Vec::new();
    for spec in report::release::all_specs() {
        // `summary` is derived by write_release from `packings`; `timings` is not an output.
        if spec.name == report::summary::SummaryRow::SPEC.name || spec.name == TimingRow::SPEC.name
        {
            continue;
        }
        all.push(load_table(inputs, spec)?);
    }
    report::release::write_release(out, &all).map_err(|e| anyhow!("writing the release: {e}"))?;
    Ok(())
}

/// Write `REPORT.md` from every aggregate feeding `task`.
pub fn report(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: ReportParams = task.params_as()?;
    let rows = jammed_rows(&load_table(inputs, &PackingRow::SPEC)?);
    let yields = yields(inputs)?;
    let methods = load_table(inputs, &MethodRow::SPEC)?;
    let ladder = load_table(inputs, &LadderRow::SPEC)?;
    let md = report::report_md::report_markdown(&report::report_md::ReportInput {
        figures: &p.figures,
        rows: &rows,
        yields: &yields,
        methods: &methods,
        ladder: &ladder,
    });
    std::fs::write(out.join("REPORT.md"), md).context("writing REPORT.md")
}

fn cell_f64(t: &Table, c: &str, i: usize) -> f64 {
    match t.column(c).map(|col| col.get(i)) {
        Some(Cell::F64(v)) => v,
        Some(Cell::U64(v)) => v as f64,
        _ => f64::NAN,
    }
}

fn cell_str(t: &Table, c: &str, i: usize) -> String {
    match t.column(c).map(|col| col.get(i)) {
        Some(Cell::Str(s)) => s,
        _ => String::new(),
    }
}

/// The yield of every shear history of every aggregate (its `shear.json`), with the
/// schedule's amplitude and its Δτ_xy step at the yield (the largest step when it never
/// yielded) from the aggregate's `shear_history` rows, all over p_ext.
fn yields(inputs: &[InputArtifact]) -> Result<Vec<Yield>> {
    let mut out = Vec::new();
    for i in inputs {
        let path = i.file("shear.json");
        if !path.exists() {
            continue;
        }
        let study = serde_json::from_value::<AggregateParams>(i.params.clone())
            .map(|a| a.study)
            .unwrap_or_default();
        let hist = report::Table::read_parquet(&ShearRow::SPEC, &i.file("shear_history.parquet"))
            .map_err(|e| anyhow!("{}: {e}", i.name))?;
        for e in records::read_list::<ShearHistoryRecord>(&path)? {
            out.push(one_yield(&study, &e, &hist));
        }
    }
    Ok(out)
}

fn one_yield(study: &str, e: &ShearHistoryRecord, hist: &Table) -> Yield {
    let (n, seed, p) = (e.n, e.seed, e.p_ext);
    let (cell, protocol) = (e.cell.clone(), e.protocol.clone());
    let shape = e.shape.as_str();
    let mut dtau: Vec<(f64, f64)> = (0..hist.len())
        .filter(|&k| {
            cell_str(hist, "shape", k) == shape
                && cell_f64(hist, "n", k) == n as f64
                && cell_f64(hist, "seed", k) == seed as f64
                && cell_str(hist, "cell", k) == cell
                && cell_str(hist, "protocol", k) == protocol
        })
        .map(|k| (cell_f64(hist, "step", k), cell_f64(hist, "dtau_xy", k) / p))
        .collect();
    dtau.sort_by(|a, b| a.0.total_cmp(&b.0));
    let steps: Vec<f64> = dtau.windows(2).map(|w| (w[1].1 - w[0].1).abs()).collect();
    let at = e.yield_index.map(|k| k as usize);
    let step_over_p = match at {
        Some(k) if k >= 1 && k <= steps.len() => steps[k - 1],
        _ => steps.iter().copied().fold(0.0, f64::max),
    };
    Yield {
        study: study.to_string(),
        n,
        seed,
        cell,
        protocol,
        over_p: e.yield_dtau_over_p,
        amplitude_over_p: dtau.iter().map(|d| d.1.abs()).fold(0.0, f64::max),
        step_over_p,
    }
}
