//! A stopping rule tied to what the figures use: stop a relaxation once φ and the mean contact
//! depth ⟨δ⟩ have stopped moving, while the cell is in balance and no grain is far from it.
//!
//! Why: in a low-pressure ladder rung most iterations come after φ has settled, while a few
//! grains held by shallow vertex contacts (stiffness ∝ δ⁴) creep to force balance; the force
//! residual that only they set decides when the rung ends. The φ_J fit reads φ and ⟨δ⟩ of each
//! rung, so a rung may end when both are stationary. The rule, checked every `window`
//! iterations t (t ≥ 2 `window`), against the values one window earlier:
//! - |φ(t) − φ(t − window)| ≤ `phi` (absolute),
//! - |⟨δ⟩(t) − ⟨δ⟩(t − window)| ≤ `depth` · ⟨δ⟩(t) (relative),
//! - the pressure and stress residuals (|p_int/p_ext − 1| and max |σ_int − σ_ext|_ij / p_ext)
//!   at most `balance`, and the force and torque residuals (over p_ext d², p_ext d³) at most
//!   `guard` — the safeguard: no grain still carries a net force comparable to a contact force.
//!
//! The ordinary residual criterion still applies and usually ends jams first (their φ keeps
//! compacting until the residuals are met). The trajectory up to the stop is the one the
//! residual criterion would follow (the rule only observes), so the end state is a prefix of
//! it. Measured thresholds and their effect on φ_J: docs/methods.md, "Settled rungs".

use crate::minimize::{Criterion, Method, Minimizer, Monitor, Objective, Progress, Report, RunOptions, Status};

/// Index of φ and ⟨δ⟩ among the enthalpy's observables (`Enthalpy::observable_names`).
const PHI: usize = 0;
const DEPTH: usize = 6;

/// The thresholds of the settle rule (module doc). All dimensionless.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settle {
    /// Iterations between comparisons (≥ 1).
    pub window: usize,
    /// Largest change of φ over one window (absolute).
    pub phi: f64,
    /// Largest change of ⟨δ⟩ over one window, relative to ⟨δ⟩.
    pub depth: f64,
    /// Largest pressure and stress residual.
    pub balance: f64,
    /// Largest force and torque residual (the safeguard).
    pub guard: f64,
}

impl Default for Settle {
    /// The thresholds of the paper profile's ladder (docs/methods.md, "Settled rungs"):
    /// window 200, φ 1e-5, ⟨δ⟩ 1e-3 relative, balance 1e-3, guard 0.1.
    fn default() -> Self {
        Settle { window: 200, phi: 1e-5, depth: 1e-3, balance: 1e-3, guard: 0.1 }
    }
}

/// The rule's memory: φ and ⟨δ⟩ at the last check.
#[derive(Debug, Default)]
struct Watch {
    last: Option<(f64, f64)>,
    settled: bool,
}

impl Watch {
    /// Whether the state of `pr` ends the run under `rule`.
    fn check(&mut self, rule: &Settle, pr: &Progress<'_>) -> bool {
        let w = rule.window.max(1);
        if pr.iteration % w != 0 {
            return false;
        }
        let (Some(&phi), Some(&depth)) = (pr.observables.get(PHI), pr.observables.get(DEPTH)) else {
            return false;
        };
        let prev = self.last.replace((phi, depth));
        let Some((phi0, depth0)) = prev else { return false };
        let r = &pr.residuals;
        let within = |v: Option<f64>, tol: f64| v.map_or(true, |v| v <= tol);
        let still = pr.iteration >= 2 * w && (phi - phi0).abs() <= rule.phi && (depth - depth0).abs() <= rule.depth * depth;
        let balanced = within(r.pressure, rule.balance) && within(r.stress, rule.balance);
        let guarded = within(r.force, rule.guard) && within(r.torque, rule.guard);
        self.settled = still && balanced && guarded && r.is_finite();
        self.settled
    }
}

/// Minimize with `method` under `crit`, also stopping (status [`Status::Settled`]) when `rule`
/// holds; `monitor` sees every iteration as usual.
pub(crate) fn minimize(
    rule: &Settle,
    method: &Method,
    obj: &mut dyn Objective,
    x: &mut [f64],
    crit: &Criterion,
    run: &RunOptions,
    mut monitor: Option<Monitor<'_>>,
) -> Report {
    let mut watch = Watch::default();
    let mut both = |pr: &Progress<'_>| {
        let go_on = monitor.as_mut().map_or(true, |m| m(pr));
        go_on && !watch.check(rule, pr)
    };
    let mut report = method.minimize(obj, x, crit, run, Some(&mut both));
    if report.status == Status::Interrupted && watch.settled {
        report.status = Status::Settled;
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimize::Residuals;

    fn progress<'a>(iteration: usize, obs: &'a [f64], force: f64) -> Progress<'a> {
        let residuals = Residuals { force: Some(force), torque: Some(0.0), pressure: Some(1e-4), stress: Some(1e-4), ..Residuals::default() };
        Progress { iteration, evaluations: iteration, value: 0.0, residuals, observables: obs }
    }

    fn obs(phi: f64, depth: f64) -> [f64; 7] {
        [phi, 1.0, 0.0, 0.0, 6.0, 1.0, depth]
    }

    #[test]
    fn settles_only_on_window_multiples_after_two_windows() {
        let rule = Settle { window: 10, ..Settle::default() };
        let mut w = Watch::default();
        let o = obs(0.64, 0.01);
        assert!(!w.check(&rule, &progress(0, &o, 0.0)));
        assert!(!w.check(&rule, &progress(5, &o, 0.0)), "not a window multiple");
        assert!(!w.check(&rule, &progress(10, &o, 0.0)), "before two windows");
        assert!(w.check(&rule, &progress(20, &o, 0.0)));
    }

    #[test]
    fn moving_observables_or_an_unbalanced_grain_do_not_settle() {
        let rule = Settle { window: 10, ..Settle::default() };
        let run = |phi1: f64, depth1: f64, force: f64| {
            let mut w = Watch::default();
            w.check(&rule, &progress(10, &obs(0.64, 0.01), force));
            w.check(&rule, &progress(20, &obs(phi1, depth1), force))
        };
        assert!(run(0.64 + 0.9e-5, 0.01 * (1.0 + 0.9e-3), 0.09));
        assert!(!run(0.64 + 1.1e-5, 0.01, 0.0), "phi moved by more than 1e-5");
        assert!(!run(0.64, 0.01 * (1.0 + 1.2e-3), 0.0), "depth moved by more than 1e-3 relative");
        assert!(!run(0.64, 0.01, 0.11), "a grain beyond the guard");
    }

    #[test]
    fn an_unbalanced_cell_does_not_settle() {
        let rule = Settle { window: 10, ..Settle::default() };
        let mut w = Watch::default();
        let o = obs(0.64, 0.01);
        let mut p = progress(10, &o, 0.0);
        w.check(&rule, &p);
        p.iteration = 20;
        p.residuals.pressure = Some(2e-3);
        assert!(!w.check(&rule, &p));
    }

    #[test]
    fn a_settled_rung_is_a_prefix_of_the_converged_one() {
        // The rule only observes: the settled run stops at an iteration the residual run passes
        // through, in the same state, and earlier or at the same time.
        use crate::protocol::{jam, relax, JamSpec, RelaxOptions};
        use crate::ExternalStress;
        let crit = Criterion { force: 1e-4, torque: 1e-4, pressure: 1e-4, stress: 1e-4, max_iterations: 20_000, ..Criterion::default() };
        let opts = RelaxOptions { criterion: crit, ..RelaxOptions::default() };
        let j = jam(&JamSpec { n: 50, ..JamSpec::default() }, &opts, None).unwrap();
        let start = j.relaxed.packing;
        let stress = ExternalStress::hydrostatic(2e-5);
        let mut phis = Vec::new();
        let mut record = |pr: &Progress<'_>| {
            phis.push(pr.observables[PHI]);
            true
        };
        let full = relax(start.clone(), stress.clone(), &opts, Some(&mut record)).unwrap();
        let rule = Settle { window: 20, ..Settle::default() };
        let settled = relax(start, stress, &RelaxOptions { settle: Some(rule), ..opts }, None).unwrap();
        let k = settled.report.iterations;
        assert!(k <= full.report.iterations);
        assert!(settled.report.status.accepted(), "{:?}", settled.report.status);
        assert_eq!(settled.summary.phi, phis[k], "the settled state lies on the residual run's path");
        assert!((settled.summary.phi - full.summary.phi).abs() < 1e-3);
    }
}
