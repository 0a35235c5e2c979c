//! The engine's task kinds: `jam`, `relax`, `phi_j` and `shear` (sim protocols).
//!
//! Outputs (units: Y = 1, V_p = 1, lengths V_p^(1/3), stresses in Y, compression positive):
//! - `jam`, `relax`: `packing.xyz` (extended XYZ) and `state.json`
//!   (`"schema": "jamflow.state/1"`: p_ext, the final observables `summary`, the minimizer's
//!   `report` and, for a jam, the fixed-shape `precompression` report and the `trace`);
//! - `phi_j`: `phi_j.json` (`"jamflow.phi_j/1"`: the fit φ = φ_J + b ⟨δ⟩ over its inputs);
//! - `shear`: `shear.json` (`"jamflow.shear/1"`: per step t, pseudo-time, Δτ_xy, ε, ε_V, the
//!   summary and report), `step_<t>.xyz` per step and `packing.xyz` (the last state).
//!
//! No wall or CPU time is written (outputs must be byte-identical on a rerun); the cache
//! manifest records each task's time (see `util::recorded_seconds`).

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use nalgebra::Matrix3;
use serde_json::{json, Value};

use pipeline::study::ShearSchedule;
use pipeline::task::{JamParams, PhiJParams, RelaxParams, ShearParams};
use pipeline::{InputArtifact, TaskSpec};
use sim::minimize::{Report, Residuals};
use sim::protocol::{JamSpec, Summary};
use sim::ExternalStress;

use super::util::{cell_mode, read_json, read_packing, relax_options, shape_kind, write_json, write_packing};

fn mat(m: &Matrix3<f64>) -> Value {
    json!((0..3).map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<f64>>()).collect::<Vec<_>>())
}

fn residuals(r: &Residuals) -> Value {
    json!({ "gradient": r.gradient, "force": r.force, "torque": r.torque, "pressure": r.pressure, "stress": r.stress })
}

/// The minimizer's report without its times (they are not reproducible).
fn report(r: &Report) -> Value {
    json!({
        "method": r.method,
        "status": r.status.as_str(),
        "iterations": r.iterations,
        "evaluations": r.evaluations,
        "restarts": r.restarts,
        "rebases": r.rebases,
        "value": r.value,
        "residuals": residuals(&r.residuals),
    })
}

/// The trace of a run: iteration, H and the enthalpy's observables (φ, p_int/p_ext, H, U, Z,
/// V) per recorded row, and the largest residual of the row.
fn trace(r: &Report) -> Value {
    match &r.trace {
        None => Value::Null,
        Some(t) => json!({
            "names": t.names,
            "iteration": t.rows.iter().map(|row| row.iteration).collect::<Vec<_>>(),
            "value": t.rows.iter().map(|row| row.value).collect::<Vec<_>>(),
            "residual": t.rows.iter().map(|row| worst(&row.residuals)).collect::<Vec<_>>(),
            "observables": t.rows.iter().map(|row| row.observables.clone()).collect::<Vec<_>>(),
        }),
    }
}

fn worst(r: &Residuals) -> f64 {
    [r.gradient, r.force, r.torque, r.pressure, r.stress].iter().flatten().fold(0.0f64, |m, v| m.max(*v))
}

fn summary(s: &Summary) -> Value {
    json!({
        "phi": s.phi, "volume": s.volume, "p_ext": s.p_ext, "p_int": s.p_int,
        "p_int_over_p_ext": s.p_int / s.p_ext, "stress_sym": mat(&s.stress_sym),
        "stress_antisym_norm": s.stress_antisym_norm, "tau_max": s.tau_max, "energy": s.energy,
        "enthalpy": s.enthalpy, "n_contacts": s.n_contacts, "z": s.z, "mean_depth": s.mean_depth,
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
    let opts = relax_options(&r.protocol, mode);
    let j = sim::protocol::jam(&spec, &opts, None).context("jamming")?;
    write_packing(&out.join("packing.xyz"), &j.relaxed.packing)?;
    let state = json!({
        "schema": "jamflow.state/1",
        "p_ext": p.p_ext,
        "summary": summary(&j.relaxed.summary),
        "report": report(&j.relaxed.report),
        "precompression": j.precompression.as_ref().map(report),
        "trace": trace(&j.relaxed.report),
    });
    write_json(&out.join("state.json"), &state)
}

/// `relax`: continue the input packing at the next, lower pressure.
pub fn relax(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: RelaxParams = task.params_as()?;
    let input = inputs.first().ok_or_else(|| anyhow!("relax needs the previous packing as input"))?;
    let packing = read_packing(&input.file("packing.xyz"))?;
    let mut opts = relax_options(&p.realization.protocol, cell_mode(p.realization.cell));
    opts.trace_every = 0; // the trace table (Fig. 1c) is of jams only
    let r = sim::protocol::relax(packing, ExternalStress::hydrostatic(p.p_ext), &opts, None).context("relaxing")?;
    write_packing(&out.join("packing.xyz"), &r.packing)?;
    let state = json!({
        "schema": "jamflow.state/1",
        "p_ext": p.p_ext,
        "summary": summary(&r.summary),
        "report": report(&r.report),
        "precompression": Value::Null,
        "trace": trace(&r.report),
    });
    write_json(&out.join("state.json"), &state)
}

/// `phi_j`: the least-squares line φ = φ_J + b ⟨δ⟩ through the input packings that have
/// contacts (sim's `fit_phi_j`); φ_J null when fewer than two usable points.
pub fn phi_j(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: PhiJParams = task.params_as()?;
    let mut points = Vec::new();
    let mut used = Vec::new();
    for i in inputs {
        let st = read_json(&i.file("state.json"))?;
        let s = &st["summary"];
        let (depth, phi, nc) = (s["mean_depth"].as_f64(), s["phi"].as_f64(), s["n_contacts"].as_u64().unwrap_or(0));
        if let (Some(d), Some(f)) = (depth, phi) {
            if nc > 0 {
                points.push((d, f));
                used.push(st["p_ext"].clone());
            }
        }
    }
    let fit = sim::protocol::fit_phi_j(&points);
    let v = json!({
        "schema": "jamflow.phi_j/1",
        "pressures": p.pressures,
        "fit_points": p.fit_points,
        "pressures_used": used,
        "phi_j": fit.as_ref().map(|f| f.phi_j),
        "phi_j_stderr": fit.as_ref().map(|f| f.phi_j_stderr),
        "slope": fit.as_ref().map(|f| f.slope),
        "slope_stderr": fit.as_ref().map(|f| f.slope_stderr),
        "r2": fit.as_ref().map(|f| f.r2),
        "rms_residual": fit.as_ref().map(|f| f.rms_residual),
        "n_points": fit.as_ref().map(|f| f.n_points).unwrap_or(0),
        "points": points,
    });
    write_json(&out.join("phi_j.json"), &v)
}

/// One step of a shear segment: pseudo-time step t and its Δτ_xy (Y).
struct Step {
    t: usize,
    pseudo_time: f64,
    dtau: f64,
}

/// The steps of segment `seg` of `schedule` at jamming pressure `p_ext` (Y). Segment 0 starts
/// with t = 0 (Δτ = 0, the jammed state relaxed with all six cell degrees of freedom).
/// Oscillatory: Δτ(t) = A p_ext sin(2π t / n), n steps per period, pseudo-time t · period / n,
/// segment c covering t = c n + 1 ..= (c + 1) n. Ramp of m steps: up Δτ = τ_max t / m for
/// t = 1 ..= m, down t = m + 1 ..= 2m with Δτ = τ_max (2m − t) / m; pseudo-time t.
fn segment_steps(schedule: &ShearSchedule, p_ext: f64, seg: usize) -> Result<Vec<Step>> {
    let mut steps = Vec::new();
    if seg == 0 {
        steps.push(Step { t: 0, pseudo_time: 0.0, dtau: 0.0 });
    }
    match *schedule {
        ShearSchedule::Oscillatory { amplitude_over_p, period, steps_per_period, cycles, .. } => {
            let n = steps_per_period as usize;
            if seg >= cycles as usize || n < 4 {
                bail!("segment {seg} of an oscillatory schedule with {cycles} cycles of {n} steps");
            }
            let sched = sim::protocol::Schedule::Oscillatory { amplitude: amplitude_over_p * p_ext, steps_per_period: n, cycles: cycles as usize };
            let v = sched.values()?;
            for t in seg * n + 1..=(seg + 1) * n {
                steps.push(Step { t, pseudo_time: t as f64 * period / n as f64, dtau: v[t - 1] });
            }
        }
        ShearSchedule::Ramp { max_over_p, steps: m, .. } => {
            let m = m as usize;
            if seg > 1 || m == 0 {
                bail!("segment {seg} of a ramp of {m} steps");
            }
            let v = sim::protocol::Schedule::Ramp { max: max_over_p * p_ext, steps_up: m }.values()?;
            for t in seg * m + 1..=(seg + 1) * m {
                steps.push(Step { t, pseudo_time: t as f64, dtau: v[t - 1] });
            }
        }
    }
    Ok(steps)
}

/// Fraction of a shear step's stress increment the stress residual must resolve (see
/// [`shear`]); dimensionless.
pub const SHEAR_RESOLUTION: f64 = 0.01;

/// The first (smallest nonzero) increment of Δτ_xy over p_ext between two steps: A sin(2π/n)
/// for an oscillatory schedule of amplitude A p_ext and n steps per period, τ_max / m for a
/// ramp of m steps up to τ_max p_ext. Dimensionless.
fn increment_over_p(s: &ShearSchedule) -> f64 {
    match *s {
        ShearSchedule::Oscillatory { amplitude_over_p, steps_per_period, .. } => {
            (amplitude_over_p * (std::f64::consts::TAU / steps_per_period.max(1) as f64).sin()).abs()
        }
        ShearSchedule::Ramp { max_over_p, steps, .. } => (max_over_p / steps.max(1) as f64).abs(),
    }
}

/// `shear`: one segment of a stress-controlled shear schedule (sim's shear protocol, chained
/// across tasks): σ_ext,xy(t) = σ⁰_xy + Δτ_xy(t), every other component held at the jammed
/// state's σ⁰ (the input packing's symmetric σ_int), the strain measured against the jammed
/// cell h_0, all six cell degrees of freedom free. Inputs: the jammed packing, then the
/// previous segment (segments after the first).
pub fn shear(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: ShearParams = task.params_as()?;
    let jammed_in = inputs.first().ok_or_else(|| anyhow!("shear needs the jammed packing as input"))?;
    let jammed = read_packing(&jammed_in.file("packing.xyz"))?;
    let ev = packing::evaluate(&jammed).context("evaluating the jammed packing")?;
    let sigma0 = ev.stress_sym;
    let p0 = sigma0.trace() / 3.0;
    if !(p0 > 0.0) {
        bail!("the packing to shear is not jammed (p_int = {p0})");
    }
    let tau0 = sigma0 - Matrix3::from_diagonal_element(p0);
    let h0 = *jammed.cell.h();
    let mut current = if p.segment == 0 {
        jammed
    } else {
        let prev = inputs.get(1).ok_or_else(|| anyhow!("shear segment {} needs the previous segment as input", p.segment))?;
        read_packing(&prev.file("packing.xyz"))?
    };
    let mut opts = relax_options(&p.realization.protocol, packing::CellMode::Variable);
    opts.trace_every = 0;
    // The stress residual must resolve the applied increments, or a step whose Δτ is within
    // the tolerance converges without moving: cap the stress and pressure tolerances at
    // SHEAR_RESOLUTION times the smallest step increment |ΔΔτ_xy| / p_ext.
    let tol = SHEAR_RESOLUTION * increment_over_p(&p.schedule);
    opts.criterion.stress = opts.criterion.stress.min(tol);
    opts.criterion.pressure = opts.criterion.pressure.min(tol);
    let mut e_xy = Matrix3::zeros();
    e_xy[(0, 1)] = 1.0;
    e_xy[(1, 0)] = 1.0;
    let mut rows = Vec::new();
    for st in segment_steps(&p.schedule, p.p_ext, p.segment)? {
        let stress = ExternalStress { p_ext: p0, tau: tau0 + e_xy * st.dtau, h0 };
        let r = sim::protocol::relax(current, stress, &opts, None).with_context(|| format!("shear step t = {}", st.t))?;
        current = r.packing;
        write_packing(&out.join(format!("step_{}.xyz", st.t)), &current)?;
        rows.push(json!({
            "t": st.t,
            "pseudo_time": st.pseudo_time,
            "dtau_xy": st.dtau,
            "tau_xy": sigma0[(0, 1)] + st.dtau,
            "strain": mat(&current.cell.strain(&h0)),
            "eps_v": current.cell.volumetric_strain(&h0),
            "summary": summary(&r.summary),
            "report": report(&r.report),
        }));
    }
    write_packing(&out.join("packing.xyz"), &current)?;
    let v = json!({
        "schema": "jamflow.shear/1",
        "schedule": p.schedule.name(),
        "segment": p.segment,
        "p_ext": p.p_ext,
        "sigma0": mat(&sigma0),
        "h0": mat(&h0),
        "steps": rows,
    });
    write_json(&out.join("shear.json"), &v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_tile_the_schedule() {
        let osc = ShearSchedule::Oscillatory { name: "o".into(), amplitude_over_p: 0.5, period: 2.0, steps_per_period: 4, cycles: 2 };
        let a = segment_steps(&osc, 2.0, 0).unwrap();
        let b = segment_steps(&osc, 2.0, 1).unwrap();
        let ts: Vec<usize> = a.iter().chain(&b).map(|s| s.t).collect();
        assert_eq!(ts, (0..=8).collect::<Vec<_>>());
        // amplitude 0.5 p_ext = 1: Δτ(1) = sin(π/2) = 1, Δτ(3) = -1; pseudo-time t · 2 / 4
        assert!((a[1].dtau - 1.0).abs() < 1e-12 && (a[3].dtau + 1.0).abs() < 1e-12);
        assert!((b[0].pseudo_time - 2.5).abs() < 1e-12);
        assert!(segment_steps(&osc, 2.0, 2).is_err());
        let ramp = ShearSchedule::Ramp { name: "r".into(), max_over_p: 0.1, steps: 2 };
        let up: Vec<f64> = segment_steps(&ramp, 1.0, 0).unwrap().iter().map(|s| s.dtau).collect();
        let down: Vec<f64> = segment_steps(&ramp, 1.0, 1).unwrap().iter().map(|s| s.dtau).collect();
        assert_eq!(up, vec![0.0, 0.05, 0.1]);
        assert_eq!(down, vec![0.05, 0.0]);
    }
}
