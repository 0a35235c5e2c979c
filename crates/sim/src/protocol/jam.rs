//! Jamming from a dilute random state (paper Sec. III): N grains at uniformly random fractional
//! positions with uniformly random orientations in a cubic cell at packing fraction `φ_0`
//! (default 0.001), then the enthalpy is minimized at `p_ext` (default 1e-4 Y) in a variable or
//! fixed-shape cell. The cell shrinks by about `(φ_J/φ_0)^(1/3) ≈ 8.6` in length; the
//! neighbour list follows it (its rebuild test accounts for the shrinking cell).
//!
//! Randomness: a ChaCha8 stream seeded with `seed`; uniforms are built from the top 53 bits of
//! each `u64`, so the state depends only on the seed and on this documented order of draws:
//! for each grain, three coordinates, then three uniforms for its orientation (Shoemake).
//!
//! Positions are drawn by random sequential addition: a position whose bounding sphere
//! (circumradius) overlaps an earlier grain's (minimum image in the cubic cell) is drawn again.
//! Why: at φ_0 = 0.001 a few random pairs of N = 1600 would otherwise start deeply overlapped;
//! in a nearly empty cell their large forces act on the cell shape, which nothing else yet
//! resists, and the first quasi-Newton steps then flatten the cell (observed: an eigenvalue
//! spread of g of 5x within 20 iterations, N = 200 spheres). Rejections are rare (probability
//! about 8 N φ_0 R_c³ / V_p per grain), so the state is still uniformly random in practice.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use cell::Cell;
use geom::{Shape, ShapeKind};
use packing::{CellMode, Packing};

use super::{relax, RelaxOptions, Relaxed};
use crate::minimize::{Monitor, Progress, Status};
use crate::{ExternalStress, SimError};

/// What to jam.
#[derive(Clone, Debug, PartialEq)]
pub struct JamSpec {
    /// Grain shape.
    pub shape: ShapeKind,
    /// Number of grains N (1 ≤ N ≤ [`packing::MAX_GRAINS`]).
    pub n: usize,
    /// Seed of the ChaCha8 stream.
    pub seed: u64,
    /// External pressure p_ext (Y), > 0. Default 1e-4.
    pub p_ext: f64,
    /// Cell mode. Default variable.
    pub mode: CellMode,
    /// Initial packing fraction φ_0 (dimensionless, in (0, 0.5)). Default 0.001.
    pub phi0: f64,
    /// Variable cell only: compress first with the cell's shape fixed until
    /// `p_int ≥ precompress · p_ext` (dimensionless, in [0, 1); 0 disables). Default 0.1.
    /// Why: while contacts are sparse nothing resists the cell's shape (a zero mode of H) and
    /// the quasi-Newton steps drift it far from cubic (observed: N = 200 spheres ended with
    /// g's eigenvalues spread 300x and perpendicular widths of 2 grain sizes).
    pub precompress: f64,
    /// Variable cell only: the fixed-shape stage also ends once φ ≥ `free_phi`
    /// (dimensionless, in (φ_0, 1)). Default [`FREE_PHI`] = 0.2. Why: the pressure criterion
    /// alone would let a stage whose overlaps stay transient run on towards a jammed network
    /// in the cubic cell; no shape studied here jams below φ ≈ 0.5, so a packing freed at
    /// φ ≤ 0.2 forms its contact network in the variable cell (docs/methods.md).
    pub free_phi: f64,
}

/// Default upper bound on φ of the fixed-shape precompression stage ([`JamSpec::free_phi`]).
pub const FREE_PHI: f64 = 0.2;

/// Why the fixed-shape stage of a variable-cell jam ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FreeReason {
    /// p_int reached `precompress · p_ext`.
    Pressure,
    /// φ reached `free_phi` first.
    Phi,
    /// The stage's minimization stopped for another reason (iteration cap, line search).
    Other,
}

impl FreeReason {
    /// Lower-case name (for reports).
    pub fn as_str(&self) -> &'static str {
        match self {
            FreeReason::Pressure => "pressure",
            FreeReason::Phi => "phi",
            FreeReason::Other => "other",
        }
    }
}

/// The state at which a variable-cell jam frees the cell's shape (the end of its fixed-shape
/// stage).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellFreed {
    /// Iterations of the fixed-shape stage.
    pub iteration: usize,
    /// Packing fraction φ (dimensionless).
    pub phi: f64,
    /// Contact number Z = 2 N_c / N (rattlers included).
    pub z: f64,
    /// p_int / p_ext (dimensionless).
    pub p_int_over_p_ext: f64,
    /// Which bound ended the stage.
    pub reason: FreeReason,
}

impl Default for JamSpec {
    fn default() -> Self {
        JamSpec {
            shape: ShapeKind::Tetrahedron,
            n: 100,
            seed: 1,
            p_ext: 1e-4,
            mode: CellMode::Variable,
            phi0: 1e-3,
            precompress: 0.1,
            free_phi: FREE_PHI,
        }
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
    if spec.n > packing::MAX_GRAINS {
        return Err(SimError::InvalidInput(format!("N = {} exceeds the largest supported N = {}", spec.n, packing::MAX_GRAINS)));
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
    let mut s: Vec<Vector3<f64>> = Vec::with_capacity(spec.n);
    let mut q = Vec::with_capacity(spec.n);
    // Fractional exclusion diameter: two bounding spheres, relative to the cell edge.
    let excl = 2.0 * shape.circumradius() / l;
    if excl >= 0.25 {
        return Err(SimError::InvalidInput(format!("N = {} is too small for a dilute cell at φ_0 = {}", spec.n, spec.phi0)));
    }
    let max_draws = 1000 * spec.n;
    let mut draws = 0usize;
    for _ in 0..spec.n {
        let si = loop {
            draws += 1;
            if draws > max_draws {
                return Err(SimError::InvalidInput(format!("φ_0 = {} too dense for random sequential addition", spec.phi0)));
            }
            let c = Vector3::new(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
            let clear = s.iter().all(|o| {
                let d = (c - o).map(|v| v - v.round());
                d.norm_squared() >= excl * excl
            });
            if clear {
                break c;
            }
        };
        s.push(si);
        let (u1, u2, u3) = (uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
        q.push(random_rotation(u1, u2, u3));
    }
    let mut p = Packing::new(shape, cell, s, q)?;
    p.meta.seed = spec.seed;
    p.meta.p_ext = spec.p_ext;
    p.meta.cell_mode = spec.mode;
    Ok(p)
}

/// The outcome of [`jam`]: the final relaxation and, when the variable cell was precompressed,
/// the report of that fixed-shape stage.
#[derive(Clone, Debug)]
pub struct Jammed {
    /// The final relaxation (the jammed packing, its report and summary).
    pub relaxed: Relaxed,
    /// The fixed-shape precompression stage's report, if there was one.
    pub precompression: Option<crate::minimize::Report>,
    /// The state where the cell's shape was freed, if there was a fixed-shape stage.
    pub freed: Option<CellFreed>,
}

/// Jam `spec` (module doc); `opts.enthalpy.mode` is overridden by `spec.mode`.
pub fn jam(spec: &JamSpec, opts: &RelaxOptions, mut monitor: Option<Monitor<'_>>) -> Result<Jammed, SimError> {
    if !(0.0..1.0).contains(&spec.precompress) {
        return Err(SimError::InvalidInput(format!("precompress = {} must be in [0, 1)", spec.precompress)));
    }
    if !(spec.free_phi > spec.phi0 && spec.free_phi < 1.0) {
        return Err(SimError::InvalidInput(format!("free_phi = {} must be in (phi0 = {}, 1)", spec.free_phi, spec.phi0)));
    }
    let mut p = initial_state(spec)?;
    let stress = ExternalStress::hydrostatic(spec.p_ext);
    let (mut precompression, mut freed) = (None, None);
    if spec.mode == CellMode::Variable && spec.precompress > 0.0 {
        let (r, reason) = precompress(p, spec, opts, super::reborrow(&mut monitor))?;
        freed = Some(CellFreed {
            iteration: r.report.iterations,
            phi: r.summary.phi,
            z: r.summary.z,
            p_int_over_p_ext: r.summary.p_int / spec.p_ext,
            reason,
        });
        p = r.packing;
        precompression = Some(r.report);
    }
    let mut o = opts.clone();
    o.enthalpy.mode = spec.mode;
    let relaxed = relax(p, stress, &o, monitor)?;
    Ok(Jammed { relaxed, precompression, freed })
}

/// The fixed-shape stage of a variable-cell jam: compress the cubic cell until
/// `p_int ≥ precompress · p_ext` or `φ ≥ free_phi`, whichever comes first.
fn precompress(p: Packing, spec: &JamSpec, opts: &RelaxOptions, mut monitor: Option<Monitor<'_>>) -> Result<(Relaxed, FreeReason), SimError> {
    let mut o = opts.clone();
    o.enthalpy.mode = CellMode::FixedShape;
    o.criterion.force = f64::INFINITY;
    o.criterion.torque = f64::INFINITY;
    o.criterion.pressure = 1.0 - spec.precompress;
    o.settle = None;
    let mut phi_hit = false;
    let mut bound = |pr: &Progress<'_>| {
        let go_on = monitor.as_mut().map_or(true, |m| m(pr));
        // φ is the enthalpy's first observable.
        if pr.observables.first().is_some_and(|phi| *phi >= spec.free_phi) {
            phi_hit = true;
            return false;
        }
        go_on
    };
    let r = relax(p, ExternalStress::hydrostatic(spec.p_ext), &o, Some(&mut bound))?;
    let reason = match r.report.status {
        Status::Converged => FreeReason::Pressure,
        Status::Interrupted if phi_hit => FreeReason::Phi,
        _ => FreeReason::Other,
    };
    Ok((r, reason))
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
        let ev = packing::evaluate(&a).unwrap();
        assert_eq!(ev.n_contacts, 0, "random sequential addition leaves no overlap");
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

    #[test]
    fn n_beyond_the_maximum_is_an_error_before_any_allocation() {
        // 1e11 grains would abort on allocation, u64::MAX overflow the capacity.
        for n in [packing::MAX_GRAINS + 1, 100_000_000_000, usize::MAX] {
            let spec = JamSpec { n, ..JamSpec::default() };
            match initial_state(&spec) {
                Err(SimError::InvalidInput(m)) => assert!(m.contains("exceeds the largest supported N = 1000000"), "{m}"),
                other => panic!("N = {n}: {other:?}"),
            }
            let e = jam(&spec, &RelaxOptions::default(), None).unwrap_err();
            assert!(matches!(e, SimError::InvalidInput(_)), "{e}");
        }
    }

    #[test]
    fn the_cell_is_freed_by_pressure_well_below_the_phi_bound() {
        // 50 tetrahedra, the default protocol: the fixed-shape stage ends on p_int ≥ 0.1 p_ext
        // at a dilute φ with few contacts, and the record says so.
        let spec = JamSpec { n: 50, ..JamSpec::default() };
        let opts = RelaxOptions { criterion: crate::minimize::Criterion { max_iterations: 3000, ..Default::default() }, ..RelaxOptions::default() };
        let j = jam(&spec, &opts, None).unwrap();
        let f = j.freed.expect("a variable cell is precompressed");
        assert_eq!(f.reason, FreeReason::Pressure, "{f:?}");
        assert!(f.p_int_over_p_ext >= 0.1 && f.phi < FREE_PHI && f.z < 4.0, "{f:?}");
        assert_eq!(f.iteration, j.precompression.as_ref().unwrap().iterations);
    }

    #[test]
    fn the_phi_bound_frees_the_cell_when_the_pressure_bound_would_not() {
        // precompress = 0.999 asks for p_int ≥ 0.999 p_ext in the cubic cell, i.e. a jammed
        // network; the φ bound ends the stage first, at φ just past free_phi.
        let spec = JamSpec { n: 50, precompress: 0.999, free_phi: 0.15, ..JamSpec::default() };
        let opts = RelaxOptions { criterion: crate::minimize::Criterion { max_iterations: 3000, ..Default::default() }, ..RelaxOptions::default() };
        let j = jam(&spec, &opts, None).unwrap();
        let f = j.freed.unwrap();
        assert_eq!(f.reason, FreeReason::Phi, "{f:?}");
        assert!(f.phi >= 0.15 && f.phi < 0.3 && f.p_int_over_p_ext < 0.999, "{f:?}");
        let fixed = jam(&JamSpec { mode: CellMode::FixedShape, ..spec.clone() }, &opts, None).unwrap();
        assert!(fixed.freed.is_none() && fixed.precompression.is_none());
        let bad = JamSpec { free_phi: 1e-4, ..spec };
        assert!(matches!(jam(&bad, &opts, None), Err(SimError::InvalidInput(_))));
    }
}
