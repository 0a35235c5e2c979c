//! Seeded random draws used by baselines and tests (ChaCha8, explicitly seeded, so every draw
//! is reproducible bit for bit on every platform and thread count).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A uniformly random rotation (Haar measure on SO(3)) by Shoemake's method: from three uniform
/// numbers u1, u2, u3 in [0, 1), q = (sqrt(1-u1) sin 2πu2, sqrt(1-u1) cos 2πu2,
/// sqrt(u1) sin 2πu3, sqrt(u1) cos 2πu3) is uniform on the unit 3-sphere.
pub fn uniform_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q)
}

/// `n` uniformly random rotations from the ChaCha8 stream of `seed`.
pub fn uniform_rotations(n: usize, seed: u64) -> Vec<UnitQuaternion<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| uniform_rotation(&mut rng)).collect()
}

/// `n` uniformly random fractional positions in [0, 1)^3 from the ChaCha8 stream of `seed`.
pub fn uniform_points(n: usize, seed: u64) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| Vector3::new(rng.random(), rng.random(), rng.random())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_are_uniform_in_their_low_moments() {
        // For Haar rotations, each column of R is uniform on the sphere: <x_k^2> = 1/3 and
        // <x_k> = 0, and <R_ij> = 0 for all i, j. Standard error of a mean over n draws of a
        // variable of variance ≤ 1/3 is ≤ sqrt(1/(3n)); test at 5σ.
        let n = 20000;
        let qs = uniform_rotations(n, 5);
        let mut mean = nalgebra::Matrix3::<f64>::zeros();
        let mut sq = nalgebra::Matrix3::<f64>::zeros();
        for q in &qs {
            let r = q.to_rotation_matrix().into_inner();
            mean += r;
            sq += r.component_mul(&r);
        }
        mean /= n as f64;
        sq /= n as f64;
        let tol = 5.0 * (1.0 / (3.0 * n as f64)).sqrt();
        for k in 0..9 {
            assert!(mean[k].abs() < tol, "<R> = {mean}");
            assert!((sq[k] - 1.0 / 3.0).abs() < tol, "<R^2> = {sq}");
        }
        assert_eq!(uniform_rotations(3, 9), uniform_rotations(3, 9));
    }
}
