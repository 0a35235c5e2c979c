//! Nonlinear conjugate gradients: preconditioned Polak–Ribière+ with restarts.
//!
//! With `z = P ∇f` (`P` the diagonal preconditioner), the direction is `d_{k+1} = -z_{k+1} + β d_k`,
//! `β = max(0, z_{k+1}·(∇f_{k+1} - ∇f_k) / (z_k·∇f_k))` (PR+, which restarts itself when `β`
//! would be negative). It also restarts (`β = 0`) every `restart_every` iterations, when
//! successive gradients are far from conjugate (Powell: `|z_k·∇f_{k+1}| ≥ ν z_{k+1}·∇f_{k+1}`),
//! and when `d` is not a descent direction. Steps from the strong-Wolfe [`LineSearch`] with
//! `c2 = 0.1` (CG needs near-exact searches); the first trial after the first iteration is
//! `α_{k-1} (∇f_{k-1}·d_{k-1}) / (∇f_k·d_k)`.

use super::{dot, open, precond, Opening, Criterion, Driver, LineSearch, LineSearchOutcome, Minimizer, Monitor, Objective, Report, RunOptions, Status};

/// Settings of nonlinear CG.
#[derive(Clone, Debug, PartialEq)]
pub struct Cg {
    /// The line search (default `c2` = 0.1).
    pub line_search: LineSearch,
    /// Restart period in iterations; 0 means the dimension `n`. Default 0.
    pub restart_every: usize,
    /// Powell's orthogonality threshold `ν`. Default 0.2.
    pub powell_nu: f64,
    /// Use the objective's preconditioner. Default true.
    pub precondition: bool,
}

impl Default for Cg {
    fn default() -> Self {
        Cg { line_search: LineSearch { c2: 0.1, ..LineSearch::default() }, restart_every: 0, powell_nu: 0.2, precondition: true }
    }
}

impl Minimizer for Cg {
    fn name(&self) -> String {
        if self.precondition { "cg".into() } else { "cg-nopre".into() }
    }

    fn minimize(&self, obj: &mut dyn Objective, x: &mut [f64], crit: &Criterion, opts: &RunOptions, monitor: Option<Monitor<'_>>) -> Report {
        let n = obj.dim();
        assert_eq!(x.len(), n, "x has the objective's dimension");
        let drv = Driver::new(self.name(), obj, crit, opts, monitor);
        let Opening { mut drv, mut g, mut f, mut p, mut res } = match open(drv, obj, x, self.precondition) {
            Ok(o) => o,
            Err(report) => return report,
        };
        let period = if self.restart_every == 0 { n.max(1) } else { self.restart_every };
        let mut z: Vec<f64> = g.iter().zip(&p).map(|(g, p)| g * p).collect();
        let mut d: Vec<f64> = z.iter().map(|v| -v).collect();
        let mut steepest = true;
        let mut since_restart = 0usize;
        let mut prev_alpha_gd: Option<f64> = None;
        let mut xn = vec![0.0; n];
        let mut gn = vec![0.0; n];
        let mut zn = vec![0.0; n];
        loop {
            if drv.out_of_budget() {
                return drv.finish(obj, x, f, res, Status::IterationCap);
            }
            let mut gd = dot(&g, &d);
            if !(gd < 0.0) {
                d.iter_mut().zip(&z).for_each(|(d, z)| *d = -z);
                steepest = true;
                drv.restarts += 1;
                gd = dot(&g, &d);
                if !(gd < 0.0) {
                    return drv.finish(obj, x, f, res, Status::LineSearchFailure);
                }
            }
            let amax = obj.max_step(x, &d);
            // Step-scale memory survives PR+ restarts but not failures.
            let a0 = match prev_alpha_gd {
                Some(agd) if agd / gd > 0.0 => agd / gd,
                _ => (1.0 / dot(&d, &d).sqrt()).min(1.0),
            };
            let ls = self.line_search.search(&mut drv, obj, x, f, &g, &d, a0, amax, &mut xn, &mut gn);
            if ls.outcome == LineSearchOutcome::Failed {
                if steepest {
                    drv.ensure_last(obj, x, &mut f, &mut g);
                    res = obj.residuals(x, &g);
                    return drv.finish(obj, x, f, res, Status::LineSearchFailure);
                }
                d.iter_mut().zip(&z).for_each(|(d, z)| *d = -z);
                steepest = true;
                prev_alpha_gd = None;
                drv.restarts += 1;
                continue;
            }
            prev_alpha_gd = Some(ls.alpha * gd);
            if ls.alpha >= amax {
                drv.capped_steps += 1;
            }
            x.copy_from_slice(&xn);
            f = ls.f;
            drv.iterations += 1;
            drv.ensure_last(obj, x, &mut f, &mut gn);
            if obj.rebase(x, &mut gn, &mut [&mut d[..]]) {
                drv.rebases += 1;
                drv.rebased(x);
            }
            precond(obj, x, &mut p, self.precondition);
            for k in 0..n {
                zn[k] = p[k] * gn[k];
            }
            let zg_new = dot(&zn, &gn);
            let zg_old = dot(&z, &g);
            let beta_pr = (zg_new - dot(&zn, &g)) / zg_old;
            since_restart += 1;
            let powell = dot(&z, &gn).abs() >= self.powell_nu * zg_new;
            let beta = if since_restart >= period || powell || !beta_pr.is_finite() { 0.0 } else { beta_pr.max(0.0) };
            if beta == 0.0 {
                since_restart = 0;
            }
            steepest = beta == 0.0;
            for k in 0..n {
                d[k] = -zn[k] + beta * d[k];
            }
            g.copy_from_slice(&gn);
            z.copy_from_slice(&zn);
            let (r, stop) = drv.observe(obj, x, &g, f);
            res = r;
            if !res.is_finite() {
                return drv.finish(obj, x, f, res, Status::NonFinite);
            }
            if res.meets(crit) {
                return drv.finish(obj, x, f, res, Status::Converged);
            }
            if stop {
                return drv.finish(obj, x, f, res, Status::Interrupted);
            }
        }
    }
}
