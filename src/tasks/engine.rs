//! The engine's `jam` and `relax` task kinds (sim protocols); `phi_j` and `shear` have files
//! (and code fingerprints) of their own.
//!
//! Outputs (units: Y = 1, V_p = 1, lengths V_p^(1/3), stresses in Y, compression positive):
//! `packing.xyz` (extended XYZ) and `state.json` (`"schema": "jamflow.state/2"`: p_ext, the
//! final observables `summary`, the minimizer's `report`; for a jam also the fixed-shape
//! `precompression` report, `cell_freed` (the state where a variable cell's shape was freed:
//! iteration, φ, Z, p_int/p_ext and which bound ended the fixed-shape stage; null for a fixed
//! cell) and the `trace` of the whole minimization, both stages, with a `stage` array: 0 for
//! the fixed-shape stage, 1 after it; iterations count from the start of the jam).
//!
//! No wall or CPU time is written (outputs must be byte-identical on a rerun); the cache
//! manifest records each task's time (see `util::recorded_seconds`).

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use serde_json::{json, Value};

use pipeline::task::{JamParams, RelaxParams};
use pipeline::{InputArtifact, TaskSpec};
use sim::minimize::Report;
use sim::protocol::{CellFreed, JamSpec};
use sim::ExternalStress;

use super::state_json::{report, summary, worst};
use super::util::{cell_mode, read_json, read_packing, relax_options, shape_kind, write_json, write_packing};

/// The trace of a jam's two stages as one: the fixed-shape stage's rows (stage 0), then the
/// final minimization's (stage 1) with iterations offset by the first stage's count. Null
/// when neither stage was traced.
fn jam_trace(pre: Option<&Report>, main: &Report) -> Value {
    let stages = [(0u8, pre, 0usize), (1, Some(main), pre.map_or(0, |r| r.iterations))];
    let mut names = Vec::new();
    let (mut stage, mut iteration, mut value, mut residual, mut observables) = (vec![], vec![], vec![], vec![], vec![]);
    for (k, rep, offset) in stages {
        let Some(t) = rep.and_then(|r| r.trace.as_ref()) else { continue };
        names.clone_from(&t.names);
        for row in &t.rows {
            stage.push(k);
            iteration.push(row.iteration + offset);
            value.push(row.value);
            residual.push(worst(&row.residuals));
            observables.push(row.observables.clone());
        }
    }
    if stage.is_empty() {
        return Value::Null;
    }
    json!({ "names": names, "stage": stage, "iteration": iteration, "value": value, "residual": residual, "observables": observables })
}

fn cell_freed(f: &CellFreed) -> Value {
    json!({
        "iteration": f.iteration,
        "phi": f.phi,
        "z": f.z,
        "p_int_over_p_ext": f.p_int_over_p_ext,
        "reason": f.reason.as_str(),
    })
}

/// `jam`: the dilute random state of the realization, minimized at p_ext.
pub fn jam(task: &TaskSpec, out: &Path) -> Result<()> {
    let p: JamParams = task.params_as()?;
    let r = &p.realization;
    let mode = cell_mode(r.cell);
    let spec = JamSpec {
        shape: shape_kind(&r.shape),
        n: r.n as usize,
        seed: r.seed,
        p_ext: p.p_ext,
        mode,
        phi0: r.protocol.phi_init,
        ..JamSpec::default()
    };
    let mut opts = relax_options(&r.protocol, mode);
    // The jam ends on its residuals whatever the protocol's stop rule: its φ keeps compacting
    // until they are met (on traced jams the settle rule would have saved 0-14 % of the
    // iterations and left φ up to 4.5e-4 low; docs/methods.md), and every structural figure
    // reads the jammed state, which thus does not depend on the ladder's rule.
    opts.settle = None;
    let j = sim::protocol::jam(&spec, &opts, None).context("jamming")?;
    write_packing(&out.join("packing.xyz"), &j.relaxed.packing)?;
    let state = json!({
        "schema": "jamflow.state/2",
        "p_ext": p.p_ext,
        "summary": summary(&j.relaxed.summary),
        "report": report(&j.relaxed.report),
        "precompression": j.precompression.as_ref().map(report),
        "cell_freed": j.freed.as_ref().map(cell_freed),
        "trace": jam_trace(j.precompression.as_ref(), &j.relaxed.report),
    });
    write_json(&out.join("state.json"), &state)
}

/// Whether a `state.json` records an accepted end state (converged or settled).
fn accepted(state: &Value) -> bool {
    matches!(state["report"]["status"].as_str(), Some("converged" | "settled"))
}

/// `relax`: continue the input packing at the next, lower pressure. A rung whose input did not
/// reach an accepted state (a jam or rung that hit its cap or failed) is not run: a ladder
/// continued from a state out of equilibrium measures nothing the φ_J fit may use. Its
/// `state.json` then repeats the input's summary with the report's status `skipped` and 0
/// iterations, and `packing.xyz` is the input packing.
pub fn relax(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: RelaxParams = task.params_as()?;
    let input = inputs.first().ok_or_else(|| anyhow!("relax needs the previous packing as input"))?;
    let previous = read_json(&input.file("state.json"))?;
    let packing = read_packing(&input.file("packing.xyz"))?;
    if !accepted(&previous) {
        write_packing(&out.join("packing.xyz"), &packing)?;
        let skipped = json!({
            "method": previous["report"]["method"],
            "status": "skipped",
            "iterations": 0,
            "evaluations": 0,
            "restarts": 0,
            "rebases": 0,
            "value": previous["report"]["value"],
            "residuals": previous["report"]["residuals"],
        });
        let state = json!({
            "schema": "jamflow.state/2",
            "p_ext": p.p_ext,
            "summary": previous["summary"],
            "report": skipped,
            "precompression": Value::Null,
            "cell_freed": Value::Null,
            "trace": Value::Null,
        });
        return write_json(&out.join("state.json"), &state);
    }
    let mut opts = relax_options(&p.realization.protocol, cell_mode(p.realization.cell));
    opts.trace_every = 0; // the trace table (Fig. 1c) is of jams only
    let r = sim::protocol::relax(packing, ExternalStress::hydrostatic(p.p_ext), &opts, None).context("relaxing")?;
    write_packing(&out.join("packing.xyz"), &r.packing)?;
    let state = json!({
        "schema": "jamflow.state/2",
        "p_ext": p.p_ext,
        "summary": summary(&r.summary),
        "report": report(&r.report),
        "precompression": Value::Null,
        "cell_freed": Value::Null,
        "trace": Value::Null,
    });
    write_json(&out.join("state.json"), &state)
}
