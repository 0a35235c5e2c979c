//! The exact overlap-volume kernel (DESIGN §3). CONTRACT: types fixed, implementation in progress.

use nalgebra::Vector3;

use crate::{GeomError, Pose, Shape};

/// The overlap of grains A and B, all vectors in the lab frame.
///
/// `dv_dr_a` = dV/dr_A = sum over the faces f of I = A ∩ B lying on A's boundary of A_f n_f
/// (n_f A's outward normal); dV/dr_B = -dv_dr_a. It is also the contact's area vector S_ab.
/// `dv_dtheta_a` = dV/dθ_A = sum_f A_f (c_f - r_A) x n_f for a rotation of A about its own
/// centroid (lab-frame rotation vector); `dv_dtheta_b` likewise for B with B's faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// Intersection volume V_ab (unit V_p).
    pub volume: f64,
    /// dV/dr_A (area unit V_p^(2/3)); equals the area vector S_ab; dV/dr_B = -this.
    pub dv_dr_a: Vector3<f64>,
    /// dV/dθ_A about A's centroid (unit V_p).
    pub dv_dtheta_a: Vector3<f64>,
    /// dV/dθ_B about B's centroid (unit V_p).
    pub dv_dtheta_b: Vector3<f64>,
    /// Bit f set when face f of A (index into A's `Polyhedron::faces`) bounds I with positive area.
    pub faces_a: u64,
    /// Bit f set when face f of B bounds I with positive area.
    pub faces_b: u64,
}

/// Overlap of two grains, `Ok(None)` when they do not overlap (V_ab = 0).
pub fn overlap(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose) -> Result<Option<Overlap>, GeomError> {
    let _ = (a, pa, b, pb);
    unimplemented!("overlap kernel in progress")
}
