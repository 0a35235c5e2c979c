//! FIRE 2.0: the fast inertial relaxation engine as revised by Guénolé et al., Comput. Mater.
//! Sci. 175, 109584 (2020), written from the paper's algorithm description.
//!
//! Damped dynamics `dx/dt = v`, `dv/dt = P F` (`F = -∇f`, the preconditioner `P` as inverse
//! mass), integrated by semi-implicit Euler. Each step: if the power `F·v > 0` for more than
//! `n_delay` steps, grow `Δt` by `f_inc` (to `dt_max`) and shrink the mixing `α` by `f_alpha`;
//! if `F·v ≤ 0`, shrink `Δt` by `f_dec` (not below `dt_min`, and not during the first `n_delay`
//! steps), reset `α`, move back half a step `x -= Δt v / 2` and stop (`v = 0`). Then
//! `v += Δt P F`, mix `v ← (1-α) v + α |v| P F / |F|` (norms in the mass metric: `|v|² = v·P⁻¹v`,
//! `|F|² = F·P F`), `x += Δt v`. One iteration is one step and one evaluation. The objective's
//! `max_step` caps each displacement: a capped step scales the velocity down to the step taken
//! (`v ← (α_max/Δt) v`), so the back-step and the mixing never use motion that did not happen.
//!
//! Time is in the units of `1/sqrt(P ∂²f)`: with a preconditioner that carries the curvature
//! scale the defaults fit; without one, `dt_start` must suit the problem.

use super::{dot, inf_norm, open, precond, Opening, Criterion, Driver, Minimizer, Monitor, Objective, Report, RunOptions, Status};

/// Settings of FIRE 2.0 (the paper's recommended values where it gives them).
#[derive(Clone, Debug, PartialEq)]
pub struct Fire {
    /// Initial time step. Default 0.1.
    pub dt_start: f64,
    /// Largest time step (paper: 10 Δt_MD). Default 1.0.
    pub dt_max: f64,
    /// Smallest time step (paper: 0.02 Δt_MD). Default 0.002.
    pub dt_min: f64,
    /// Steps of positive power before `Δt` may grow, and the initial delay. Default 20.
    pub n_delay: usize,
    /// Consecutive non-positive-power steps after which the run stops
    /// ([`Status::LineSearchFailure`]: FIRE stalls). Default 2000.
    pub n_negative_max: usize,
    /// Time-step growth factor. Default 1.1.
    pub f_inc: f64,
    /// Time-step shrink factor. Default 0.5.
    pub f_dec: f64,
    /// Initial mixing parameter. Default 0.25.
    pub alpha_start: f64,
    /// Mixing decay factor. Default 0.99.
    pub f_alpha: f64,
    /// Do not shrink `Δt` during the first `n_delay` steps. Default true.
    pub initial_delay: bool,
    /// Use the objective's preconditioner as inverse mass. Default true.
    pub precondition: bool,
    /// Consecutive non-finite steps (each undone, `Δt` halved) before [`Status::NonFinite`].
    /// Default 30.
    pub max_non_finite: usize,
}

impl Default for Fire {
    fn default() -> Self {
        Fire {
            dt_start: 0.1,
            dt_max: 1.0,
            dt_min: 0.002,
            n_delay: 20,
            n_negative_max: 2000,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.25,
            f_alpha: 0.99,
            initial_delay: true,
            precondition: true,
            max_non_finite: 30,
        }
    }
}

impl Minimizer for Fire {
    fn name(&self) -> String {
        if self.precondition { "fire".into() } else { "fire-nopre".into() }
    }

    fn minimize(&self, obj: &mut dyn Objective, x: &mut [f64], crit: &Criterion, opts: &RunOptions, monitor: Option<Monitor<'_>>) -> Report {
        let n = obj.dim();
        assert_eq!(x.len(), n, "x has the objective's dimension");
        let drv = Driver::new(self.name(), obj, crit, opts, monitor);
        let Opening { mut drv, mut g, mut f, mut p, mut res } = match open(drv, obj, x, self.precondition) {
            Ok(o) => o,
            Err(report) => return report,
        };
        let mut v = vec![0.0; n];
        let mut x_prev = x.to_vec();
        let mut g_prev = g.clone();
        let mut f_prev;
        let mut dt = self.dt_start;
        let mut alpha = self.alpha_start;
        let (mut n_pos, mut n_neg, mut n_bad) = (0usize, 0usize, 0usize);
        let mut step = 0usize;
        loop {
            if drv.out_of_budget() {
                return drv.finish(obj, x, f, res, Status::IterationCap);
            }
            step += 1;
            // F = -g throughout.
            let power = -dot(&g, &v);
            if power > 0.0 {
                n_pos += 1;
                n_neg = 0;
                if n_pos > self.n_delay {
                    dt = (dt * self.f_inc).min(self.dt_max);
                    alpha *= self.f_alpha;
                }
            } else {
                n_pos = 0;
                n_neg += 1;
                if n_neg > self.n_negative_max {
                    drv.ensure_last(obj, x, &mut f, &mut g);
                    res = obj.residuals(x, &g);
                    return drv.finish(obj, x, f, res, Status::LineSearchFailure);
                }
                if !(self.initial_delay && step < self.n_delay) {
                    if dt * self.f_dec >= self.dt_min {
                        dt *= self.f_dec;
                    }
                    alpha = self.alpha_start;
                }
                for k in 0..n {
                    x[k] -= 0.5 * dt * v[k];
                }
                v.iter_mut().for_each(|vk| *vk = 0.0);
            }
            // Semi-implicit Euler with mixing.
            for k in 0..n {
                v[k] -= dt * p[k] * g[k];
            }
            let vnorm = v.iter().zip(&p).map(|(v, p)| v * v / p).sum::<f64>().sqrt();
            let fnorm = g.iter().zip(&p).map(|(g, p)| g * g * p).sum::<f64>().sqrt();
            if fnorm > 0.0 {
                for k in 0..n {
                    v[k] = (1.0 - alpha) * v[k] - alpha * vnorm * p[k] * g[k] / fnorm;
                }
            }
            // A step cut by the objective's cap is a step of the cut velocity: v ← (h/Δt) v.
            // Why: otherwise v keeps growing by Δt P F while the motion stays capped, and the
            // back-step `x -= Δt v / 2` at the next uphill step (and the mixing, through |v|)
            // acts with a velocity the grains never had; from φ_0 = 0.001 in a fixed-shape
            // cell this threw grains to |s| ~ 1e8 (docs/methods.md, finding 4).
            let cap = obj.max_step(x, &v);
            if !(dt <= cap) {
                let scale = if cap > 0.0 { cap / dt } else { 0.0 };
                v.iter_mut().for_each(|vk| *vk *= scale);
            }
            x_prev.copy_from_slice(x);
            g_prev.copy_from_slice(&g);
            f_prev = f;
            for k in 0..n {
                x[k] += dt * v[k];
            }
            f = drv.eval(obj, x, &mut g);
            drv.iterations += 1;
            if !f.is_finite() || !inf_norm(&g).is_finite() {
                n_bad += 1;
                x.copy_from_slice(&x_prev);
                g.copy_from_slice(&g_prev);
                f = f_prev;
                v.iter_mut().for_each(|vk| *vk = 0.0);
                dt = (dt * self.f_dec).max(f64::MIN_POSITIVE);
                alpha = self.alpha_start;
                if n_bad >= self.max_non_finite {
                    drv.ensure_last(obj, x, &mut f, &mut g);
                    res = obj.residuals(x, &g);
                    return drv.finish(obj, x, f, res, Status::NonFinite);
                }
                continue;
            }
            n_bad = 0;
            drv.ensure_last(obj, x, &mut f, &mut g);
            if obj.rebase(x, &mut g, &mut [&mut v[..]]) {
                drv.rebases += 1;
                drv.rebased(x);
            }
            precond(obj, x, &mut p, self.precondition);
            let (r, stop) = drv.observe(obj, x, &g, f);
            res = r;
            if res.meets(crit) {
                return drv.finish(obj, x, f, res, Status::Converged);
            }
            if stop {
                return drv.finish(obj, x, f, res, Status::Interrupted);
            }
        }
    }
}
