//! The large-N limit of an observable measured at several system sizes (the paper's "by
//! extrapolation, we predict the infinite system to have T = 0.058", Sec. III.A.1).
//!
//! Model: `y(N) = y_∞ + a N^(-1/2)`, fitted by ordinary least squares to every realization
//! (one point per packing, not per-N means, so sizes with more seeds weigh more). Why N^(-1/2):
//! T's statistical floor, the mean |g − 1| that counting noise alone produces, falls exactly as
//! 1/√(pairs per bin) ∝ N^(-1/2) at fixed density and bin width (`analysis::rdf`), so this form
//! extrapolates the floor to zero; a structural finite-size effect of another power is
//! absorbed into `a` over the fitted range only. The paper does not say which form it used.
//!
//! Errors are the usual OLS standard errors from the residual variance s² = SSR / (n − 2):
//! SE(y_∞) = s √(1/n + x̄² / Sxx), SE(a) = s / √Sxx, with x = N^(-1/2).

/// A fitted large-N limit.
#[derive(Debug, Clone, PartialEq)]
pub struct LargeNLimit {
    /// y_∞, the intercept at N^(-1/2) = 0.
    pub limit: f64,
    /// Its standard error; `None` with fewer than three points (no residual variance).
    pub limit_err: Option<f64>,
    /// a, the slope against N^(-1/2).
    pub slope: f64,
    /// Its standard error (as `limit_err`).
    pub slope_err: Option<f64>,
    /// Number of points (realizations) fitted.
    pub points: usize,
    /// The distinct sizes N fitted, increasing.
    pub sizes: Vec<u64>,
}

impl LargeNLimit {
    /// The fitted y at size `n`.
    pub fn at(&self, n: f64) -> f64 {
        self.limit + self.slope / n.sqrt()
    }
}

/// Fit `y(N) = y_∞ + a N^(-1/2)` to `(N, y)` points; non-finite y and N = 0 are left out.
/// `None` unless at least two distinct sizes remain.
pub fn large_n_limit(points: &[(u64, f64)]) -> Option<LargeNLimit> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(n, y)| *n > 0 && y.is_finite())
        .map(|&(n, y)| (1.0 / (n as f64).sqrt(), y))
        .collect();
    let mut sizes: Vec<u64> =
        points.iter().filter(|(n, y)| *n > 0 && y.is_finite()).map(|p| p.0).collect();
    sizes.sort_unstable();
    sizes.dedup();
    if sizes.len() < 2 {
        return None;
    }
    let m = pts.len() as f64;
    let xbar = pts.iter().map(|p| p.0).sum::<f64>() / m;
    let ybar = pts.iter().map(|p| p.1).sum::<f64>() / m;
    let sxx: f64 = pts.iter().map(|p| (p.0 - xbar).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - xbar) * (p.1 - ybar)).sum();
    let slope = sxy / sxx;
    let limit = ybar - slope * xbar;
    let (limit_err, slope_err) = if pts.len() > 2 {
        let ssr: f64 = pts.iter().map(|p| (p.1 - limit - slope * p.0).powi(2)).sum();
        let s = (ssr / (m - 2.0)).sqrt();
        (Some(s * (1.0 / m + xbar * xbar / sxx).sqrt()), Some(s / sxx.sqrt()))
    } else {
        (None, None)
    };
    Some(LargeNLimit { limit, limit_err, slope, slope_err, points: pts.len(), sizes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_model_data_give_the_model_back() {
        // y = 0.058 + 0.24 / √N at N = 100, 400, 1600 (the paper's 0.064 at 1600 lies on it).
        let pts: Vec<(u64, f64)> = [100u64, 400, 1600]
            .iter()
            .flat_map(|&n| [(n, 0.058 + 0.24 / (n as f64).sqrt()); 2])
            .collect();
        let f = large_n_limit(&pts).unwrap();
        assert!((f.limit - 0.058).abs() < 1e-15 && (f.slope - 0.24).abs() < 1e-13, "{f:?}");
        assert!(f.limit_err.unwrap() < 1e-14);
        assert!((f.at(1600.0) - 0.064).abs() < 1e-15);
        assert_eq!(f.sizes, vec![100, 400, 1600]);
        assert_eq!(f.points, 6);
    }

    /// Hand computation: N = 1, 4, 16 give x = 1, 1/2, 1/4; with y = 3, 2, 2:
    /// x̄ = 7/12, ȳ = 7/3, Sxx = 7/24, Sxy = 5/12, so a = 10/7, y_∞ = 7/3 − (10/7)(7/12) = 3/2;
    /// residuals 1/14, −3/14, 2/14, SSR = 1/14 = s² (one degree of freedom),
    /// SE(y_∞) = s √(1/3 + (49/144)/(7/24)) = s √(3/2), SE(a) = s √(24/7).
    #[test]
    fn standard_errors_match_a_hand_computation() {
        let f = large_n_limit(&[(1, 3.0), (4, 2.0), (16, 2.0)]).unwrap();
        let s = (1.0f64 / 14.0).sqrt();
        assert!((f.slope - 10.0 / 7.0).abs() < 1e-14);
        assert!((f.limit - 1.5).abs() < 1e-14);
        assert!((f.limit_err.unwrap() - s * 1.5f64.sqrt()).abs() < 1e-14);
        assert!((f.slope_err.unwrap() - s * (24.0f64 / 7.0).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn one_size_or_two_points_say_so() {
        assert!(large_n_limit(&[(100, 0.1), (100, 0.2)]).is_none());
        assert!(large_n_limit(&[(100, 0.1), (400, f64::NAN)]).is_none());
        let f = large_n_limit(&[(100, 0.1), (400, 0.08)]).unwrap();
        assert!(f.limit_err.is_none() && f.slope_err.is_none());
        assert!((f.limit - 0.06).abs() < 1e-15, "{f:?}");
    }
}
