//! The `shear` task kind: one segment of a stress-controlled shear schedule. Output
//! `shear.json` (`"jamflow.shear/1"`: per step t, pseudo-time, Δτ_xy, ε, ε_V, the summary and
//! report), `step_<t>.xyz` per step and `packing.xyz` (the last state). Its own code
//! fingerprint (build.rs), so that changing how a schedule runs does not rerun the jams.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use nalgebra::Matrix3;
use serde_json::json;

use pipeline::study::ShearSchedule;
use pipeline::task::ShearParams;
use pipeline::{InputArtifact, TaskSpec};
use sim::ExternalStress;

use super::state_json::{mat, report, summary};
use super::util::{read_packing, relax_options, write_json, write_packing};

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
    // Each step's strain is the response read: it ends on the residuals, not on φ settling.
    opts.settle = None;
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
