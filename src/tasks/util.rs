//! Helpers shared by every task kind (part of every kind's code fingerprint): files, JSON,
//! and the translation of the pipeline's study types into the engine's.
//!
//! Output files must be byte-identical for the same inputs (early cutoff, docs/design.md §2): JSON is
//! written with `serde_json`'s pretty printer (object keys in insertion order of `json!`,
//! which is fixed by the code; floats in shortest round-trip form), never with a time or a path.

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use serde_json::Value;

use pipeline::study::{CellMode as StudyCell, Minimizer, Protocol, Shape, StopRule};
use pipeline::InputArtifact;
use sim::minimize::{Cg, Criterion, Fire, Lbfgs, Method};
use sim::protocol::{RelaxOptions, Settle};

/// Version stamped into packing files written by tasks (not a build time: outputs must not
/// change between two builds of the same sources).
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Read a packing file.
pub fn read_packing(path: &Path) -> Result<packing::Packing> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    packing::xyz::from_xyz(&text).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// Write a packing file (extended XYZ).
pub fn write_packing(path: &Path, p: &packing::Packing) -> Result<()> {
    let mut p = p.clone();
    p.meta.code_version = CODE_VERSION.to_string();
    let text = packing::xyz::to_xyz(&p).with_context(|| format!("formatting {}", path.display()))?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Write pretty JSON with a final newline.
pub fn write_json(path: &Path, v: &Value) -> Result<()> {
    let mut s = serde_json::to_string_pretty(v)?;
    s.push('\n');
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

/// Read a JSON file.
pub fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The engine's shape kind of a study shape.
pub fn shape_kind(s: &Shape) -> geom::ShapeKind {
    match *s {
        Shape::Tetrahedron => geom::ShapeKind::Tetrahedron,
        Shape::Cube => geom::ShapeKind::Cube,
        Shape::Sphere => geom::ShapeKind::Sphere,
        Shape::Octahedral { s } => geom::ShapeKind::Octahedral { s },
    }
}

/// The engine's cell mode of a study cell mode.
pub fn cell_mode(c: StudyCell) -> packing::CellMode {
    match c {
        StudyCell::Variable => packing::CellMode::Variable,
        StudyCell::Fixed => packing::CellMode::FixedShape,
    }
}

/// Relaxation options of a study protocol.
///
/// Tolerances map onto the engine's criterion: `gradient` (largest grain gradient over
/// p_ext V_p^(2/3)) is the tolerance of both the force and the torque residuals, `stress`
/// (largest |σ_int − σ_ext|_ij / p_ext) of the pressure and stress residuals. The engine has
/// no criterion on the relative change of H, so `tolerances.energy` is not used (documented in
/// `pipeline.yaml`). `stop: settled` adds the engine's settle rule with its default thresholds
/// (`sim::protocol::Settle`).
pub fn relax_options(p: &Protocol, mode: packing::CellMode) -> RelaxOptions {
    let method = match p.minimizer {
        Minimizer::Lbfgs => Method::Lbfgs(Lbfgs { memory: p.lbfgs_memory as usize, precondition: p.preconditioning, ..Lbfgs::default() }),
        Minimizer::Fire => Method::Fire(Fire::default()),
        Minimizer::Cg => Method::Cg(Cg::default()),
    };
    let t = &p.tolerances;
    let criterion = Criterion {
        force: t.gradient,
        torque: t.gradient,
        pressure: t.stress,
        stress: t.stress,
        max_iterations: p.max_iterations as usize,
        ..Criterion::default()
    };
    let settle = match p.stop {
        StopRule::Residuals => None,
        StopRule::Settled => Some(Settle::default()),
    };
    let mut o = RelaxOptions { method, criterion, trace_every: p.trace_every as usize, settle, ..RelaxOptions::default() };
    o.enthalpy.mode = mode;
    o
}

/// The seconds the cache recorded for an upstream task's run (its `manifest.json`, beside the
/// output directory): its CPU seconds (`cpu_seconds`), else its wall seconds (entries of the older
/// manifest layout, which equal CPU time for a one-thread task that ran undisturbed). The
/// side channel for CPU times: they are not in any task's output files (which must be
/// byte-identical on reruns), so they reach the tables through the manifest. `None` when the
/// manifest is missing or malformed.
pub fn recorded_seconds(input: &InputArtifact) -> Option<f64> {
    let m = read_json(&input.dir.parent()?.join("manifest.json")).ok()?;
    m.get("cpu_seconds").or_else(|| m.get("seconds")).and_then(Value::as_f64)
}

/// The cache key of an upstream task (the name of its entry directory).
pub fn cache_key(input: &InputArtifact) -> String {
    input.dir.parent().and_then(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// One table gathered from the aggregates among `inputs` (their `<table>.parquet`), rows in
/// input order; an aggregate without the file contributes nothing.
pub fn load_table(inputs: &[InputArtifact], spec: &'static report::TableSpec) -> Result<report::Table> {
    let mut all = report::Table::new(spec);
    for i in inputs {
        let path = i.file(&format!("{}.parquet", spec.name));
        if !path.exists() {
            continue;
        }
        let t = report::Table::read_parquet(spec, &path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        for r in 0..t.len() {
            let row = spec.columns.iter().map(|c| t.column(c.name).map_or(report::Value::Null, |col| col.get(r))).collect();
            all.push_row(row).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        }
    }
    Ok(all)
}
