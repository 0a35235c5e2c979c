//! Analytic lens overlap of two spheres.
//!
//! Spheres of radii r_1, r_2 with centres a distance d apart overlap when d < r_1 + r_2:
//! - d ≤ |r_1 - r_2|: the smaller sphere lies inside, V = (4/3) π min(r)³, dV/dd = 0;
//! - otherwise the lens V = π (r_1 + r_2 - d)² (d² + 2 d (r_1 + r_2) - 3 (r_1 - r_2)²) / (12 d),
//!   and dV/dd = -π a², a the radius of the intersection circle,
//!   a² = r_1² - x², x = (d² + r_1² - r_2²) / (2 d) the circle's distance from centre 1.
//!
//! With û = (r_B - r_A)/d, dV/dr_A = -dV/dd · ∂d/∂r_A = π a² û: the area vector of A's spherical
//! cap (its projection is the disc of radius a). A sphere's surface is everywhere normal to the
//! lever arm from its centre, so both torques vanish.

use std::f64::consts::PI;

use nalgebra::Vector3;

use super::Overlap;
use crate::Pose;

/// Lens overlap of sphere A (radius `ra`) and sphere B (radius `rb`); `None` when disjoint or
/// touching. Face masks are 0 (a sphere has no faces).
pub(super) fn sphere_sphere(ra: f64, pa: &Pose, rb: f64, pb: &Pose) -> Option<Overlap> {
    let u = pb.r - pa.r;
    let d = u.norm();
    let rs = ra + rb;
    if !(d < rs) {
        return None;
    }
    let rd = ra - rb;
    let (volume, dv_dr_a) = if d <= rd.abs() {
        let rm = ra.min(rb);
        (4.0 / 3.0 * PI * rm * rm * rm, Vector3::zeros())
    } else {
        let h = rs - d;
        let v = PI * h * h * (d * d + 2.0 * d * rs - 3.0 * rd * rd) / (12.0 * d);
        // a² = r_1² - x² = (r_1 - x)(r_1 + x), with r_1 - x = (r_2² - (d - r_1)²)/(2d):
        // factored so that a² stays accurate for a shallow lens.
        let x = (d * d + ra * ra - rb * rb) / (2.0 * d);
        let a2 = ((rb - d + ra) * (rb + d - ra) / (2.0 * d)) * (ra + x);
        (v, (PI * a2.max(0.0) / d) * u)
    };
    if !(volume > 0.0) {
        return None;
    }
    Some(Overlap {
        volume,
        dv_dr_a,
        dv_dtheta_a: Vector3::zeros(),
        dv_dtheta_b: Vector3::zeros(),
        faces_a: 0,
        faces_b: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn at(x: f64) -> Pose {
        Pose::new(Vector3::new(x, 0.0, 0.0), UnitQuaternion::identity())
    }

    /// Independent reference: equal spheres, V = π (4r + d)(2r - d)² / 12.
    #[test]
    fn equal_spheres_closed_form() {
        let r = 0.62;
        for &d in &[1e-3, 0.1, 0.5, 1.0, 1.2, 1.2399] {
            let o = sphere_sphere(r, &at(0.0), r, &at(d)).unwrap();
            let v = PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
            assert!((o.volume - v).abs() <= 1e-14 * v.max(1e-300) + 1e-16, "d = {d}");
            // Circle radius² for equal spheres: r² - d²/4.
            let a2 = r * r - d * d / 4.0;
            assert!((o.dv_dr_a.x - PI * a2).abs() < 1e-13);
        }
        assert!(sphere_sphere(r, &at(0.0), r, &at(2.0 * r)).is_none());
    }

    #[test]
    fn contained_sphere() {
        let o = sphere_sphere(1.0, &at(0.0), 0.3, &at(0.5)).unwrap();
        assert!((o.volume - 4.0 / 3.0 * PI * 0.027).abs() < 1e-15);
        assert_eq!(o.dv_dr_a, Vector3::zeros());
        let o = sphere_sphere(0.5, &at(0.0), 0.5, &at(0.0)).unwrap();
        assert!((o.volume - 4.0 / 3.0 * PI * 0.125).abs() < 1e-15);
    }
}
