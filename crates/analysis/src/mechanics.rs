//! Stress, strain and the response to shear histories.
//!
//! Signs and frames (docs/design.md §3.4, §3.6): stresses are Cartesian, compression positive, in units of Y.
//! σ_int = (1/V) Σ_contacts F_{a<-b} ⊗ (r_a - r_b) is symmetric only at torque balance: its
//! symmetric part (σ + σ^T)/2 is analysed and the Frobenius norm of the antisymmetric part
//! |(σ - σ^T)/2| is reported. Principal stresses σ_1 >= σ_2 >= σ_3 are the eigenvalues of the
//! symmetric part; τ_max = (σ_1 - σ_3)/2; p_int = tr σ / 3.
//!
//! Strain from the metric g = h^T h of the current cell and the reference cell matrix h_0 (a
//! Lagrangian strain on the reference frame): ε = (1/2)(h_0^-T g h_0^-1 - I), dimensionless;
//! ε_V = det h / det h_0 - 1 with det h = sqrt(det g).
//!
//! Shear histories: the differential shear modulus G = dΔτ_xy/dε_xy (units of Y; ε_xy is the
//! tensor component, half the engineering shear γ_xy, as in the paper) is the least-squares
//! slope of Δτ_xy against ε_xy over a window of samples. The hysteresis of a closed oscillatory
//! loop is the shoelace integral W = ∮ Δτ_xy dε_xy (energy per unit reference volume per cycle,
//! units of Y; positive when the loop runs clockwise in the (ε, τ) plane, i.e. dissipates).
//! Yield: the first loading step the shear protocol judged unstable (it did not equilibrate,
//! or its strain jumped; `src/tasks/shear.rs` decides) and the applied stresses that bracket
//! the yield stress ([`yield_bracket`]).

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use std::ops::Range;

use crate::error::{check_finite, AnalysisError, Result};

fn arr(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// Summary of an internal stress tensor (units of Y, compression positive).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressSummary {
    /// Symmetric part (σ + σ^T)/2, row-major.
    pub symmetric: [[f64; 3]; 3],
    /// Principal stresses σ_1 >= σ_2 >= σ_3.
    pub principal: [f64; 3],
    /// τ_max = (σ_1 - σ_3)/2.
    pub tau_max: f64,
    /// p_int = tr σ / 3.
    pub pressure: f64,
    /// Frobenius norm of the antisymmetric part (σ - σ^T)/2 (zero at torque balance).
    pub antisymmetric_norm: f64,
}

/// Summarise σ_int.
pub fn stress_summary(sigma: &Matrix3<f64>) -> Result<StressSummary> {
    check_finite("stress component", sigma.as_slice())?;
    let sym = (sigma + sigma.transpose()) * 0.5;
    let anti = (sigma - sigma.transpose()) * 0.5;
    let mut ev: Vec<f64> = sym.symmetric_eigen().eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    Ok(StressSummary {
        symmetric: arr(&sym),
        principal: [ev[0], ev[1], ev[2]],
        tau_max: 0.5 * (ev[0] - ev[2]),
        pressure: sym.trace() / 3.0,
        antisymmetric_norm: anti.norm(),
    })
}

/// Strain of the current cell relative to a reference cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strain {
    /// ε = (1/2)(h_0^-T g h_0^-1 - I), row-major, dimensionless.
    pub eps: [[f64; 3]; 3],
    /// ε_V = sqrt(det g) / det h_0 - 1.
    pub eps_v: f64,
}

/// Strain from the metric `g` (current cell) and the reference cell matrix `h0`.
pub fn strain(g: &Matrix3<f64>, h0: &Matrix3<f64>) -> Result<Strain> {
    check_finite("metric component", g.as_slice())?;
    let det0 = h0.determinant();
    let h0_inv = h0.try_inverse().filter(|_| det0 > 0.0).ok_or(AnalysisError::BadCell(det0))?;
    let detg = g.determinant();
    if detg.is_nan() || detg <= 0.0 {
        return Err(AnalysisError::BadCell(detg));
    }
    let e = (h0_inv.transpose() * g * h0_inv - Matrix3::identity()) * 0.5;
    Ok(Strain { eps: arr(&e), eps_v: detg.sqrt() / det0 - 1.0 })
}

/// A straight-line fit y = slope x + intercept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearFit {
    /// Slope (for G: units of Y).
    pub slope: f64,
    /// Intercept (unit of y).
    pub intercept: f64,
    /// Standard error of the slope from the residual variance; `None` for two points, where
    /// the line passes through both and the residual variance is undefined (not zero).
    pub slope_stderr: Option<f64>,
    /// Coefficient of determination R² (1 when y has no spread).
    pub r_squared: f64,
    /// Number of samples fitted.
    pub n: usize,
}

/// Ordinary least squares of `y` on `x` over the samples `window`.
pub fn linear_fit(x: &[f64], y: &[f64], window: Range<usize>) -> Result<LinearFit> {
    if x.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "fit y",
            expected: x.len(),
            got: y.len(),
        });
    }
    if window.end > x.len() || window.start > window.end {
        return Err(AnalysisError::Setting {
            name: "window",
            reason: format!("{window:?} outside 0..{}", x.len()),
        });
    }
    let (xs, ys) = (&x[window.clone()], &y[window]);
    check_finite("fit x", xs)?;
    check_finite("fit y", ys)?;
    let n = xs.len();
    if n < 2 {
        return Err(AnalysisError::TooFewSamples { what: "linear fit", needed: 2, got: n });
    }
    let mx = xs.iter().sum::<f64>() / n as f64;
    let my = ys.iter().sum::<f64>() / n as f64;
    let sxx: f64 = xs.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(ys).map(|(a, b)| (a - mx) * (b - my)).sum();
    let syy: f64 = ys.iter().map(|v| (v - my).powi(2)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return Err(AnalysisError::Setting {
            name: "window",
            reason: "x does not vary in the window".into(),
        });
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = xs.iter().zip(ys).map(|(a, b)| (b - intercept - slope * a).powi(2)).sum();
    let slope_stderr = (n > 2).then(|| (rss / (n - 2) as f64 / sxx).sqrt());
    let r_squared = if syy > 0.0 { 1.0 - rss / syy } else { 1.0 };
    Ok(LinearFit { slope, intercept, slope_stderr, r_squared, n })
}

/// Differential shear modulus G = dΔτ_xy/dε_xy (units of Y) by least squares over `window`
/// of a history of tensor shear strains `eps_xy` and applied shear-stress differences
/// `dtau_xy` (units of Y).
pub fn shear_modulus(eps_xy: &[f64], dtau_xy: &[f64], window: Range<usize>) -> Result<LinearFit> {
    linear_fit(eps_xy, dtau_xy, window)
}

/// Hysteresis of a closed loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoopArea {
    /// W = ∮ y dx by the shoelace formula over the closed polygon (the last sample joined to
    /// the first): for (x, y) = (ε_xy, Δτ_xy), energy per unit volume per cycle in units of Y,
    /// positive for a clockwise loop.
    pub work: f64,
    /// |W|: the enclosed area.
    pub area: f64,
}

/// Shoelace area of the closed polygon through (x_k, y_k): W = ∮ y dx =
/// (1/2) Σ_k (x_{k+1} - x_k)(y_{k+1} + y_k), indices mod n.
pub fn loop_area(x: &[f64], y: &[f64]) -> Result<LoopArea> {
    if x.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "loop y",
            expected: x.len(),
            got: y.len(),
        });
    }
    if x.len() < 3 {
        return Err(AnalysisError::TooFewSamples { what: "loop area", needed: 3, got: x.len() });
    }
    check_finite("loop x", x)?;
    check_finite("loop y", y)?;
    let n = x.len();
    let mut w = 0.0;
    for k in 0..n {
        let l = (k + 1) % n;
        w += 0.5 * (x[l] - x[k]) * (y[l] + y[k]);
    }
    Ok(LoopArea { work: w, area: w.abs() })
}

/// Loop areas of consecutive cycles of `samples_per_cycle` samples each (a trailing partial
/// cycle is left out).
pub fn loop_areas(x: &[f64], y: &[f64], samples_per_cycle: usize) -> Result<Vec<LoopArea>> {
    if x.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "loop y",
            expected: x.len(),
            got: y.len(),
        });
    }
    if samples_per_cycle < 3 {
        return Err(AnalysisError::TooFewSamples {
            what: "samples per cycle",
            needed: 3,
            got: samples_per_cycle,
        });
    }
    x.chunks_exact(samples_per_cycle)
        .zip(y.chunks_exact(samples_per_cycle))
        .map(|(a, b)| loop_area(a, b))
        .collect()
}

/// Where a stress-controlled history yields: its first unstable loading step and the applied
/// stresses that bracket the yield stress (units of the history's Δτ_xy, e.g. Y or Y/p_ext).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct YieldBracket {
    /// Index of the first unstable step (≥ 1: sample 0 is the unloaded start).
    pub index: usize,
    /// The largest |Δτ_xy| of the stable steps before it: the packing withstood this stress.
    pub last_stable: f64,
    /// |Δτ_xy| of the first unstable step: the packing did not withstand this one.
    pub first_unstable: f64,
}

/// The yield bracket of a history of applied shear-stress differences `dtau_xy` whose step k
/// was judged stable (`stable[k]`: it equilibrated without a strain jump) or not. `None` when
/// every step after the start is stable. When the first unstable step's |Δτ_xy| is not above
/// an amplitude withstood before (a plastic event on a later cycle), `first_unstable` ≤
/// `last_stable` and the pair is not a bracket of a yield stress; callers say so.
pub fn yield_bracket(dtau_xy: &[f64], stable: &[bool]) -> Result<Option<YieldBracket>> {
    if dtau_xy.len() != stable.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "stable flags",
            expected: dtau_xy.len(),
            got: stable.len(),
        });
    }
    check_finite("applied shear stress", dtau_xy)?;
    let Some(index) = (1..stable.len()).find(|&k| !stable[k]) else {
        return Ok(None);
    };
    let last_stable = dtau_xy[..index].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    Ok(Some(YieldBracket { index, last_stable, first_unstable: dtau_xy[index].abs() }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stress_of_a_known_tensor() {
        // diag(3, 2, 1) rotated, plus an antisymmetric part of norm sqrt(2)·0.5
        let r = nalgebra::Rotation3::from_euler_angles(0.4, 0.2, -0.7).into_inner();
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, 2.0, 1.0));
        let w = Matrix3::new(0.0, 0.5, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0);
        let s = stress_summary(&(r * d * r.transpose() + w)).unwrap();
        for (a, b) in s.principal.iter().zip([3.0, 2.0, 1.0]) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!((s.tau_max - 1.0).abs() < 1e-12 && (s.pressure - 2.0).abs() < 1e-12);
        assert!((s.antisymmetric_norm - 0.5f64 * 2f64.sqrt()).abs() < 1e-12);
        assert!(stress_summary(&Matrix3::from_element(f64::NAN)).is_err());
    }

    #[test]
    fn strain_of_a_simple_shear_and_a_dilation() {
        let h0 = Matrix3::new(2.0, 0.3, 0.0, 0.0, 1.5, 0.1, 0.0, 0.0, 1.8);
        // h = F h0 with F = (1 + a) I: ε = ((1+a)² - 1)/2 I, ε_V = (1+a)³ - 1
        let a = 0.01;
        let h = h0 * (1.0 + a);
        let measured = strain(&(h.transpose() * h), &h0).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let e = if i == j { ((1.0 + a) * (1.0 + a) - 1.0) / 2.0 } else { 0.0 };
                assert!((measured.eps[i][j] - e).abs() < 1e-14);
            }
        }
        assert!((measured.eps_v - ((1.0 + a).powi(3) - 1.0)).abs() < 1e-13);
        // h = h0 + γ e_x e_y^T h0 ... in the frame of h0: h = h0 (I + γ e_x e_y^T) gives
        // h0^-T g h0^-1 - I -> with h0 = I: ε_xy = γ/2, ε_yy = γ²/2, ε_V = 0.
        let g = 0.02;
        let hs = Matrix3::new(1.0, g, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let measured = strain(&(hs.transpose() * hs), &Matrix3::identity()).unwrap();
        assert!(
            (measured.eps[0][1] - g / 2.0).abs() < 1e-15
                && (measured.eps[1][1] - g * g / 2.0).abs() < 1e-15
        );
        assert!(measured.eps_v.abs() < 1e-15);
        assert!(strain(&Matrix3::identity(), &Matrix3::zeros()).is_err());
    }

    #[test]
    fn modulus_of_a_linear_history() {
        // Δτ = 0.37 ε + 1e-5 on a ramp, noise-free: exact slope and R² = 1.
        let eps: Vec<f64> = (0..50).map(|k| 1e-4 * k as f64).collect();
        let tau: Vec<f64> = eps.iter().map(|e| 0.37 * e + 1e-5).collect();
        let f = shear_modulus(&eps, &tau, 10..40).unwrap();
        assert!((f.slope - 0.37).abs() < 1e-10 && (f.intercept - 1e-5).abs() < 1e-14);
        assert!((f.r_squared - 1.0).abs() < 1e-12 && f.slope_stderr.unwrap() < 1e-9 && f.n == 30);
        // Piecewise: slope 0.37 then 0.8 after sample 25; the windows see each regime.
        let tau2: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, e)| if k < 25 { 0.37 * e } else { 0.37 * eps[25] + 0.8 * (e - eps[25]) })
            .collect();
        assert!((shear_modulus(&eps, &tau2, 0..26).unwrap().slope - 0.37).abs() < 1e-10);
        assert!((shear_modulus(&eps, &tau2, 25..50).unwrap().slope - 0.8).abs() < 1e-10);
        assert!(shear_modulus(&eps, &tau, 3..4).is_err());
        assert!(shear_modulus(&eps, &tau, 40..60).is_err());
        assert!(shear_modulus(&[1.0; 5], &[1.0; 5], 0..5).is_err());
    }

    /// Pins the least-squares standard error with three points worked by hand (the φ_J
    /// extrapolation itself is `sim::protocol::ladder::fit_phi_j`; this is the analysis
    /// crate's own fit, used for G). (0, 0), (1, 1), (2, 3): x̄ = 1, ȳ = 4/3, Sxx = 2, Sxy = 3,
    /// slope 3/2, intercept -1/6, residuals 1/6, -1/3, 1/6, RSS = 1/6, s² = RSS/(n - 2) = 1/6,
    /// SE(slope) = sqrt(s²/Sxx) = sqrt(1/12); Syy = 14/3, R² = 1 - RSS/Syy = 27/28. Two points
    /// have no residual degree of freedom: SE reported 0.
    #[test]
    fn three_point_fit_by_hand() {
        let f = linear_fit(&[0.0, 1.0, 2.0], &[0.0, 1.0, 3.0], 0..3).unwrap();
        assert!((f.slope - 1.5).abs() < 1e-15 && (f.intercept + 1.0 / 6.0).abs() < 1e-15);
        assert!(
            (f.slope_stderr.unwrap() - (1.0f64 / 12.0).sqrt()).abs() < 1e-15,
            "SE = {:?}",
            f.slope_stderr
        );
        assert!((f.r_squared - 27.0 / 28.0).abs() < 1e-15);
        // the window selects samples: the same three points inside a longer series
        let g = linear_fit(&[9.0, 0.0, 1.0, 2.0, -4.0], &[7.0, 0.0, 1.0, 3.0, 5.0], 1..4).unwrap();
        assert_eq!((g.slope, g.slope_stderr, g.n), (f.slope, f.slope_stderr, 3));
        let two = linear_fit(&[0.0, 1.0], &[0.0, 3.0], 0..2).unwrap();
        assert_eq!((two.slope, two.slope_stderr), (3.0, None));
    }

    #[test]
    fn loop_area_of_an_ellipse() {
        // x = a cos t, y = b cos(t + δ): area π a b sin δ; y (stress) leads x (strain), the
        // loop runs clockwise and dissipates: W = ∮ y dx = +π a b sin δ.
        let (a, b, delta) = (2e-3, 5e-4, 0.3);
        let m = 2000;
        let t: Vec<f64> = (0..m).map(|k| std::f64::consts::TAU * k as f64 / m as f64).collect();
        let x: Vec<f64> = t.iter().map(|t| a * t.cos()).collect();
        let y: Vec<f64> = t.iter().map(|t| b * (t + delta).cos()).collect();
        let l = loop_area(&x, &y).unwrap();
        let rev = loop_area(
            &x.iter().rev().copied().collect::<Vec<_>>(),
            &y.iter().rev().copied().collect::<Vec<_>>(),
        )
        .unwrap();
        assert!((rev.work + l.work).abs() < 1e-12 * l.area);
        let exact = std::f64::consts::PI * a * b * delta.sin();
        // polygon of m vertices inscribed in the ellipse: relative error (2π/m)²/6
        assert!((l.work - exact).abs() < 2e-5 * exact, "{} vs {exact}", l.work);
        // two cycles back to back
        let x2: Vec<f64> = x.iter().chain(&x).copied().collect();
        let y2: Vec<f64> = y.iter().chain(&y).copied().collect();
        let ls = loop_areas(&x2, &y2, m).unwrap();
        assert_eq!(ls.len(), 2);
        assert_eq!(ls[0], l);
        // an elastic (in-phase) response has no area
        let y0: Vec<f64> = x.iter().map(|v| 0.25 * v).collect();
        assert!(loop_area(&x, &y0).unwrap().area < 1e-20);
    }

    #[test]
    fn yield_bracket_of_a_ramp_and_of_a_cycle() {
        // A ramp 0, 1, 2, 3 whose step 3 is unstable: withstood 2, not 3.
        let b = yield_bracket(&[0.0, 1.0, 2.0, 3.0, 2.0], &[true, true, true, false, true])
            .unwrap()
            .unwrap();
        assert_eq!(b, YieldBracket { index: 3, last_stable: 2.0, first_unstable: 3.0 });
        // An oscillation that survives +1 and -1.5, then fails at -1.2 on the way back: the
        // pair is no bracket (first_unstable below an amplitude withstood).
        let b = yield_bracket(
            &[0.0, 1.0, 0.0, -1.5, 0.0, -1.2],
            &[true, true, true, true, true, false],
        )
        .unwrap()
        .unwrap();
        assert_eq!((b.index, b.last_stable, b.first_unstable), (5, 1.5, 1.2));
        // The start is not a loading step; a stable history has no yield.
        assert_eq!(yield_bracket(&[0.0, 1.0], &[false, true]).unwrap(), None);
        // Unstable at the first loading step: withstood nothing but the start.
        assert_eq!(yield_bracket(&[0.0, 0.5], &[true, false]).unwrap().unwrap().last_stable, 0.0);
        assert!(yield_bracket(&[0.0, 1.0], &[true]).is_err());
        assert!(yield_bracket(&[0.0, f64::NAN], &[true, true]).is_err());
    }
}
