//! The `shear` task kind: one segment of a stress-controlled shear schedule. Output
//! `shear.json` (`"jamflow.shear/2"`: per step t, pseudo-time, Δτ_xy, ε, ε_V, the summary and
//! report, whether the step was stable and its strain jump; the segment's elastic compliance),
//! `step_<t>.xyz` per step and `packing.xyz` (the last state). Its own code fingerprint
//! (build.rs), so that changing how a schedule runs does not rerun the jams.
//!
//! Yield. Under stress control a packing loaded past its yield stress has no equilibrium to
//! relax to, so a step there either does not converge (it runs to the iteration cap while the
//! cell shears on) or converges only after a plastic event that carries the strain far beyond
//! the elastic response. Every step is judged ([`YieldWatch`]): it is stable when the minimizer
//! converged and its strain jump — the shear strain not explained by the elastic compliance of
//! the first loading step, in units of the elastic strain of one schedule increment — is at
//! most [`YIELD_JUMP`]. The way up of a ramp stops at its first unstable step, and the way down
//! unloads from there in the ramp's increments; an oscillatory schedule runs in full (its steps
//! are judged and recorded). `analyze_shear` reads the bracket of the yield stress off the
//! judged steps.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use nalgebra::Matrix3;
use serde_json::{json, Value};

use pipeline::study::ShearSchedule;
use pipeline::task::ShearParams;
use pipeline::{InputArtifact, TaskSpec};
use sim::minimize::Status;
use sim::ExternalStress;

use super::state_json::{mat, report, summary};
use super::util::{read_json, read_packing, relax_options, write_json, write_packing};

/// One step of a shear segment: pseudo-time step t and its Δτ_xy (Y).
struct Step {
    t: usize,
    pseudo_time: f64,
    dtau: f64,
}

/// The steps of segment `seg` of `schedule` at jamming pressure `p_ext` (Y). Segment 0 starts
/// with t = 0 (Δτ = 0, the jammed state relaxed with all six cell degrees of freedom).
/// Oscillatory: Δτ(t) = A p_ext sin(2π t / n), n steps per period, pseudo-time t · period / n,
/// segment c covering t = c n + 1 ..= (c + 1) n. Ramp of m steps up to τ_max: up
/// Δτ = τ_max t / m for t = 1 ..= m; down from the top step k the way up reached (`top`: k = m
/// unless it stopped at yield), t = k + 1 ..= 2k with Δτ = τ_max (2k − t) / m; pseudo-time t.
fn segment_steps(schedule: &ShearSchedule, p_ext: f64, seg: usize, top: Option<usize>) -> Result<Vec<Step>> {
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
            let k = top.unwrap_or(m);
            if seg > 1 || m == 0 || k > m || !max_over_p.is_finite() {
                bail!("segment {seg} of a ramp of {m} steps to {max_over_p} p_ext (top step {k})");
            }
            let max = max_over_p * p_ext;
            let ts = if seg == 0 { 1..=m } else { k + 1..=2 * k };
            for t in ts {
                let level = if seg == 0 { t } else { 2 * k - t };
                steps.push(Step { t, pseudo_time: t as f64, dtau: max * level as f64 / m as f64 });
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

/// Largest strain jump of a stable step, in elastic increments (see [`YieldWatch::judge`]).
/// Measured through the pipeline on cube ramps (variable cell, p = 1e-4): 400 cubes (residuals
/// 1e-4, 50 steps of 0.001 p) had jumps ≤ 0.45 on the 39 steps before yield and 54 at the
/// yield step (τ_xy/p = 0.040: 3471 iterations against 350–700, ε_V from +3.5e-4 to −1.6e-3,
/// Z_ff 1.80 → 1.96); 100 cubes (residuals 1e-3, 20 steps of 0.005 p; tests/shear.rs) ≤ 0.33
/// before and 5.6 at yield (τ_xy/p = 0.015); 100 tetrahedra oscillating at 1e-3 p (40 steps per
/// period, 3 cycles) ≤ 0.05 in either cell. A threshold of 3 sits 7 times above the elastic
/// softening and 2–18 times below the plastic events.
pub const YIELD_JUMP: f64 = 3.0;

/// The judge of a history's steps: the elastic compliance once measured and the previous step.
#[derive(Clone, Copy, Debug, PartialEq)]
struct YieldWatch {
    /// The schedule's first increment δτ (Y): the unit of stress of a strain jump.
    increment: f64,
    /// c_0 = Δ(−ε_xy)/ΔΔτ_xy of the first loading step (1/Y), once a converged step gave it.
    compliance: Option<f64>,
    /// (Δτ_xy, −ε_xy) of the previous step.
    prev: Option<(f64, f64)>,
}

/// The verdict on one step.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Verdict {
    /// The step converged and its strain jump is at most [`YIELD_JUMP`].
    stable: bool,
    /// Its strain jump (elastic increments); `None` before the compliance is known.
    jump: Option<f64>,
}

impl YieldWatch {
    /// A watch that has seen nothing (the start of a history).
    fn new(increment: f64) -> Self {
        YieldWatch { increment, compliance: None, prev: None }
    }

    /// Judge a step that reached Δτ_xy = `dtau` (Y) with response `gamma` = −ε_xy, `converged`
    /// or not. Its strain jump is |Δγ − c_0 ΔΔτ| / (c_0 δτ): the shear strain beyond the elastic
    /// response, over the elastic strain of one increment δτ. The first converged loading step
    /// (ΔΔτ ≠ 0, positive response) sets c_0; it and the steps before it are judged by
    /// convergence alone.
    fn judge(&mut self, dtau: f64, gamma: f64, converged: bool) -> Verdict {
        let jump = match (self.compliance, self.prev) {
            (Some(c), Some((d0, g0))) => Some(((gamma - g0) - c * (dtau - d0)).abs() / (c * self.increment)),
            _ => None,
        };
        if let (None, Some((d0, g0)), true) = (self.compliance, self.prev, converged) {
            let c = (gamma - g0) / (dtau - d0);
            self.compliance = (dtau != d0 && c.is_finite() && c > 0.0).then_some(c);
        }
        self.prev = Some((dtau, gamma));
        Verdict { stable: converged && jump.is_none_or(|j| j <= YIELD_JUMP), jump }
    }

    /// The watch as a segment left it (its `shear.json`), for the next segment to go on with.
    fn resume(increment: f64, prev: &Value) -> Result<Self> {
        let last = prev["steps"].as_array().and_then(|s| s.last()).ok_or_else(|| anyhow!("the previous segment has no steps"))?;
        let dtau = last["dtau_xy"].as_f64();
        let gamma = last["strain"][0][1].as_f64().map(|e| -e);
        let prev_step = dtau.zip(gamma).ok_or_else(|| anyhow!("the previous segment's last step has no Δτ_xy or strain"))?;
        Ok(YieldWatch { increment, compliance: prev["elastic_compliance"].as_f64(), prev: Some(prev_step) })
    }
}

/// The minimizer's settings for the steps of `p`'s schedule.
fn step_options(p: &ShearParams) -> sim::protocol::RelaxOptions {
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
    opts
}

/// The previous segment's last packing and `shear.json` (segments after the first).
fn previous(inputs: &[InputArtifact], segment: usize) -> Result<Option<(packing::Packing, Value)>> {
    if segment == 0 {
        return Ok(None);
    }
    let prev = inputs.get(1).ok_or_else(|| anyhow!("shear segment {segment} needs the previous segment as input"))?;
    Ok(Some((read_packing(&prev.file("packing.xyz"))?, read_json(&prev.file("shear.json"))?)))
}

/// `shear`: one segment of a stress-controlled shear schedule (sim's shear protocol, chained
/// across tasks): σ_ext,xy(t) = σ⁰_xy + Δτ_xy(t), every other component held at the jammed
/// state's σ⁰ (the input packing's symmetric σ_int), the strain measured against the jammed
/// cell h_0, all six cell degrees of freedom free. Each step is judged for yield (module
/// doc); the way up of a ramp ends at its first unstable step. Inputs: the jammed packing,
/// then the previous segment (segments after the first).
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
    let increment = increment_over_p(&p.schedule) * p.p_ext;
    let (mut current, mut watch, top) = match previous(inputs, p.segment)? {
        None => (jammed, YieldWatch::new(increment), None),
        Some((packing, prev)) => (packing, YieldWatch::resume(increment, &prev)?, prev["steps"].as_array().and_then(|s| s.last()).and_then(|l| l["t"].as_u64())),
    };
    let opts = step_options(&p);
    let ramp_up = p.segment == 0 && matches!(p.schedule, ShearSchedule::Ramp { .. });
    let mut e_xy = Matrix3::zeros();
    e_xy[(0, 1)] = 1.0;
    e_xy[(1, 0)] = 1.0;
    let mut rows = Vec::new();
    let mut stopped_at = None;
    for st in segment_steps(&p.schedule, p.p_ext, p.segment, top.map(|t| t as usize))? {
        let stress = ExternalStress { p_ext: p0, tau: tau0 + e_xy * st.dtau, h0 };
        let r = sim::protocol::relax(current, stress, &opts, None).with_context(|| format!("shear step t = {}", st.t))?;
        current = r.packing;
        let strain = current.cell.strain(&h0);
        let verdict = watch.judge(st.dtau, -strain[(0, 1)], r.report.status == Status::Converged);
        write_packing(&out.join(format!("step_{}.xyz", st.t)), &current)?;
        rows.push(json!({
            "t": st.t,
            "pseudo_time": st.pseudo_time,
            "dtau_xy": st.dtau,
            "tau_xy": sigma0[(0, 1)] + st.dtau,
            "strain": mat(&strain),
            "eps_v": current.cell.volumetric_strain(&h0),
            "stable": verdict.stable,
            "strain_jump": verdict.jump,
            "summary": summary(&r.summary),
            "report": report(&r.report),
        }));
        // Loading a yielded packing further only runs its steps to the cap: unload instead.
        if ramp_up && st.t > 0 && !verdict.stable {
            stopped_at = Some(st.t);
            break;
        }
    }
    write_packing(&out.join("packing.xyz"), &current)?;
    let v = json!({
        "schema": "jamflow.shear/2",
        "schedule": p.schedule.name(),
        "segment": p.segment,
        "p_ext": p.p_ext,
        "sigma0": mat(&sigma0),
        "h0": mat(&h0),
        "elastic_compliance": watch.compliance,
        "yield_jump": YIELD_JUMP,
        "stopped_at_yield": stopped_at,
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
        let a = segment_steps(&osc, 2.0, 0, None).unwrap();
        let b = segment_steps(&osc, 2.0, 1, None).unwrap();
        let ts: Vec<usize> = a.iter().chain(&b).map(|s| s.t).collect();
        assert_eq!(ts, (0..=8).collect::<Vec<_>>());
        // amplitude 0.5 p_ext = 1: Δτ(1) = sin(π/2) = 1, Δτ(3) = -1; pseudo-time t · 2 / 4
        assert!((a[1].dtau - 1.0).abs() < 1e-12 && (a[3].dtau + 1.0).abs() < 1e-12);
        assert!((b[0].pseudo_time - 2.5).abs() < 1e-12);
        assert!(segment_steps(&osc, 2.0, 2, None).is_err());
        let ramp = ShearSchedule::Ramp { name: "r".into(), max_over_p: 0.1, steps: 2 };
        let up: Vec<f64> = segment_steps(&ramp, 1.0, 0, None).unwrap().iter().map(|s| s.dtau).collect();
        let down: Vec<f64> = segment_steps(&ramp, 1.0, 1, None).unwrap().iter().map(|s| s.dtau).collect();
        assert_eq!(up, vec![0.0, 0.05, 0.1]);
        assert_eq!(down, vec![0.05, 0.0]);
        // A ramp of 4 steps to 0.4 that stopped at yield on step 3 unloads from there: t = 4..=6.
        let ramp = ShearSchedule::Ramp { name: "r".into(), max_over_p: 0.4, steps: 4 };
        let down = segment_steps(&ramp, 1.0, 1, Some(3)).unwrap();
        assert_eq!(down.iter().map(|s| s.t).collect::<Vec<_>>(), vec![4, 5, 6]);
        let want = [0.2, 0.1, 0.0];
        assert!(down.iter().zip(want).all(|(s, w)| (s.dtau - w).abs() < 1e-15), "{:?}", down.iter().map(|s| s.dtau).collect::<Vec<_>>());
        assert!(segment_steps(&ramp, 1.0, 1, Some(5)).is_err(), "beyond the top of the ramp");
    }

    /// Elastic steps of compliance 2 (response 2 Δτ), then a plastic event, then a step that
    /// does not converge: the verdicts and jumps by hand.
    #[test]
    fn the_watch_finds_strain_jumps_and_unconverged_steps() {
        let mut w = YieldWatch::new(0.5);
        // t = 0 and the first loading step (sets c_0 = 2): judged by convergence alone.
        assert_eq!(w.judge(0.0, 0.0, true), Verdict { stable: true, jump: None });
        assert_eq!(w.judge(0.5, 1.0, true), Verdict { stable: true, jump: None });
        assert_eq!(w.compliance, Some(2.0));
        // Softening by 50 %: Δγ = 1.5 against the elastic 1 → jump 0.5 / (2 · 0.5) = 0.5.
        assert_eq!(w.judge(1.0, 2.5, true), Verdict { stable: true, jump: Some(0.5) });
        // A plastic event of 4 extra increments' strain: jump 4 > YIELD_JUMP, unstable.
        let v = w.judge(1.5, 2.5 + 1.0 + 4.0, true);
        assert!(!v.stable && (v.jump.unwrap() - 4.0).abs() < 1e-12, "{v:?}");
        // An elastic step that hit its cap is unstable too; unloading elastically is stable.
        assert!(!w.judge(2.0, 8.5, false).stable);
        assert_eq!(w.judge(1.5, 7.5, true), Verdict { stable: true, jump: Some(0.0) });
        // A first loading step that does not converge leaves c_0 unknown.
        let mut w = YieldWatch::new(0.5);
        w.judge(0.0, 0.0, true);
        assert!(!w.judge(0.5, 9.0, false).stable);
        assert_eq!(w.compliance, None);
        // Resumed from a segment's shear.json: c_0 and the last step carry over.
        let prev = json!({"elastic_compliance": 2.0, "steps": [{"t": 4, "dtau_xy": 0.5, "strain": [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}]});
        let w = YieldWatch::resume(0.5, &prev).unwrap();
        assert_eq!((w.compliance, w.prev), (Some(2.0), Some((0.5, 1.0))));
    }
}
