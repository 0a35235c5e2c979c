//! Jamming from a dilute random state (paper Sec. III): N grains at uniformly random fractional
//! positions with uniformly random orientations in a cubic cell at packing fraction `φ_0`
//! (default 0.001), then the enthalpy is minimized at `p_ext` (default 1e-4 Y) in a variable or
//! fixed-shape cell. The cell shrinks by about `(φ_J/φ_0)^(1/3) ≈ 8.6` in length; the
//! neighbour list follows it (its rebuild test accounts for the shrinking cell).
//!
//! Randomness: a ChaCha8 stream seeded with `seed`; uniforms are built from the top 53 bits of
//! each `u64`, so the state depends only on the seed and on this documented order of draws:
//! for each grain, three coordinates, then three uniforms for its orientation (Shoemake).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use cell::Cell;
use geom::{Shape, ShapeKind};
use packing::{CellMode, Packing};

use super::{relax, RelaxOptions, Relaxed};
use crate::minimize::Monitor;
use crate::{ExternalStress, SimError};

/// What to jam.
#[derive(Clone, Debug, PartialEq)]
pub struct JamSpec {
    /// Grain shape.
    pub shape: ShapeKind,
    /// Number of grains N (≥ 1).
    pub n: usize,
    /// Seed of the ChaCha8 stream.
    pub seed: u64,
    /// External pressure p_ext (Y), > 0. Default 1e-4.
    pub p_ext: f64,
    /// Cell mode. Default variable.
    pub mode: CellMode,
    /// Initial packing fraction φ_0 (dimensionless, in (0, 0.5)). Default 0.001.
    pub phi0: f64,
}

impl Default for JamSpec {
    fn default() -> Self {
        JamSpec { shape: ShapeKind::Tetrahedron, n: 100, seed: 1, p_ext: 1e-4, mode: CellMode::Variable, phi0: 1e-3 }
    }
}

/// Uniform in [0, 1) from the top 53 bits.
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniformly random rotation from three uniforms (Shoemake 1992: a unit quaternion with
/// uniformly distributed direction in S³).
pub fn random_rotation(u1: f64, u2: f64, u3: f64) -> UnitQuaternion<f64> {
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(Quaternion::new(b * (tau * u3).cos(), a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin()))
}

/// The dilute random initial state of `spec` (cubic cell of edge `(N V_p / φ_0)^(1/3)`).
pub fn initial_state(spec: &JamSpec) -> Result<Packing, SimError> {
    if spec.n == 0 {
        return Err(SimError::InvalidInput("N must be at least 1".into()));
    }
    if !(spec.phi0 > 0.0 && spec.phi0 < 0.5) {
        return Err(SimError::InvalidInput(format!("initial packing fraction {} must be in (0, 0.5)", spec.phi0)));
    }
    if !(spec.p_ext.is_finite() && spec.p_ext > 0.0) {
        return Err(SimError::InvalidInput(format!("p_ext = {} must be finite and > 0", spec.p_ext)));
    }
    let shape = Shape::new(spec.shape)?;
    let l = (spec.n as f64 * shape.volume() / spec.phi0).cbrt();
    let cell = Cell::try_cubic(l)?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut s = Vec::with_capacity(spec.n);
    let mut q = Vec::with_capacity(spec.n);
    for _ in 0..spec.n {
        s.push(Vector3::new(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng)));
        let (u1, u2, u3) = (uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
        q.push(random_rotation(u1, u2, u3));
    }
    let mut p = Packing::new(shape, cell, s, q)?;
    p.meta.seed = spec.seed;
    p.meta.p_ext = spec.p_ext;
    p.meta.cell_mode = spec.mode;
    Ok(p)
}

/// Jam `spec` (module doc); `opts.enthalpy.mode` is overridden by `spec.mode`.
pub fn jam(spec: &JamSpec, opts: &RelaxOptions, monitor: Option<Monitor<'_>>) -> Result<Relaxed, SimError> {
    let p = initial_state(spec)?;
    let mut o = opts.clone();
    o.enthalpy.mode = spec.mode;
    relax(p, ExternalStress::hydrostatic(spec.p_ext), &o, monitor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_state_is_dilute_cubic_and_seeded() {
        let spec = JamSpec { n: 50, ..JamSpec::default() };
        let a = initial_state(&spec).unwrap();
        let b = initial_state(&spec).unwrap();
        assert!((a.phi() - 1e-3).abs() < 1e-15);
        assert_eq!(a.s, b.s);
        assert_eq!(a.q, b.q);
        let c = initial_state(&JamSpec { seed: 2, ..spec.clone() }).unwrap();
        assert_ne!(a.s, c.s);
        assert!(a.s.iter().all(|s| s.iter().all(|v| (0.0..1.0).contains(v))));
        let g = a.cell.metric();
        assert!((g - nalgebra::Matrix3::from_diagonal_element(g[(0, 0)])).amax() == 0.0);
    }

    #[test]
    fn random_rotations_are_isotropic() {
        // The mean of R e_z over uniformly random rotations vanishes and <(R e_z)_k²> = 1/3.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let m = 20_000;
        let (mut mean, mut sq) = (Vector3::zeros(), Vector3::zeros());
        for _ in 0..m {
            let (u1, u2, u3) = (uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
            let v = random_rotation(u1, u2, u3) * Vector3::z();
            mean += v;
            sq += v.component_mul(&v);
        }
        mean /= m as f64;
        sq /= m as f64;
        // Standard errors: 1/sqrt(3m) ≈ 0.004 for the mean, ≈ 0.002 for the squares.
        assert!(mean.amax() < 0.02, "{mean}");
        assert!((sq - Vector3::repeat(1.0 / 3.0)).amax() < 0.01, "{sq}");
    }

    #[test]
    fn bad_specs_are_errors() {
        for spec in [
            JamSpec { n: 0, ..JamSpec::default() },
            JamSpec { phi0: 0.0, ..JamSpec::default() },
            JamSpec { p_ext: -1.0, ..JamSpec::default() },
            JamSpec { shape: ShapeKind::Octahedral { s: 1.5 }, ..JamSpec::default() },
        ] {
            assert!(initial_state(&spec).is_err(), "{spec:?}");
        }
    }
}
