//! Rotation vectors about reference orientations, with the exact derivative of the chart.
//!
//! A grain's orientation is `q = exp(θ) q_ref` (lab-frame rotation vector θ, radians, applied on
//! the left like the overlap kernel's `q -> exp(δω) q`). A change `δθ` of the variable rotates
//! the grain by the lab-frame angle `δω = J_l(θ) δθ`, with the left Jacobian of SO(3)
//!
//! ```text
//!   J_l(θ) = I + (1 - cos t)/t² [θ]× + (t - sin t)/t³ [θ]×²,   t = |θ|,
//! ```
//!
//! because `exp(θ + δθ) = exp(J_l(θ) δθ) exp(θ) + O(δθ²)`. Hence the exact gradient of a
//! function with lab-frame torque `τ = -∂f/∂ω` is `∂f/∂θ = -J_l(θ)ᵀ τ`, valid for any
//! `t < 2π` (J_l is singular only at t = 2π, 4π, ...). Re-basing at a moderate angle keeps
//! `J_l` well conditioned.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Below this angle (rad) the Jacobian's coefficients use their Taylor series to t⁴ (the closed
/// forms lose ~ε/t² relative digits to cancellation; the truncated series' error, ~t⁶/40320,
/// is below 3e-17 there).
const SERIES_BELOW: f64 = 1e-2;

/// `[v]×`, the matrix of `w -> v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `exp(θ)`: rotation by `|θ|` radians about `θ/|θ|` (lab frame).
pub fn exp(theta: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*theta)
}

/// The orientation `exp(θ) q_ref`.
pub fn compose(theta: &Vector3<f64>, q_ref: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    exp(theta) * q_ref
}

/// `((1 - cos t)/t², (t - sin t)/t³)` by their Taylor series to t⁴.
fn coefficients_series(t: f64) -> (f64, f64) {
    let t2 = t * t;
    (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0)
}

/// `((1 - cos t)/t², (t - sin t)/t³)` in closed form.
fn coefficients_closed(t: f64) -> (f64, f64) {
    let t2 = t * t;
    ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
}

/// Left Jacobian `J_l(θ)` of SO(3) (module doc): `δω = J_l(θ) δθ`.
pub fn left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta.norm();
    let (a, b) = if t < SERIES_BELOW { coefficients_series(t) } else { coefficients_closed(t) };
    let k = skew(theta);
    Matrix3::identity() + k * a + k * k * b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lab-frame rotation vector ω with exp(ω) = q_b q_a⁻¹ (small for nearby orientations).
    fn log_diff(qb: &UnitQuaternion<f64>, qa: &UnitQuaternion<f64>) -> Vector3<f64> {
        (qb * qa.inverse()).scaled_axis()
    }

    #[test]
    fn left_jacobian_matches_finite_differences_of_the_chart() {
        let q_ref = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        for theta in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-6, -2e-6, 5e-7),
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(1.2, 0.7, -0.9),
            Vector3::new(-2.5, 0.4, 1.0),
        ] {
            let j = left_jacobian(&theta);
            let h = 1e-6;
            for k in 0..3 {
                let e = Vector3::ith(k, h);
                let qp = compose(&(theta + e), &q_ref);
                let qm = compose(&(theta - e), &q_ref);
                // Central difference of the lab-frame angle: (log(q+ q0⁻¹) - log(q- q0⁻¹)) / 2h.
                let q0 = compose(&theta, &q_ref);
                let col = (log_diff(&qp, &q0) - log_diff(&qm, &q0)) / (2.0 * h);
                let err = (col - j.column(k)).norm();
                // FD truncation ~h² |θ|-dependent curvature (< 1e-11) plus rounding ~1e-16/h.
                assert!(err < 1e-8, "θ = {theta:?}, column {k}: {col:?} vs {:?}", j.column(k));
            }
        }
    }

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        // Same angle, both branches: series truncation ~t⁶/40320 and closed-form cancellation
        // ~ε/t² ≈ 2e-12 relative at t = 1e-2.
        let (a1, b1) = coefficients_series(SERIES_BELOW);
        let (a2, b2) = coefficients_closed(SERIES_BELOW);
        assert!((a1 - a2).abs() < 1e-11 && (b1 - b2).abs() < 1e-10, "{a1} {a2} {b1} {b2}");
    }

    #[test]
    fn jacobian_leaves_the_axis_fixed_and_is_identity_at_zero() {
        let theta = Vector3::new(0.4, 1.0, -0.3);
        let j = left_jacobian(&theta);
        assert!((j * theta - theta).norm() < 1e-15, "rotating about θ itself adds angle linearly");
        assert_eq!(left_jacobian(&Vector3::zeros()), Matrix3::identity());
    }
}
