//! Minimizers over a generic [`Objective`], with documented convergence criteria and a report
//! of every run.
//!
//! Three methods implement [`Minimizer`]:
//! - [`Lbfgs`]: limited-memory BFGS with a diagonal preconditioner as the initial inverse
//!   Hessian and a strong-Wolfe line search that always returns a point of sufficient decrease
//!   (the paper's method);
//! - [`Fire`]: FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020)), semi-implicit
//!   Euler, with the preconditioner as inverse mass;
//! - [`Cg`]: nonlinear conjugate gradients, preconditioned Polak–Ribière+ with restarts.
//!
//! Convergence is data, not an error: every run returns a [`Report`] whose [`Status`] says why it
//! stopped, with the [`Criterion`] it was judged by, its counts, its final [`Residuals`], wall and
//! CPU time and an optional per-iteration [`Trace`] of observables chosen by the objective.
//!
//! Contract between minimizer and objective: `residuals` and `observe` are always called with
//! the point most recently passed to `eval`, so an objective may answer them from a cache of its
//! last evaluation.

mod cg;
mod clock;
mod fire;
mod lbfgs;
mod linesearch;

pub use cg::Cg;
pub use clock::cpu_seconds;
pub use fire::Fire;
pub use lbfgs::Lbfgs;
pub use linesearch::{LineSearch, LineSearchOutcome};

use std::time::Instant;

/// A function `f: R^n -> R` to minimize, with its gradient and optional helpers.
///
/// A non-finite value (or gradient) marks a point outside the domain (for example a metric
/// tensor that is not positive definite); line searches back off from it.
pub trait Objective {
    /// Number of variables `n`.
    fn dim(&self) -> usize;

    /// Value `f(x)`; writes `∇f(x)` into `grad` (length `n`).
    fn eval(&mut self, x: &[f64], grad: &mut [f64]) -> f64;

    /// Diagonal preconditioner at `x`: `diag[k] ≈ 1 / (∂²f/∂x_k²)` up to one common factor (the
    /// minimizers fit that factor themselves). Return `false` (the default) for none (identity).
    /// Entries must be positive and finite.
    fn preconditioner(&mut self, x: &[f64], diag: &mut [f64]) -> bool {
        let _ = (x, diag);
        false
    }

    /// Apply a block (non-diagonal) preconditioner in place, `v <- P v`, `P` symmetric positive
    /// definite, computed at the last [`Objective::preconditioner`] call; `P` must then be a
    /// better inverse-Hessian estimate than that call's diagonal, which it replaces in L-BFGS.
    /// Returns `false` (the default) when there is none; `v` is then unchanged.
    fn apply_preconditioner(&self, v: &mut [f64]) -> bool {
        let _ = v;
        false
    }

    /// Largest step length `α` such that `x + α d` is a trustworthy trial (for example: no grain
    /// moves more than a fraction of its size, the cell strains by less than a few percent).
    /// Default: unbounded.
    fn max_step(&mut self, x: &[f64], d: &[f64]) -> f64 {
        let _ = (x, d);
        f64::INFINITY
    }

    /// Re-base the parametrisation at an accepted point (for example, absorb large rotation
    /// vectors into reference orientations). `grad` is the exact gradient at `x`; the objective
    /// rewrites `x`, `grad` (to the gradient in the new variables at the same physical state)
    /// and each tangent vector in `tangents` (directions, velocities) in place. Returns `true`
    /// when anything changed. Default: never re-bases.
    fn rebase(&mut self, x: &mut [f64], grad: &mut [f64], tangents: &mut [&mut [f64]]) -> bool {
        let _ = (x, grad, tangents);
        false
    }

    /// Convergence residuals at `x` (the point last passed to `eval`), `grad` its gradient.
    /// Default: only [`Residuals::gradient`] = `max_k |grad_k|`.
    fn residuals(&mut self, x: &[f64], grad: &[f64]) -> Residuals {
        let _ = x;
        Residuals { gradient: Some(inf_norm(grad)), ..Residuals::default() }
    }

    /// Names of the observables recorded in the trace (for example `phi`, `p_int/p_ext`, `H`).
    fn observable_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Observables at `x` (the point last passed to `eval`), in the order of
    /// [`Objective::observable_names`], appended to `out`.
    fn observe(&mut self, x: &[f64], out: &mut Vec<f64>) {
        let _ = (x, out);
    }
}

/// Residuals of a state, each dimensionless and compared with the same-named tolerance of a
/// [`Criterion`]. `None` means "not measured by this objective" and is not checked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residuals {
    /// Largest gradient component `max_k |∂f/∂x_k|` in the objective's own units (used by
    /// generic objectives; the enthalpy reports the physical residuals below instead).
    pub gradient: Option<f64>,
    /// Largest net force on a grain over `p_ext d²` (`d = V_p^(1/3)` the grain size).
    pub force: Option<f64>,
    /// Largest net torque on a grain over `p_ext d³`.
    pub torque: Option<f64>,
    /// Pressure balance `|p_int / p_ext - 1|`.
    pub pressure: Option<f64>,
    /// Stress balance: the largest component of `σ_int - σ_ext` (symmetric part of `σ_int`, the
    /// components the cell can relax) over `p_ext`.
    pub stress: Option<f64>,
}

impl Residuals {
    /// Every measured residual is finite and at most its tolerance in `c`; at least one is
    /// measured.
    pub fn meets(&self, c: &Criterion) -> bool {
        let pairs = [
            (self.gradient, c.gradient),
            (self.force, c.force),
            (self.torque, c.torque),
            (self.pressure, c.pressure),
            (self.stress, c.stress),
        ];
        let mut any = false;
        for (r, tol) in pairs {
            if let Some(r) = r {
                any = true;
                if !(r <= tol) {
                    return false;
                }
            }
        }
        any
    }

    /// Whether every measured residual is finite.
    pub fn is_finite(&self) -> bool {
        [self.gradient, self.force, self.torque, self.pressure, self.stress]
            .iter()
            .all(|r| r.map_or(true, f64::is_finite))
    }
}

/// When a run stops. A state converges when every residual the objective measures is at most
/// its tolerance here (all dimensionless; see [`Residuals`] for each definition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Criterion {
    /// Tolerance on [`Residuals::gradient`] (objective units). Default 1e-8.
    pub gradient: f64,
    /// Tolerance on [`Residuals::force`] (net grain force over `p_ext d²`). Default 1e-3.
    pub force: f64,
    /// Tolerance on [`Residuals::torque`] (net grain torque over `p_ext d³`). Default 1e-3.
    pub torque: f64,
    /// Tolerance on [`Residuals::pressure`] (`|p_int/p_ext - 1|`). Default 1e-3 (the jam
    /// criterion, docs/design.md §3.7).
    pub pressure: f64,
    /// Tolerance on [`Residuals::stress`] (largest `|σ_int - σ_ext|_ij / p_ext`). Default 1e-3.
    pub stress: f64,
    /// Iteration cap (accepted steps). Default 100 000.
    pub max_iterations: usize,
    /// Evaluation cap (calls of `eval`). Default 1 000 000.
    pub max_evaluations: usize,
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion {
            gradient: 1e-8,
            force: 1e-3,
            torque: 1e-3,
            pressure: 1e-3,
            stress: 1e-3,
            max_iterations: 100_000,
            max_evaluations: 1_000_000,
        }
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Every measured residual met its tolerance.
    Converged,
    /// The iteration or evaluation cap was reached first.
    IterationCap,
    /// No step of sufficient decrease could be found along a descent direction even after a
    /// restart from the preconditioned steepest descent (typically: the residual asked for is
    /// below what round-off in `f` resolves).
    LineSearchFailure,
    /// The objective returned a non-finite value or gradient at the starting point, or the
    /// method could not leave a non-finite region.
    NonFinite,
    /// The monitor callback asked to stop.
    Interrupted,
    /// The observables a protocol's figures use had settled while the residuals were within
    /// that protocol's guard (`sim::protocol::Settle`); an accepted end state like `Converged`.
    Settled,
}

impl Status {
    /// Lower-case name (for reports and tables).
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::IterationCap => "iteration_cap",
            Status::LineSearchFailure => "line_search_failure",
            Status::NonFinite => "non_finite",
            Status::Interrupted => "interrupted",
            Status::Settled => "settled",
        }
    }

    /// Whether the end state is an accepted equilibrium: [`Status::Converged`] or
    /// [`Status::Settled`].
    pub fn accepted(&self) -> bool {
        matches!(self, Status::Converged | Status::Settled)
    }
}

/// Options of a run that are not stopping rules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Record a [`Trace`] row every `trace_every` iterations (0: no trace). The initial state
    /// and the final state are always recorded when tracing. Default 0.
    pub trace_every: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions { trace_every: 0 }
    }
}

/// One row of a [`Trace`].
#[derive(Clone, Debug, PartialEq)]
pub struct TraceRow {
    /// Iteration (0 = starting point).
    pub iteration: usize,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Objective value.
    pub value: f64,
    /// Residuals at this state.
    pub residuals: Residuals,
    /// The objective's observables, in the order of [`Trace::names`].
    pub observables: Vec<f64>,
}

/// Per-iteration record of a run (for Fig. 1c: φ, p_int/p_ext, H against iteration).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Observable names.
    pub names: Vec<String>,
    /// Rows in iteration order.
    pub rows: Vec<TraceRow>,
}

/// What a monitor sees after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// Iterations so far.
    pub iteration: usize,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Current value.
    pub value: f64,
    /// Current residuals.
    pub residuals: Residuals,
    /// The objective's observables ([`Objective::observable_names`] order; for the enthalpy
    /// φ first).
    pub observables: &'a [f64],
}

/// A callback run after every iteration; returning `false` stops the run
/// ([`Status::Interrupted`]).
pub type Monitor<'a> = &'a mut dyn FnMut(&Progress<'_>) -> bool;

/// The record of one minimization.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Method name (`lbfgs`, `lbfgs-nopre`, `fire`, `cg`).
    pub method: String,
    /// Why it stopped.
    pub status: Status,
    /// The criterion it was judged by.
    pub criterion: Criterion,
    /// Accepted iterations.
    pub iterations: usize,
    /// Calls of `eval`.
    pub evaluations: usize,
    /// Re-basings of the variables performed.
    pub rebases: usize,
    /// Restarts (history or direction reset after a failed line search or a non-descent
    /// direction).
    pub restarts: usize,
    /// Accepted steps that stopped at the objective's step cap ([`Objective::max_step`]):
    /// many of them mean the caps, not the curvature, set the pace (L-BFGS and CG).
    pub capped_steps: usize,
    /// Final objective value.
    pub value: f64,
    /// Final residuals.
    pub residuals: Residuals,
    /// Wall-clock time, seconds.
    pub wall_seconds: f64,
    /// CPU time of the whole process (all threads) during the run, seconds; `None` where the
    /// platform does not say.
    pub cpu_seconds: Option<f64>,
    /// Per-iteration trace when requested.
    pub trace: Option<Trace>,
}

/// A minimization method.
pub trait Minimizer {
    /// Short name used in reports.
    fn name(&self) -> String;

    /// Minimize `obj` from `x` (overwritten with the final point) until `crit` is met or a cap
    /// is reached. `monitor`, when given, runs after every iteration.
    fn minimize(
        &self,
        obj: &mut dyn Objective,
        x: &mut [f64],
        crit: &Criterion,
        opts: &RunOptions,
        monitor: Option<Monitor<'_>>,
    ) -> Report;
}

/// The three methods as one value (for command lines and studies).
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Preconditioned (or not) L-BFGS.
    Lbfgs(Lbfgs),
    /// FIRE 2.0.
    Fire(Fire),
    /// Polak–Ribière+ conjugate gradients.
    Cg(Cg),
}

impl Method {
    /// Parse `lbfgs`, `lbfgs-nopre`, `fire`, `cg` with default settings.
    pub fn from_name(name: &str) -> Option<Method> {
        match name {
            "lbfgs" => Some(Method::Lbfgs(Lbfgs::default())),
            "lbfgs-nopre" => Some(Method::Lbfgs(Lbfgs { precondition: false, ..Lbfgs::default() })),
            "fire" => Some(Method::Fire(Fire::default())),
            "cg" => Some(Method::Cg(Cg::default())),
            _ => None,
        }
    }
}

impl Minimizer for Method {
    fn name(&self) -> String {
        match self {
            Method::Lbfgs(m) => m.name(),
            Method::Fire(m) => m.name(),
            Method::Cg(m) => m.name(),
        }
    }

    fn minimize(
        &self,
        obj: &mut dyn Objective,
        x: &mut [f64],
        crit: &Criterion,
        opts: &RunOptions,
        monitor: Option<Monitor<'_>>,
    ) -> Report {
        match self {
            Method::Lbfgs(m) => m.minimize(obj, x, crit, opts, monitor),
            Method::Fire(m) => m.minimize(obj, x, crit, opts, monitor),
            Method::Cg(m) => m.minimize(obj, x, crit, opts, monitor),
        }
    }
}

/// `max_k |v_k|`.
pub fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, a| if a.abs() > m || a.is_nan() { a.abs() } else { m })
}

/// `a · b` over `min(len)` elements, in a fixed order: eight running sums, element k going to
/// sum k mod 8 (the remainder after the last full block of eight to the first sums), combined
/// pairwise at the end. The order depends on the length only, so the result is deterministic;
/// the eight independent chains vectorize and hide the addition's latency, where a single
/// running sum is one dependent chain (measured: the L-BFGS two-loop recursion, ~4m dot products of length
/// 6N + 6 per iteration, cost as much as a tenth of a 100-grain evaluation at m = 30).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    dot_mixed(a, b)
}

/// [`dot`] for f32 or f64 slices, in f64 and in the same order (so on two f64 slices it is
/// `dot`): L-BFGS stores its pairs in f32.
#[inline]
pub(crate) fn dot_mixed<A: Copy + Into<f64>, B: Copy + Into<f64>>(a: &[A], b: &[B]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..8 {
            acc[l] += x[l].into() * y[l].into();
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[l] += (*x).into() * (*y).into();
    }
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]))
}

/// Shared bookkeeping of a run: counts, caps, timing, trace, monitor, final report.
pub(crate) struct Driver<'m, 'o> {
    pub crit: Criterion,
    pub trace_every: usize,
    pub evaluations: usize,
    pub iterations: usize,
    pub rebases: usize,
    pub restarts: usize,
    pub capped_steps: usize,
    /// The point last passed to `eval` (residuals/observe contract).
    last_eval: Vec<f64>,
    trace: Option<Trace>,
    monitor: Option<Monitor<'m>>,
    wall: Instant,
    cpu0: Option<f64>,
    name: String,
    obs: Vec<f64>,
    _o: std::marker::PhantomData<&'o ()>,
}

impl<'m, 'o> Driver<'m, 'o> {
    pub fn new(name: String, obj: &dyn Objective, crit: &Criterion, opts: &RunOptions, monitor: Option<Monitor<'m>>) -> Self {
        let trace = (opts.trace_every > 0).then(|| Trace { names: obj.observable_names(), rows: Vec::new() });
        Driver {
            crit: *crit,
            trace_every: opts.trace_every,
            evaluations: 0,
            iterations: 0,
            rebases: 0,
            restarts: 0,
            capped_steps: 0,
            last_eval: Vec::new(),
            trace,
            monitor,
            wall: Instant::now(),
            cpu0: cpu_seconds(),
            name,
            obs: Vec::new(),
            _o: std::marker::PhantomData,
        }
    }

    /// Evaluate, counting; returns the value.
    pub fn eval(&mut self, obj: &mut dyn Objective, x: &[f64], g: &mut [f64]) -> f64 {
        self.evaluations += 1;
        self.last_eval.clear();
        self.last_eval.extend_from_slice(x);
        obj.eval(x, g)
    }

    /// Make `x` the point last evaluated, re-evaluating `f` and `g` there if it is not (a line
    /// search may accept an earlier trial than its last).
    pub fn ensure_last(&mut self, obj: &mut dyn Objective, x: &[f64], f: &mut f64, g: &mut [f64]) {
        if self.last_eval.as_slice() != x {
            *f = self.eval(obj, x, g);
        }
    }

    /// The objective re-based its variables: its cached evaluation now stands for the new `x`.
    pub fn rebased(&mut self, x: &[f64]) {
        self.last_eval.clear();
        self.last_eval.extend_from_slice(x);
    }

    pub fn out_of_budget(&self) -> bool {
        self.iterations >= self.crit.max_iterations || self.evaluations >= self.crit.max_evaluations
    }

    /// After an accepted iteration (or at the start): residuals, trace, monitor. Returns the
    /// residuals and whether the monitor asked to stop.
    pub fn observe(&mut self, obj: &mut dyn Objective, x: &[f64], g: &[f64], f: f64) -> (Residuals, bool) {
        debug_assert_eq!(self.last_eval.as_slice(), x, "residuals must be asked at the last evaluated point");
        let r = obj.residuals(x, g);
        let tracing = self.trace.is_some() && self.iterations % self.trace_every == 0;
        if tracing || self.monitor.is_some() {
            self.obs.clear();
            obj.observe(x, &mut self.obs);
        }
        if let Some(t) = &mut self.trace {
            if tracing {
                t.rows.push(TraceRow { iteration: self.iterations, evaluations: self.evaluations, value: f, residuals: r, observables: self.obs.clone() });
            }
        }
        let mut stop = false;
        if let Some(m) = &mut self.monitor {
            stop = !m(&Progress { iteration: self.iterations, evaluations: self.evaluations, value: f, residuals: r, observables: &self.obs });
        }
        (r, stop)
    }

    pub fn finish(mut self, obj: &mut dyn Objective, x: &[f64], f: f64, r: Residuals, status: Status) -> Report {
        if let Some(t) = &mut self.trace {
            if t.rows.last().map_or(true, |row| row.iteration != self.iterations) && self.last_eval.as_slice() == x {
                self.obs.clear();
                obj.observe(x, &mut self.obs);
                t.rows.push(TraceRow { iteration: self.iterations, evaluations: self.evaluations, value: f, residuals: r, observables: self.obs.clone() });
            }
        }
        let cpu = match (self.cpu0, cpu_seconds()) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        Report {
            method: self.name,
            status,
            criterion: self.crit,
            iterations: self.iterations,
            evaluations: self.evaluations,
            rebases: self.rebases,
            restarts: self.restarts,
            capped_steps: self.capped_steps,
            value: f,
            residuals: r,
            wall_seconds: self.wall.elapsed().as_secs_f64(),
            cpu_seconds: cpu,
            trace: self.trace,
        }
    }
}

/// What every minimizer holds after its opening: the driver, gradient `g` and value `f` at the
/// start, the preconditioner diagonal `p`, and the start's residuals.
pub(crate) struct Opening<'m, 'o> {
    pub drv: Driver<'m, 'o>,
    pub g: Vec<f64>,
    pub f: f64,
    pub p: Vec<f64>,
    pub res: Residuals,
}

/// The opening the minimizers share: first evaluation, preconditioner, first convergence
/// check. `Err(report)` when the run ends there (non-finite start, already converged, or
/// interrupted by the monitor).
pub(crate) fn open<'m, 'o>(mut drv: Driver<'m, 'o>, obj: &mut dyn Objective, x: &[f64], precondition: bool) -> Result<Opening<'m, 'o>, Report> {
    let n = obj.dim();
    let mut g = vec![0.0; n];
    let f = drv.eval(obj, x, &mut g);
    if !f.is_finite() || !inf_norm(&g).is_finite() {
        let r = obj.residuals(x, &g);
        return Err(drv.finish(obj, x, f, r, Status::NonFinite));
    }
    let mut p = vec![1.0; n];
    precond(obj, x, &mut p, precondition);
    let (res, stop) = drv.observe(obj, x, &g, f);
    if res.meets(&drv.crit) {
        return Err(drv.finish(obj, x, f, res, Status::Converged));
    }
    if stop {
        return Err(drv.finish(obj, x, f, res, Status::Interrupted));
    }
    Ok(Opening { drv, g, f, p, res })
}

/// The preconditioner at `x`, or ones when the objective has none or `use_it` is false.
/// Invalid entries (non-positive, non-finite) are replaced by 1 so a bad preconditioner cannot
/// break descent.
pub(crate) fn precond(obj: &mut dyn Objective, x: &[f64], p: &mut [f64], use_it: bool) {
    let have = use_it && obj.preconditioner(x, p);
    if !have {
        p.iter_mut().for_each(|v| *v = 1.0);
    } else {
        p.iter_mut().for_each(|v| {
            if !(v.is_finite() && *v > 0.0) {
                *v = 1.0
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_meet_only_measured_and_need_one() {
        let c = Criterion::default();
        assert!(!Residuals::default().meets(&c), "nothing measured is not convergence");
        let r = Residuals { force: Some(5e-4), stress: Some(2e-4), ..Residuals::default() };
        assert!(r.meets(&c));
        let r = Residuals { force: Some(5e-4), stress: Some(2e-3), ..Residuals::default() };
        assert!(!r.meets(&c));
        let r = Residuals { force: Some(f64::NAN), ..Residuals::default() };
        assert!(!r.meets(&c), "NaN never meets a tolerance");
    }

    /// Every length up to three blocks, remainders included, against the exact value (small
    /// integers: every partial sum is exact); and the documented order on a case where the order
    /// shows: 1e16 and -1e16 in sums 0 and 4 cancel before the 1.0s in other sums are added.
    #[test]
    fn dot_is_exact_on_integers_and_sums_in_the_documented_order() {
        for n in 0..=24usize {
            let a: Vec<f64> = (0..n).map(|k| (k % 7) as f64 - 3.0).collect();
            let b: Vec<f64> = (0..n).map(|k| (k % 5) as f64 + 1.0).collect();
            let exact: f64 = (0..n).map(|k| a[k] * b[k]).sum();
            assert_eq!(dot(&a, &b), exact, "n = {n}");
        }
        let mut a = vec![1.0; 8];
        a[0] = 1e16;
        a[4] = -1e16;
        let ones = vec![1.0; 8];
        // A single running sum loses the ones after 1e16 to rounding (1e16 + 1 = 1e16); here
        // sums 0 and 4 cancel first and all six ones survive.
        assert_eq!(dot(&a, &ones), 6.0);
        assert_ne!(a.iter().sum::<f64>(), 6.0);
    }

    #[test]
    fn inf_norm_propagates_nan() {
        assert_eq!(inf_norm(&[1.0, -3.0, 2.0]), 3.0);
        assert!(inf_norm(&[1.0, f64::NAN, 2.0]).is_nan());
    }
}
