//! Limited-memory BFGS with a diagonal preconditioner (the paper's minimizer).
//!
//! Direction `d = -H_k ∇f` by the two-loop recursion over the last `m` pairs
//! `s_i = x_{i+1} - x_i`, `y_i = ∇f_{i+1} - ∇f_i`, with the initial inverse Hessian
//! `H_0 = γ P`: `P` the objective's diagonal preconditioner at the current point and
//! `γ = (s·y) / (y·P y)` from the newest pair (the Shanno–Phua scaling in `P`'s metric), so `P`
//! sets the relative scale of the variable blocks and `γ` the common stiffness.
//! A pair enters the history only when `s·y > ε_curv |s| |y|` (positive curvature).
//! The step length comes from the strong-Wolfe [`LineSearch`]; when it fails, or the direction is
//! not one of descent, the history is dropped and the search restarts from `d = -P ∇f`; a second
//! failure in a row ends the run with [`Status::LineSearchFailure`].
//!
//! Re-basing (see [`Objective::rebase`]) keeps the history: the stored pairs of re-based
//! variables then describe curvature in the previous chart, a small, self-correcting error that
//! is cheaper than discarding all pairs every time a few grains re-base.

use std::collections::VecDeque;

use super::{dot, dot_mixed, open, precond, Opening, Criterion, Driver, LineSearch, LineSearchOutcome, Minimizer, Monitor, Objective, Report, RunOptions, Status};

/// Settings of L-BFGS.
#[derive(Clone, Debug, PartialEq)]
pub struct Lbfgs {
    /// Number of stored pairs `m`. Default 120: against 10 it needs ~0.6 of the iterations
    /// on tetrahedra's ladder steps and costs 10–30 % more per iteration at N = 1600
    /// (BENCHMARKS.md, "L-BFGS memory"); it also changes the jammed state reached (φ_J).
    pub memory: usize,
    /// Use the objective's diagonal preconditioner (`false`: `P = I`). Default true.
    pub precondition: bool,
    /// The line search (`c2` = 0.9 by default).
    pub line_search: LineSearch,
    /// Relative curvature threshold `ε_curv` for accepting a pair. Default 1e-10.
    pub curvature_eps: f64,
}

impl Default for Lbfgs {
    fn default() -> Self {
        Lbfgs { memory: 120, precondition: true, line_search: LineSearch::default(), curvature_eps: 1e-10 }
    }
}

/// Pairs whose slots are reserved up front (see `minimize`).
const MAX_PREALLOCATED_PAIRS: usize = 1024;

/// A curvature pair, stored in f32: half the bytes of f64, and the two-loop recursion streams
/// every stored pair twice per iteration, so beyond the caches its cost is the bytes read
/// (at N = 1600, memory 120: 20 % more per iteration than memory 10 in f32 against 30 % in
/// f64, with the same iteration counts: BENCHMARKS.md, "L-BFGS memory"). `rho` = 1 / (s·y)
/// of the stored (rounded) vectors, and all sums are in f64, so H stays symmetric positive
/// definite; rounding s and y only perturbs H, which is an estimate anyway, and every
/// direction is still checked for descent.
struct Pair {
    s: Vec<f32>,
    y: Vec<f32>,
    rho: f64,
}

/// `P v` in place: the objective's block preconditioner when `block`, else `diag(p) v`.
fn apply_p(obj: &dyn Objective, block: bool, p: &[f64], v: &mut [f64]) {
    if !(block && obj.apply_preconditioner(v)) {
        v.iter_mut().zip(p).for_each(|(vk, pk)| *vk *= pk);
    }
}

/// `d = -H g` by the two-loop recursion with `H_0 = γ P` (`P` = [`apply_p`]); `work` is scratch.
///
/// First loop, newest pair to oldest: `α_i = ρ_i s_i·q`, `q ← q - α_i y_i`; second loop,
/// oldest to newest: `β_i = ρ_i y_i·r`, `r ← r + (α_i - β_i) s_i`. Cost: two passes over the
/// stored pairs, 16 m (6N + 6) bytes read per iteration (f32 pairs): beyond the caches
/// (m = 250 pairs of N = 400 grains are 4.8 MB) memory bandwidth, not arithmetic, sets it.
/// Fusing each update with the next dot product (one pass over the work vector fewer)
/// measured within the host's noise (0.7–1.3×), so the plain form is kept.
#[allow(clippy::too_many_arguments)]
fn direction(obj: &dyn Objective, block: bool, g: &[f64], hist: &VecDeque<Pair>, p: &[f64], d: &mut [f64], alpha: &mut Vec<f64>, work: &mut Vec<f64>) {
    d.copy_from_slice(g);
    alpha.clear();
    for pair in hist.iter().rev() {
        let a = pair.rho * dot_mixed(&pair.s, d);
        for (dk, &yk) in d.iter_mut().zip(&pair.y) {
            *dk -= a * f64::from(yk);
        }
        alpha.push(a);
    }
    let gamma = match hist.back() {
        Some(last) => {
            work.clear();
            work.extend(last.y.iter().map(|&v| f64::from(v)));
            apply_p(obj, block, p, work);
            (1.0 / last.rho) / dot_mixed(&last.y, work)
        }
        None => 1.0,
    };
    if !(block && obj.apply_preconditioner(d)) {
        d.iter_mut().zip(p).for_each(|(dk, pk)| *dk *= gamma * pk);
    } else {
        d.iter_mut().for_each(|dk| *dk *= gamma);
    }
    for (pair, a) in hist.iter().zip(alpha.iter().rev()) {
        let b = pair.rho * dot_mixed(&pair.y, d);
        for (dk, &sk) in d.iter_mut().zip(&pair.s) {
            *dk += (a - b) * f64::from(sk);
        }
    }
    d.iter_mut().for_each(|v| *v = -*v);
}

impl Minimizer for Lbfgs {
    fn name(&self) -> String {
        if self.precondition { "lbfgs".into() } else { "lbfgs-nopre".into() }
    }

    fn minimize(&self, obj: &mut dyn Objective, x: &mut [f64], crit: &Criterion, opts: &RunOptions, monitor: Option<Monitor<'_>>) -> Report {
        let n = obj.dim();
        assert_eq!(x.len(), n, "x has the objective's dimension");
        let drv = Driver::new(self.name(), obj, crit, opts, monitor);
        let Opening { mut drv, mut g, mut f, mut p, mut res } = match open(drv, obj, x, self.precondition) {
            Ok(o) => o,
            Err(report) => return report,
        };
        // Capacities bounded so that an absurd `memory` cannot abort on allocation here; the
        // history grows as pairs arrive (each pair holds 2n floats, allocated when it enters).
        let cap = self.memory.min(MAX_PREALLOCATED_PAIRS);
        let mut hist: VecDeque<Pair> = VecDeque::with_capacity(cap + 1);
        let mut d = vec![0.0; n];
        let mut xn = vec![0.0; n];
        let mut gn = vec![0.0; n];
        let mut alpha_buf = Vec::with_capacity(cap);
        let mut work = Vec::with_capacity(n);
        let mut spare: Option<Pair> = None;
        let mut failed_in_row = 0usize;
        loop {
            if drv.out_of_budget() {
                return drv.finish(obj, x, f, res, Status::IterationCap);
            }
            direction(obj, self.precondition, &g, &hist, &p, &mut d, &mut alpha_buf, &mut work);
            let mut gd = dot(&g, &d);
            if !(gd < 0.0) {
                // Not a descent direction (curvature information gone stale): restart.
                hist.clear();
                drv.restarts += 1;
                direction(obj, self.precondition, &g, &hist, &p, &mut d, &mut alpha_buf, &mut work);
                gd = dot(&g, &d);
                if !(gd < 0.0) {
                    return drv.finish(obj, x, f, res, Status::LineSearchFailure);
                }
            }
            let amax = obj.max_step(x, &d);
            // Without history the direction has the preconditioner's scale only: start at a
            // unit-length step and let the bracketing expand.
            let a0 = if hist.is_empty() { (1.0 / d.iter().map(|v| v * v).sum::<f64>().sqrt()).min(1.0) } else { 1.0 };
            let ls = self.line_search.search(&mut drv, obj, x, f, &g, &d, a0, amax, &mut xn, &mut gn);
            if ls.outcome == LineSearchOutcome::Failed {
                failed_in_row += 1;
                if failed_in_row >= 2 || hist.is_empty() {
                    drv.ensure_last(obj, x, &mut f, &mut g);
                    res = obj.residuals(x, &g);
                    return drv.finish(obj, x, f, res, Status::LineSearchFailure);
                }
                hist.clear();
                drv.restarts += 1;
                continue;
            }
            failed_in_row = 0;
            if ls.alpha >= amax {
                drv.capped_steps += 1;
            }
            // Curvature pair, in the buffers of the pair it evicts when the history is full.
            let (mut s, mut y) = match spare.take() {
                Some(p) => (p.s, p.y),
                None => (vec![0.0f32; n], vec![0.0f32; n]),
            };
            for k in 0..n {
                s[k] = (xn[k] - x[k]) as f32;
                y[k] = (gn[k] - g[k]) as f32;
            }
            let sy = dot_mixed(&s, &y);
            let (ss, yy) = (dot_mixed(&s, &s), dot_mixed(&y, &y));
            if sy > self.curvature_eps * (ss * yy).sqrt() && sy.is_finite() {
                if hist.len() >= self.memory {
                    spare = hist.pop_front();
                }
                hist.push_back(Pair { s, y, rho: 1.0 / sy });
            } else {
                spare = Some(Pair { s, y, rho: 0.0 });
            }
            x.copy_from_slice(&xn);
            g.copy_from_slice(&gn);
            f = ls.f;
            drv.iterations += 1;
            drv.ensure_last(obj, x, &mut f, &mut g);
            if obj.rebase(x, &mut g, &mut []) {
                drv.rebases += 1;
                drv.rebased(x);
            }
            precond(obj, x, &mut p, self.precondition);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// No objective behaviour is used by `direction` without a block preconditioner.
    struct Dummy;
    impl Objective for Dummy {
        fn dim(&self) -> usize {
            0
        }
        fn eval(&mut self, _: &[f64], _: &mut [f64]) -> f64 {
            0.0
        }
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// The recursion against the textbook two-loop recursion (Nocedal & Wright, Alg.
    /// 7.4) written out plainly, with H_0 = γ diag(p); and on a quadratic with n exact,
    /// A-conjugate pairs s_i, y_i = A s_i, -H g must be the Newton step -A⁻¹ g.
    #[test]
    fn direction_matches_the_two_loop_recursion_and_inverts_a_quadratic() {
        let n = 13;
        let mut st = 11u64;
        // A = diag(a) + u uᵀ (symmetric positive definite).
        let a: Vec<f64> = (0..n).map(|k| 1.0 + k as f64).collect();
        let u: Vec<f64> = (0..n).map(|_| lcg(&mut st)).collect();
        let apply = |x: &[f64]| -> Vec<f64> {
            let ux: f64 = u.iter().zip(x).map(|(p, q)| p * q).sum();
            (0..n).map(|k| a[k] * x[k] + u[k] * ux).collect()
        };
        // A-conjugate steps (Gram–Schmidt in the A inner product), as exact line searches on the
        // quadratic would give: BFGS then keeps every secant condition H y_i = s_i.
        // The exact pairs in f64; the history stores them rounded to f32 (as `minimize` does).
        let mut exact: Vec<(Vec<f64>, Vec<f64>, f64)> = Vec::new();
        let mut hist: VecDeque<Pair> = VecDeque::new();
        for _ in 0..n {
            let mut s: Vec<f64> = (0..n).map(|_| lcg(&mut st)).collect();
            for (qs, qy, qrho) in &exact {
                let c = s.iter().zip(qy).map(|(p, r)| p * r).sum::<f64>() * qrho;
                for k in 0..n {
                    s[k] -= c * qs[k];
                }
            }
            let y = apply(&s);
            let sy: f64 = s.iter().zip(&y).map(|(p, q)| p * q).sum();
            let (s32, y32): (Vec<f32>, Vec<f32>) = (s.iter().map(|&v| v as f32).collect(), y.iter().map(|&v| v as f32).collect());
            hist.push_back(Pair { rho: 1.0 / dot_mixed(&s32, &y32), s: s32, y: y32 });
            exact.push((s, y, 1.0 / sy));
        }
        let p: Vec<f64> = (0..n).map(|k| 1.0 / (1.0 + k as f64)).collect();
        let g: Vec<f64> = (0..n).map(|_| lcg(&mut st)).collect();
        let mut d = vec![0.0; n];
        direction(&Dummy, false, &g, &hist, &p, &mut d, &mut Vec::new(), &mut Vec::new());

        // Textbook recursion on the stored (rounded) pairs, widened to f64 exactly.
        let dotp = |x: &[f64], y: &[f64]| -> f64 { x.iter().zip(y).map(|(p, q)| p * q).sum() };
        let wide: Vec<(Vec<f64>, Vec<f64>)> = hist.iter().map(|q| (q.s.iter().map(|&v| f64::from(v)).collect(), q.y.iter().map(|&v| f64::from(v)).collect())).collect();
        let mut q = g.clone();
        let mut al = vec![0.0; n];
        for i in (0..n).rev() {
            al[i] = hist[i].rho * dotp(&wide[i].0, &q);
            for k in 0..n {
                q[k] -= al[i] * wide[i].1[k];
            }
        }
        let last = &wide[n - 1];
        let py: Vec<f64> = (0..n).map(|k| p[k] * last.1[k]).collect();
        let gamma = dotp(&last.0, &last.1) / dotp(&last.1, &py);
        let mut r: Vec<f64> = (0..n).map(|k| gamma * p[k] * q[k]).collect();
        for i in 0..n {
            let b = hist[i].rho * dotp(&wide[i].1, &r);
            for k in 0..n {
                r[k] += (al[i] - b) * wide[i].0[k];
            }
        }
        let scale = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            assert!((d[k] + r[k]).abs() <= 1e-12 * scale, "k = {k}: {} vs {}", d[k], -r[k]);
        }
        // With n conjugate exact pairs BFGS reproduces A⁻¹: A d = -g, here up to the pairs'
        // rounding to f32 (relative 6e-8 per entry, amplified by A's condition number ~40).
        let ad = apply(&d);
        for k in 0..n {
            assert!((ad[k] + g[k]).abs() <= 1e-5, "k = {k}: (A d)_k = {} vs -g_k = {}", ad[k], -g[k]);
        }
        // And the mixed-precision dot product is `dot` on widened f32 data, bit for bit.
        let (s0, y0) = &wide[0];
        assert_eq!(dot_mixed(&hist[0].s, &hist[0].y).to_bits(), dot(s0, y0).to_bits());
        assert_eq!(dot_mixed(&hist[0].s, &g).to_bits(), dot(s0, &g).to_bits());
    }
}
