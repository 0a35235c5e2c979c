//! The pressure ladder and the jamming density (docs/design.md §3.8).
//!
//! From a packing, minimize the enthalpy at each pressure of a list in turn (each step starts
//! from the previous step's packing), recording φ, ⟨δ⟩, Z, U and H. The paper follows Smith et
//! al. (PRE 2010): "external pressure was reduced and contact depth was extrapolated". Our
//! definition: contact depth δ_ab = V_ab / |S_ab| (S_ab the contact's area vector), and φ_J is
//! the intercept at ⟨δ⟩ = 0 of the least-squares line φ = φ_J + b ⟨δ⟩ through the ladder's
//! `fit_points` lowest pressures. Near jamming φ - φ_J and ⟨δ⟩ are both linear in the typical
//! overlap, so the line is the leading order; the fit reports the intercept's standard error,
//! the slope, R² and the residuals so that curvature (pressures too high) shows.

use packing::Packing;

use super::{reborrow, relax, RelaxOptions, Summary};
use crate::minimize::{Monitor, Report};
use crate::{ExternalStress, SimError};

/// One rung of the ladder.
#[derive(Clone, Debug)]
pub struct LadderStep {
    /// External pressure of the rung (Y).
    pub p_ext: f64,
    /// Observables of the relaxed state.
    pub summary: Summary,
    /// The minimizer's report.
    pub report: Report,
    /// The relaxed packing of this rung.
    pub packing: Packing,
}

/// Least-squares fit φ = φ_J + b ⟨δ⟩.
#[derive(Clone, Debug, PartialEq)]
pub struct PhiJFit {
    /// Intercept φ_J (dimensionless).
    pub phi_j: f64,
    /// Standard error of φ_J, s sqrt(Σx² / (n S_xx)) with s² = SSE / (n - 2) the residual
    /// variance. NaN for two points: the line passes through both, so the residual variance
    /// (0 / 0 degrees of freedom) and the error are undefined (JSON writers print null).
    pub phi_j_stderr: f64,
    /// Slope b = dφ/d⟨δ⟩ (V_p^(-1/3)).
    pub slope: f64,
    /// Standard error of the slope, s / sqrt(S_xx); NaN for two points (as `phi_j_stderr`).
    pub slope_stderr: f64,
    /// Coefficient of determination R²; NaN for two points (it would be 1 for any two).
    pub r2: f64,
    /// Root-mean-square residual of φ.
    pub rms_residual: f64,
    /// Number of points fitted.
    pub n_points: usize,
    /// The (⟨δ⟩, φ) points fitted.
    pub points: Vec<(f64, f64)>,
}

/// Fit φ = φ_J + b ⟨δ⟩ to `points` = (⟨δ⟩, φ); `None` for fewer than two points or no spread
/// in ⟨δ⟩.
pub fn fit_phi_j(points: &[(f64, f64)]) -> Option<PhiJFit> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = points.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = points.iter().map(|p| (p.1 - my).powi(2)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let sse: f64 = points.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    // Two points leave no degree of freedom for the residual variance: undefined, not 0.
    let s2 = if n > 2 { sse / (nf - 2.0) } else { f64::NAN };
    let sxx_sum_sq: f64 = points.iter().map(|p| p.0 * p.0).sum();
    Some(PhiJFit {
        phi_j: a,
        phi_j_stderr: (s2 * sxx_sum_sq / (nf * sxx)).sqrt(),
        slope: b,
        slope_stderr: (s2 / sxx).sqrt(),
        r2: if n == 2 { f64::NAN } else if syy > 0.0 { 1.0 - sse / syy } else { 1.0 },
        rms_residual: (sse / nf).sqrt(),
        n_points: n,
        points: points.to_vec(),
    })
}

/// A finished ladder.
#[derive(Clone, Debug)]
pub struct Ladder {
    /// One step per pressure, in the order given.
    pub steps: Vec<LadderStep>,
    /// The φ_J fit over the `fit_points` lowest pressures (`None` if fewer than two usable).
    pub fit: Option<PhiJFit>,
    /// The packing after the last step.
    pub packing: Packing,
}

/// Run the ladder from `packing` through `pressures` (Y, each > 0; usually decreasing), fitting
/// φ_J over the `fit_points` lowest pressures whose state has contacts and whose minimization
/// ended in an accepted state (converged or settled; a rung that hit its cap is left out). `on_step` sees each
/// finished step; the monitor sees each iteration.
pub fn ladder(
    packing: Packing,
    pressures: &[f64],
    fit_points: usize,
    opts: &RelaxOptions,
    mut monitor: Option<Monitor<'_>>,
    mut on_step: impl FnMut(&LadderStep),
) -> Result<Ladder, SimError> {
    if pressures.is_empty() {
        return Err(SimError::InvalidInput("the pressure ladder is empty".into()));
    }
    if let Some(p) = pressures.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(SimError::InvalidInput(format!("ladder pressure {p} must be finite and > 0")));
    }
    let mut current = packing;
    let mut steps = Vec::with_capacity(pressures.len());
    for &p in pressures {
        let r = relax(current, ExternalStress::hydrostatic(p), opts, reborrow(&mut monitor))?;
        current = r.packing.clone();
        let step = LadderStep { p_ext: p, summary: r.summary, report: r.report, packing: r.packing };
        on_step(&step);
        steps.push(step);
    }
    let mut usable: Vec<&LadderStep> = steps.iter().filter(|s| s.summary.n_contacts > 0 && s.report.status.accepted()).collect();
    usable.sort_by(|a, b| a.p_ext.total_cmp(&b.p_ext));
    let pts: Vec<(f64, f64)> = usable.iter().take(fit_points).map(|s| (s.summary.mean_depth, s.summary.phi)).collect();
    Ok(Ladder { steps, fit: fit_phi_j(&pts), packing: current })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_an_exact_line_and_its_noise() {
        let pts: Vec<(f64, f64)> = (0..5).map(|k| (1e-3 * k as f64 + 1e-4, 0.64 + 12.0 * (1e-3 * k as f64 + 1e-4))).collect();
        let f = fit_phi_j(&pts).unwrap();
        assert!((f.phi_j - 0.64).abs() < 1e-12 && (f.slope - 12.0).abs() < 1e-9);
        assert!(f.phi_j_stderr < 1e-12 && (f.r2 - 1.0).abs() < 1e-12);
        // Add alternating noise ±1e-4: the intercept moves by less than a few standard errors.
        let noisy: Vec<(f64, f64)> = pts.iter().enumerate().map(|(k, p)| (p.0, p.1 + if k % 2 == 0 { 1e-4 } else { -1e-4 })).collect();
        let g = fit_phi_j(&noisy).unwrap();
        assert!(g.phi_j_stderr > 0.0);
        assert!((g.phi_j - 0.64).abs() < 3.0 * g.phi_j_stderr + 1e-12);
        assert!(g.rms_residual > 5e-5 && g.rms_residual < 1.5e-4);
    }

    #[test]
    fn fit_needs_two_distinct_depths() {
        assert!(fit_phi_j(&[(1e-3, 0.6)]).is_none());
        assert!(fit_phi_j(&[(1e-3, 0.6), (1e-3, 0.61)]).is_none());
    }

    #[test]
    fn three_point_standard_errors_by_hand() {
        // x = 1, 2, 3; y = 1, 3, 2: mean x = y = 2, S_xx = 2, S_xy = 1, so b = 1/2 and a = 1;
        // residuals -1/2, 1, -1/2: SSE = 3/2, s² = SSE / (n - 2) = 3/2, Σx² = 14, S_yy = 2.
        // stderr(a) = s sqrt(Σx² / (n S_xx)) = sqrt(3/2 · 14 / 6) = sqrt(3.5),
        // stderr(b) = s / sqrt(S_xx) = sqrt(0.75), R² = 1 - SSE / S_yy = 1/4, rms = sqrt(1/2).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs().max(1.0);
        let f = fit_phi_j(&[(1.0, 1.0), (2.0, 3.0), (3.0, 2.0)]).unwrap();
        assert!(close(f.phi_j, 1.0) && close(f.slope, 0.5), "{f:?}");
        assert!(close(f.phi_j_stderr, 3.5f64.sqrt()) && close(f.slope_stderr, 0.75f64.sqrt()), "{f:?}");
        assert!(close(f.r2, 0.25) && close(f.rms_residual, 0.5f64.sqrt()) && f.n_points == 3, "{f:?}");
        // The same at the scale of a ladder: x in 1e-3, φ = 0.6 + 1e-3 y. a = 0.601, b = 1/2,
        // s² = 1.5e-6, stderr(a) = sqrt(1.5e-6 · 14e-6 / 6e-6) = 1e-3 sqrt(3.5), stderr(b) as above.
        let g = fit_phi_j(&[(1e-3, 0.601), (2e-3, 0.603), (3e-3, 0.602)]).unwrap();
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
        assert!(near(g.phi_j, 0.601) && near(g.slope, 0.5) && near(g.phi_j_stderr, 1e-3 * 3.5f64.sqrt()), "{g:?}");
        assert!(near(g.slope_stderr, 0.75f64.sqrt()) && near(g.r2, 0.25), "{g:?}");
    }

    #[test]
    fn two_points_give_the_line_but_no_errors() {
        let f = fit_phi_j(&[(1e-3, 0.65), (3e-3, 0.67)]).unwrap();
        assert!((f.phi_j - 0.64).abs() < 1e-12 && (f.slope - 10.0).abs() < 1e-9, "{f:?}");
        assert!(f.phi_j_stderr.is_nan() && f.slope_stderr.is_nan() && f.r2.is_nan(), "{f:?}");
        assert_eq!((f.n_points, f.rms_residual < 1e-12), (2, true));
    }
}
