//! The enthalpy's gradient against central finite differences (Richardson-combined), on random
//! overlapping configurations: every shape, both cell modes, cubic and sheared cells (thin
//! enough for own-image contacts), hydrostatic and deviatoric external stress, and finite
//! rotation vectors (so the left Jacobian matters). Plus the re-basing hook.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use geom::ShapeKind;
use packing::{CellMode, Packing};
use sim::minimize::Objective;
use sim::{Enthalpy, EnthalpyConfig, ExternalStress};

fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(Quaternion::new(b * (tau * u3).cos(), a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin()))
}

fn random_packing(kind: ShapeKind, n: usize, lattice: Matrix3<f64>, seed: u64) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let shape = geom::Shape::new(kind).unwrap();
    let cell = cell::Cell::from_lattice_vectors(lattice).unwrap();
    let s = (0..n).map(|_| Vector3::new(rng.random(), rng.random(), rng.random())).collect();
    let q = (0..n).map(|_| random_rotation(&mut rng)).collect();
    Packing::new(shape, cell, s, q).unwrap()
}

fn sheared(l: f64, tilt: f64) -> Matrix3<f64> {
    Matrix3::new(l, tilt * l, 0.1 * l, 0.0, l, 0.5 * tilt * l, 0.0, 0.0, 0.9 * l)
}

/// Central difference along coordinate k with step h, Richardson-combined with step h/2
/// (truncation ~h⁴; DESIGN §3 on nearly parallel faces).
fn fd(obj: &mut Enthalpy, x: &[f64], k: usize, h: f64) -> f64 {
    let mut g = vec![0.0; x.len()];
    let mut at = |t: f64| {
        let mut y = x.to_vec();
        y[k] += t;
        obj.eval(&y, &mut g)
    };
    let d1 = (at(h) - at(-h)) / (2.0 * h);
    let d2 = (at(0.5 * h) - at(-0.5 * h)) / h;
    (4.0 * d2 - d1) / 3.0
}

struct Case {
    kind: ShapeKind,
    mode: CellMode,
    lattice: Matrix3<f64>,
    tau: Matrix3<f64>,
    seed: u64,
}

fn check(case: &Case) {
    let n = 7;
    let p = random_packing(case.kind, n, case.lattice, case.seed);
    let l = p.cell.volume().cbrt();
    // Reference cell different from the current one, so Σ is not aligned with g.
    let h0 = Matrix3::new(1.1, 0.05, 0.0, 0.05, 0.95, 0.02, 0.0, 0.02, 1.0) * l;
    let stress = ExternalStress { p_ext: 3e-3, tau: case.tau, h0 };
    let cfg = EnthalpyConfig { mode: case.mode, ..EnthalpyConfig::default() };
    let mut obj = Enthalpy::new(p, stress, cfg).unwrap();
    let mut x = obj.initial_x();
    // Finite rotation vectors (up to ~0.9 rad) so the chart's Jacobian is exercised.
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 100);
    let n_s = 3 * n;
    let n_rot = if obj.has_rotations() { 3 * n } else { 0 };
    for v in &mut x[n_s..n_s + n_rot] {
        *v = rng.random_range(-0.5..0.5);
    }
    let mut g = vec![0.0; x.len()];
    let h_val = obj.eval(&x, &mut g);
    assert!(h_val.is_finite());
    let ev = obj.evaluation().unwrap();
    assert!(ev.n_contacts >= n, "{:?}: want a dense overlapping state, got {} contacts", case.kind, ev.n_contacts);
    let blocks: Vec<(&str, std::ops::Range<usize>, f64)> = vec![
        ("s", 0..n_s, 1e-5 / l),
        ("theta", n_s..n_s + n_rot, 1e-5),
        ("cell", n_s + n_rot..x.len(), 1e-5 * l * l),
    ];
    for (name, range, step) in blocks {
        if range.is_empty() {
            continue;
        }
        let scale = g[range.clone()].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in range {
            let num = fd(&mut obj, &x, k, step);
            // Richardson error ~h⁴ |H⁽⁵⁾| plus rounding ~ε |H| / h: both far below 1e-7 of the
            // block's largest component for these overlaps (thickness >> step).
            let tol = 1e-7 * scale + 1e-12;
            assert!(
                (num - g[k]).abs() <= tol,
                "{:?} {:?} {name}[{k}]: analytic {:.12e} vs FD {:.12e} (block scale {scale:.3e})",
                case.kind,
                case.mode,
                g[k],
                num
            );
        }
    }
}

fn tau() -> Matrix3<f64> {
    // Symmetric, traceless, with every component present.
    Matrix3::new(2e-4, 3e-4, -1e-4, 3e-4, -5e-4, 2e-4, -1e-4, 2e-4, 3e-4)
}

#[test]
fn gradient_matches_finite_differences_variable_cell() {
    let kinds = [ShapeKind::Tetrahedron, ShapeKind::Cube, ShapeKind::Octahedral { s: 0.5 }, ShapeKind::Sphere];
    for (i, kind) in kinds.into_iter().enumerate() {
        // Sheared, thin (own images within reach), deviatoric stress.
        check(&Case { kind, mode: CellMode::Variable, lattice: sheared(2.0, 0.4), tau: tau(), seed: 10 + i as u64 });
        // Cubic, hydrostatic.
        check(&Case { kind, mode: CellMode::Variable, lattice: Matrix3::identity() * 2.1, tau: Matrix3::zeros(), seed: 20 + i as u64 });
    }
}

#[test]
fn gradient_matches_finite_differences_fixed_shape() {
    for (i, kind) in [ShapeKind::Tetrahedron, ShapeKind::Octahedral { s: 0.25 }, ShapeKind::Sphere].into_iter().enumerate() {
        check(&Case { kind, mode: CellMode::FixedShape, lattice: Matrix3::identity() * 2.1, tau: tau(), seed: 30 + i as u64 });
        check(&Case { kind, mode: CellMode::FixedShape, lattice: sheared(2.0, 0.3), tau: Matrix3::zeros(), seed: 40 + i as u64 });
    }
}

#[test]
fn rebase_preserves_state_value_and_gradient() {
    let p = random_packing(ShapeKind::Tetrahedron, 7, Matrix3::identity() * 2.1, 5);
    let cfg = EnthalpyConfig { rebase_angle: 0.3, ..EnthalpyConfig::default() };
    let mut obj = Enthalpy::new(p, ExternalStress::hydrostatic(1e-3), cfg).unwrap();
    let mut x = obj.initial_x();
    let n = 7;
    for k in 0..3 * n {
        x[3 * n + k] = 0.2 * ((k % 5) as f64 - 2.0); // some |θ| above 0.3, some below
    }
    let mut g = vec![0.0; x.len()];
    let h1 = obj.eval(&x, &mut g);
    let before = obj.packing_at(&x).unwrap();
    let mut t = vec![0.0; x.len()];
    t[3 * n] = 1.0; // a tangent along θ_0x
    let mut x2 = x.clone();
    let mut g2 = g.clone();
    assert!(obj.rebase(&mut x2, &mut g2, &mut [&mut t[..]]));
    let after = obj.packing_at(&x2).unwrap();
    for i in 0..n {
        assert!(before.q[i].angle_to(&after.q[i]) < 1e-12, "orientation {i} unchanged by re-basing");
    }
    let mut g3 = vec![0.0; x.len()];
    let h2 = obj.eval(&x2, &mut g3);
    assert!((h1 - h2).abs() <= 1e-14 * h1.abs());
    for k in 0..x.len() {
        assert!((g2[k] - g3[k]).abs() <= 1e-10 * (1.0 + g3[k].abs()), "gradient {k}: rebased {} vs fresh {}", g2[k], g3[k]);
    }
    assert!(obj.stats().grains_rebased > 0);
    // The tangent maps by J_l: still a rotation of the same lab-frame angle to first order.
    assert!((t[3 * n..3 * n + 3].iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() < 0.2);
}

#[test]
fn non_positive_metric_is_non_finite_with_a_reason() {
    let p = random_packing(ShapeKind::Cube, 4, Matrix3::identity() * 3.0, 1);
    let mut obj = Enthalpy::new(p, ExternalStress::hydrostatic(1e-4), EnthalpyConfig::default()).unwrap();
    let mut x = obj.initial_x();
    let oc = x.len() - 6;
    x[oc] = -1.0;
    let mut g = vec![0.0; x.len()];
    assert!(obj.eval(&x, &mut g).is_infinite());
    assert!(g.iter().all(|v| v.is_nan()));
    assert!(matches!(obj.last_error(), Some(sim::SimError::Cell(_))));
}

#[test]
fn effective_stress_is_nominal_at_the_reference_cell() {
    let p = random_packing(ShapeKind::Cube, 4, sheared(3.0, 0.2), 2);
    let h0 = *p.cell.h();
    let stress = ExternalStress { p_ext: 1e-4, tau: tau() * 0.1, h0 };
    let obj = Enthalpy::new(p.clone(), stress.clone(), EnthalpyConfig::default()).unwrap();
    let eff = obj.effective_stress(&p.cell);
    assert!((eff - stress.nominal()).amax() < 1e-18, "{eff} vs {}", stress.nominal());
}

#[test]
fn invalid_stress_is_rejected() {
    let p = random_packing(ShapeKind::Cube, 4, Matrix3::identity() * 3.0, 1);
    let bad = [
        ExternalStress::hydrostatic(0.0),
        ExternalStress::hydrostatic(f64::NAN),
        ExternalStress { p_ext: 1e-4, tau: Matrix3::identity() * 1e-5, h0: Matrix3::identity() },
        ExternalStress { p_ext: 1e-4, tau: Matrix3::new(0.0, 1e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), h0: Matrix3::identity() },
    ];
    for s in bad {
        assert!(matches!(Enthalpy::new(p.clone(), s, EnthalpyConfig::default()), Err(sim::SimError::InvalidInput(_))));
    }
}
