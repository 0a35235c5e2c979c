//! Strong-Wolfe line search by bracketing and zoom with safeguarded cubic interpolation
//! (the scheme of Nocedal & Wright, *Numerical Optimization*, Alg. 3.5–3.6, written here from
//! the conditions), made robust to non-finite trial values and to round-off near a minimum.
//!
//! Along `φ(α) = f(x + α d)` with `φ'(0) < 0` it returns a step of
//! - *sufficient decrease* (Armijo): `φ(α) ≤ φ(0) + c1 α φ'(0)`, and when possible
//! - *strong curvature*: `|φ'(α)| ≤ c2 |φ'(0)|`.
//!
//! The accepted point is always one of sufficient decrease, so the method descends; when no
//! such point is found the search reports [`LineSearchOutcome::Failed`] and the caller restarts.
//!
//! Round-off: once `f` stops resolving the decrease (`|Δf| ~ ε |f|`), the Armijo test becomes
//! noise. Following the "approximate Wolfe" idea of Hager & Zhang, a trial whose value is within
//! `approx_eps |φ(0)|` of `φ(0)` and whose slope obeys `c2 φ'(0) ≤ φ'(α) ≤ (1 - 2 c1) |φ'(0)|`
//! is accepted on its derivative: it is a decrease up to round-off. A trial with a non-finite
//! value or slope is treated as lying beyond the domain: the bracket's upper end moves to it
//! and the search bisects back.

use super::{dot, Driver, Objective};

/// Parameters of the strong-Wolfe line search (dimensionless).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineSearch {
    /// Sufficient-decrease constant `c1` (0 < c1 < 1/2). Default 1e-4.
    pub c1: f64,
    /// Curvature constant `c2` (c1 < c2 < 1). Default 0.9 (quasi-Newton); CG uses 0.1.
    pub c2: f64,
    /// Largest number of trial evaluations per search. Default 40.
    pub max_evals: usize,
    /// Factor by which the trial step grows while bracketing. Default 4.
    pub expand: f64,
    /// Relative round-off level of `f` below which the approximate-Wolfe test applies:
    /// `φ(α) ≤ φ(0) + approx_eps |φ(0)|`. Default 1e-12 (about 5000 ulp).
    pub approx_eps: f64,
}

impl Default for LineSearch {
    fn default() -> Self {
        LineSearch { c1: 1e-4, c2: 0.9, max_evals: 40, expand: 4.0, approx_eps: 1e-12 }
    }
}

/// How a line search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSearchOutcome {
    /// Both strong-Wolfe conditions hold (or the approximate-Wolfe test in the round-off regime).
    Wolfe,
    /// Sufficient decrease only: the step hit its cap `α_max` or the evaluation budget ran out
    /// after some decrease was found.
    Decrease,
    /// No point of sufficient decrease was found; the state is unchanged.
    Failed,
}

/// Result of a line search: the accepted step (0 when failed), its value, how it ended.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LsResult {
    pub alpha: f64,
    pub f: f64,
    pub outcome: LineSearchOutcome,
}

/// One end of the bracket: step, value, slope; `info` false when value/slope are not finite.
#[derive(Clone, Copy, Debug)]
struct End {
    a: f64,
    f: f64,
    d: f64,
    info: bool,
}

/// Minimizer of the cubic interpolating values and slopes at `p` and `q`; `None` when it does
/// not exist or is not finite.
fn cubic_min(p: End, q: End) -> Option<f64> {
    if !(p.info && q.info) || p.a == q.a {
        return None;
    }
    let d1 = p.d + q.d - 3.0 * (p.f - q.f) / (p.a - q.a);
    let disc = d1 * d1 - p.d * q.d;
    if !(disc >= 0.0) {
        return None;
    }
    let d2 = (q.a - p.a).signum() * disc.sqrt();
    let den = q.d - p.d + 2.0 * d2;
    if den == 0.0 {
        return None;
    }
    let a = q.a - (q.a - p.a) * (q.d + d2 - d1) / den;
    a.is_finite().then_some(a)
}

impl LineSearch {
    /// Search along `d` from `x0` (value `f0`, gradient `g0`). `alpha_init` is the first trial,
    /// `alpha_max` the cap. On return `x_out`/`g_out` hold the accepted point and its gradient
    /// (`x0`/`g0` when failed).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn search(
        &self,
        drv: &mut Driver<'_, '_>,
        obj: &mut dyn Objective,
        x0: &[f64],
        f0: f64,
        g0: &[f64],
        d: &[f64],
        alpha_init: f64,
        alpha_max: f64,
        x_out: &mut [f64],
        g_out: &mut [f64],
    ) -> LsResult {
        let n = x0.len();
        let dphi0 = dot(g0, d);
        x_out.copy_from_slice(x0);
        g_out.copy_from_slice(g0);
        let mut best = LsResult { alpha: 0.0, f: f0, outcome: LineSearchOutcome::Failed };
        if !(dphi0 < 0.0) || !(alpha_max > 0.0) {
            return best;
        }
        let mut xt = vec![0.0; n];
        let mut gt = vec![0.0; n];
        let mut evals = 0usize;
        let c1 = self.c1;
        let c2 = self.c2;
        let armijo = |e: End| e.f <= f0 + c1 * e.a * dphi0;
        // The value is indistinguishable from φ(0) at round-off level: decide by slopes.
        let in_noise = |e: End| (e.f - f0).abs() <= self.approx_eps * f0.abs();
        let curvature = |e: End| e.d.abs() <= -c2 * dphi0;
        // Approximate Wolfe: curvature met and value within round-off of φ(0).
        let approx_ok = |e: End| in_noise(e) && curvature(e);
        // `e` may serve as the lower end of the bracket (the minimum lies beyond it).
        let lower = |e: End, lo: End| if in_noise(e) { e.d < 0.0 } else { armijo(e) && e.f < lo.f };

        // Evaluate the trial step `a`; returns the bracket end.
        let trial = |a: f64, drv: &mut Driver<'_, '_>, obj: &mut dyn Objective, xt: &mut [f64], gt: &mut [f64]| {
            for k in 0..n {
                xt[k] = x0[k] + a * d[k];
            }
            let f = drv.eval(obj, xt, gt);
            let dp = dot(gt, d);
            End { a, f, d: dp, info: f.is_finite() && dp.is_finite() }
        };
        let accept = |e: End, best: &mut LsResult, xt: &[f64], gt: &[f64], x_out: &mut [f64], g_out: &mut [f64], outcome| {
            x_out.copy_from_slice(xt);
            g_out.copy_from_slice(gt);
            *best = LsResult { alpha: e.a, f: e.f, outcome };
        };

        // Bracketing phase.
        let mut prev = End { a: 0.0, f: f0, d: dphi0, info: true };
        let mut a_max = alpha_max;
        let mut a = alpha_init.min(a_max);
        if !(a > 0.0) {
            a = a_max.min(1.0);
        }
        let (mut lo, mut hi);
        loop {
            if evals >= self.max_evals {
                return best;
            }
            let e = trial(a, drv, obj, &mut xt, &mut gt);
            evals += 1;
            if !e.info {
                // Beyond the domain: cap there and bisect back towards the last good step.
                a_max = a;
                a = prev.a + 0.5 * (a - prev.a);
                if a - prev.a <= f64::EPSILON * a.max(1e-300) {
                    return best;
                }
                continue;
            }
            if approx_ok(e) {
                accept(e, &mut best, &xt, &gt, x_out, g_out, LineSearchOutcome::Wolfe);
                return best;
            }
            if !lower(e, prev) {
                lo = prev;
                hi = e;
                break;
            }
            // A decrease (up to round-off) and lower than before: the best point so far.
            accept(e, &mut best, &xt, &gt, x_out, g_out, LineSearchOutcome::Decrease);
            if curvature(e) {
                best.outcome = LineSearchOutcome::Wolfe;
                return best;
            }
            if e.d >= 0.0 {
                lo = e;
                hi = prev;
                break;
            }
            if a >= a_max {
                return best; // capped: decrease without curvature
            }
            prev = e;
            a = (a * self.expand).min(a_max);
        }

        // Zoom: `lo` has sufficient decrease and the lowest value; the minimum lies between.
        while evals < self.max_evals {
            let w = hi.a - lo.a;
            if w.abs() <= 4.0 * f64::EPSILON * lo.a.abs().max(hi.a.abs()) {
                break;
            }
            let (left, right) = if lo.a < hi.a { (lo.a, hi.a) } else { (hi.a, lo.a) };
            let guard = 0.1 * w.abs();
            let mut a = match cubic_min(lo, hi) {
                Some(c) if c > left + guard && c < right - guard => c,
                _ => 0.5 * (lo.a + hi.a),
            };
            if !(a > 0.0) {
                a = 0.5 * (lo.a + hi.a);
            }
            let e = trial(a, drv, obj, &mut xt, &mut gt);
            evals += 1;
            if !e.info {
                hi = End { info: false, ..e };
                continue;
            }
            if approx_ok(e) {
                accept(e, &mut best, &xt, &gt, x_out, g_out, LineSearchOutcome::Wolfe);
                return best;
            }
            if lower(e, lo) {
                accept(e, &mut best, &xt, &gt, x_out, g_out, LineSearchOutcome::Decrease);
                if curvature(e) {
                    best.outcome = LineSearchOutcome::Wolfe;
                    return best;
                }
                if e.d * (hi.a - lo.a) >= 0.0 {
                    hi = lo;
                }
                lo = e;
            } else {
                hi = e;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimize::{Criterion, RunOptions};

    /// φ(α) = (α - 3)² along d = 1 from x = 0 (f(x) = (x - 3)²).
    struct Parabola;
    impl Objective for Parabola {
        fn dim(&self) -> usize {
            1
        }
        fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            g[0] = 2.0 * (x[0] - 3.0);
            (x[0] - 3.0).powi(2)
        }
    }

    /// f = x² for x < 1, non-finite beyond.
    struct Cliff;
    impl Objective for Cliff {
        fn dim(&self) -> usize {
            1
        }
        fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            if x[0] > 1.0 {
                g[0] = f64::NAN;
                return f64::INFINITY;
            }
            g[0] = 2.0 * (x[0] - 2.0);
            (x[0] - 2.0).powi(2)
        }
    }

    fn run(obj: &mut dyn Objective, x0: f64, a0: f64, amax: f64, ls: LineSearch) -> (LsResult, f64) {
        let crit = Criterion::default();
        let mut drv = Driver::new("t".into(), obj, &crit, &RunOptions::default(), None);
        let mut g0 = [0.0];
        let f0 = drv.eval(obj, &[x0], &mut g0);
        let (mut xo, mut go) = ([0.0], [0.0]);
        let r = ls.search(&mut drv, obj, &[x0], f0, &g0, &[1.0], a0, amax, &mut xo, &mut go);
        (r, xo[0])
    }

    #[test]
    fn expands_then_satisfies_strong_wolfe() {
        let ls = LineSearch { c2: 0.1, ..LineSearch::default() };
        let (r, x) = run(&mut Parabola, 0.0, 0.01, f64::INFINITY, ls);
        assert_eq!(r.outcome, LineSearchOutcome::Wolfe);
        // |φ'(α)| = 2|x - 3| ≤ 0.1 · 6.
        assert!((2.0 * (x - 3.0)).abs() <= 0.6 + 1e-12, "x = {x}");
        assert!(r.f < 9.0);
    }

    #[test]
    fn zooms_back_from_overshoot() {
        let ls = LineSearch { c2: 0.1, ..LineSearch::default() };
        let (r, x) = run(&mut Parabola, 0.0, 100.0, f64::INFINITY, ls);
        assert_eq!(r.outcome, LineSearchOutcome::Wolfe);
        assert!((x - 3.0).abs() <= 0.3 + 1e-12, "x = {x}");
    }

    #[test]
    fn respects_the_cap() {
        let (r, x) = run(&mut Parabola, 0.0, 0.5, 1.0, LineSearch { c2: 0.1, ..LineSearch::default() });
        assert_eq!(r.outcome, LineSearchOutcome::Decrease);
        assert_eq!(x, 1.0);
    }

    #[test]
    fn backs_off_non_finite_trials() {
        // Minimum along d at x = 2 lies beyond the cliff at 1: the search must stay finite and
        // still decrease.
        let (r, x) = run(&mut Cliff, 0.0, 10.0, f64::INFINITY, LineSearch::default());
        assert_ne!(r.outcome, LineSearchOutcome::Failed);
        assert!(x <= 1.0 && x > 0.0 && r.f < 4.0 && r.f.is_finite(), "x = {x}, f = {}", r.f);
    }

    #[test]
    fn fails_cleanly_on_ascent_direction() {
        // d = +1 from x = 5 is uphill for (x-3)²: no step is accepted, the state is unchanged.
        let (r, x) = run(&mut Parabola, 5.0, 1.0, f64::INFINITY, LineSearch::default());
        assert_eq!(r.outcome, LineSearchOutcome::Failed);
        assert_eq!(x, 5.0);
        assert_eq!(r.alpha, 0.0);
    }
}
