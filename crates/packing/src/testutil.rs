//! Shared helpers of the unit tests: random packings with a fixed seed.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Packing;

/// Uniformly random orientation (Shoemake's method from three uniforms).
pub fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    ))
}

/// N grains of `kind` at uniformly random fractional positions and orientations in the cell
/// spanned by the columns of `lattice` (a sheared one if it is not diagonal).
pub fn random_packing(kind: geom::ShapeKind, n: usize, lattice: Matrix3<f64>, seed: u64) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let shape = geom::Shape::new(kind).unwrap();
    let cell = cell::Cell::from_lattice_vectors(lattice).unwrap();
    let s = (0..n).map(|_| Vector3::new(rng.random(), rng.random(), rng.random())).collect();
    let q = (0..n).map(|_| random_rotation(&mut rng)).collect();
    Packing::new(shape, cell, s, q).unwrap()
}

/// A lattice of edge `l` sheared by `tilt` (a2 gets `tilt * l` along x, a3 half that along y).
pub fn sheared(l: f64, tilt: f64) -> Matrix3<f64> {
    Matrix3::new(l, tilt * l, 0.0, 0.0, l, 0.5 * tilt * l, 0.0, 0.0, l)
}
