//! The enthalpy's gradient against central finite differences (Richardson-combined), on random
//! overlapping configurations: every shape, both cell modes, cubic, sheared and thin cells (the
//! thin one with own-image contacts, asserted), hydrostatic and deviatoric external stress,
//! symmetric and triangular reference cells, and finite rotation vectors (so the left Jacobian
//! matters). Plus the re-basing hook and the effective external stress.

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
/// (truncation ~h⁴; docs/design.md §3.3 on nearly parallel faces).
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
    /// Reference cell h_0 in units of the cell's V^(1/3).
    h0: Matrix3<f64>,
    /// Whether the state must contain a contact of a grain with its own image (i == j).
    own_image: bool,
}

/// The symmetric reference cell of most cases (different from the current cell, so Σ is not
/// aligned with g).
fn h0_symmetric() -> Matrix3<f64> {
    Matrix3::new(1.1, 0.05, 0.0, 0.05, 0.95, 0.02, 0.0, 0.02, 1.0)
}

/// A non-symmetric (upper-triangular) reference cell: h_0⁻¹ τ h_0⁻ᵀ and h_0⁻ᵀ τ h_0⁻¹ differ.
fn h0_triangular() -> Matrix3<f64> {
    Matrix3::new(1.1, 0.2, -0.1, 0.0, 0.95, 0.15, 0.0, 0.0, 1.0)
}

/// A cell with one lattice vector (1.15, 0, 0) shorter than a sphere's diameter (1.24) and a
/// cube's edge-on extent (1 to 1.73): spheres always, and cubes in most orientations, overlap
/// their own image.
fn thin() -> Matrix3<f64> {
    Matrix3::new(1.15, 0.4, 0.2, 0.0, 2.3, 0.3, 0.0, 0.0, 2.2)
}

fn check(case: &Case) {
    let n = 7;
    let p = random_packing(case.kind, n, case.lattice, case.seed);
    let l = p.cell.volume().cbrt();
    let h0 = case.h0 * l;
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
    if case.own_image {
        assert!(ev.contacts.iter().any(|c| c.i == c.j), "{:?} {:?}: want a contact with an own image", case.kind, case.mode);
    }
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
        // Sheared, deviatoric stress. Its lattice vectors (1.8 to 2.2) are within a grain's
        // reach only for a tetrahedron along an edge (width 2.04), and these seeds have no
        // own-image contact: those are checked in the thin cell below.
        check(&Case { kind, mode: CellMode::Variable, lattice: sheared(2.0, 0.4), tau: tau(), seed: 10 + i as u64, h0: h0_symmetric(), own_image: false });
        // Cubic, hydrostatic.
        check(&Case { kind, mode: CellMode::Variable, lattice: Matrix3::identity() * 2.1, tau: Matrix3::zeros(), seed: 20 + i as u64, h0: h0_symmetric(), own_image: false });
    }
}

/// The gradient against finite differences where the thin-cell case above cannot reach: cubes
/// (2 × circumradius = 1.73) and spheres (diameter 1.24) touch their own image only across a
/// lattice vector shorter than that, here 1.15 ([`thin`]); the own-image contact is asserted
/// present. With a non-symmetric reference cell and τ_ext ≠ 0 in both modes, so the ½ tr(Σ g)
/// term's gradient is checked for a Σ = V_0 h_0⁻¹ τ h_0⁻ᵀ that is not a congruence by a
/// symmetric matrix. (Finite differences pin only that the gradient is the value's derivative;
/// which Σ the value uses is pinned by `effective_stress_follows_the_deformation_of_the_reference_cell`.)
#[test]
fn gradient_matches_finite_differences_with_own_images_and_a_triangular_reference_cell() {
    let kinds = [ShapeKind::Cube, ShapeKind::Sphere, ShapeKind::Tetrahedron, ShapeKind::Octahedral { s: 0.5 }];
    for (i, kind) in kinds.into_iter().enumerate() {
        for mode in [CellMode::Variable, CellMode::FixedShape] {
            check(&Case { kind, mode, lattice: thin(), tau: tau(), seed: 50 + i as u64, h0: h0_triangular(), own_image: true });
        }
    }
}

#[test]
fn gradient_matches_finite_differences_fixed_shape() {
    for (i, kind) in [ShapeKind::Tetrahedron, ShapeKind::Octahedral { s: 0.25 }, ShapeKind::Sphere].into_iter().enumerate() {
        check(&Case { kind, mode: CellMode::FixedShape, lattice: Matrix3::identity() * 2.1, tau: tau(), seed: 30 + i as u64, h0: h0_symmetric(), own_image: false });
        // This seed's tetrahedra have two own-image contacts (asserted).
        let own_image = kind == ShapeKind::Tetrahedron;
        check(&Case { kind, mode: CellMode::FixedShape, lattice: sheared(2.0, 0.3), tau: Matrix3::zeros(), seed: 40 + i as u64, h0: h0_symmetric(), own_image });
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
    // A tangent with every component present (θ_0 along x first, as a direction would be).
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut t: Vec<f64> = (0..x.len()).map(|_| rng.random_range(-1.0..1.0)).collect();
    t[3 * n..3 * n + 3].copy_from_slice(&[1.0, 0.0, 0.0]);
    let t_before = t.clone();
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
    // A tangent δθ at θ_i is the lab-frame rotation δω = J_l(θ_i) δθ, which is the new
    // variable's tangent at θ = 0 (J_l(0) = I): rebased grains map by J_l(θ_i) exactly, every
    // other component is unchanged. J_l here is this file's own closed form, itself checked
    // against the chart exp(θ) q_ref by central differences.
    let mut rebased = 0;
    for i in 0..n {
        let o = 3 * n + 3 * i;
        let theta = Vector3::new(x[o], x[o + 1], x[o + 2]);
        let (old, new) = (Vector3::from_column_slice(&t_before[o..o + 3]), Vector3::from_column_slice(&t[o..o + 3]));
        if theta.norm() > 0.3 {
            rebased += 1;
            let j = left_jacobian_closed_form(&theta);
            assert!((new - j * old).amax() <= 1e-12, "grain {i}: tangent {new:?} vs J_l(θ) t = {:?}", j * old);
            assert!(x2[o..o + 3].iter().all(|v| *v == 0.0), "grain {i}: θ re-based to 0");
            let q_ref = UnitQuaternion::from_euler_angles(0.2, 0.4, -0.7);
            let h = 1e-6;
            for k in 0..3 {
                let e = Vector3::ith(k, h);
                let q0 = UnitQuaternion::from_scaled_axis(theta) * q_ref;
                let qp = UnitQuaternion::from_scaled_axis(theta + e) * q_ref;
                let qm = UnitQuaternion::from_scaled_axis(theta - e) * q_ref;
                let col = ((qp * q0.inverse()).scaled_axis() - (qm * q0.inverse()).scaled_axis()) / (2.0 * h);
                assert!((col - j.column(k)).amax() < 1e-8, "closed-form J_l column {k}: {col:?} vs {:?}", j.column(k));
            }
        } else {
            assert_eq!(old, new, "grain {i} (|θ| = {}) not re-based", theta.norm());
        }
    }
    assert!(rebased > 0 && rebased < n);
    assert_eq!(obj.stats().grains_rebased, rebased as u64);
    assert_eq!(t[..3 * n], t_before[..3 * n], "translations unchanged");
    assert_eq!(t[6 * n..], t_before[6 * n..], "cell entries unchanged");
    assert!((Vector3::from_column_slice(&t[3 * n..3 * n + 3]) - Vector3::x()).amax() > 1e-3, "grain 0 was re-based and its tangent moved");
}

/// `J_l(θ) = I + (1 − cos t)/t² [θ]× + (t − sin t)/t³ [θ]×²`, t = |θ| (t well above 0 here).
fn left_jacobian_closed_form(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta.norm();
    let k = Matrix3::new(0.0, -theta.z, theta.y, theta.z, 0.0, -theta.x, -theta.y, theta.x, 0.0);
    Matrix3::identity() + k * ((1.0 - t.cos()) / (t * t)) + k * k * ((t - t.sin()) / (t * t * t))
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

/// σ_eff away from the reference cell. The enthalpy's module doc: at torque balance ∂H/∂g = 0
/// is σ_int = σ_eff = p_ext I + (V_0/V) F τ_ext Fᵀ with F = h~ h_0⁻¹. Expected values are
/// built here from F alone, not from the code's Σ:
/// (a) h_0 = L I and F symmetric positive definite (shear 0.05 and a stretch): the cell with
///     lattice vectors F h_0 has g = L² F², whose symmetric root is h~ = L F, so F is known
///     a priori and σ_eff = p I + F τ F / det F;
/// (b) h_0 upper-triangular (not symmetric), F a simple shear 0.05 with a small stretch: the
///     cell with lattice vectors F h_0 has h~ = R F h_0 (polar decomposition, R a rotation
///     recovered here from an independent square root of g), so σ_eff = p I + (V_0/V) R F τ Fᵀ Rᵀ.
/// In (b) the transposed lattice stress V_0 h_0⁻ᵀ τ h_0⁻¹ is checked to give a visibly different
/// answer, so the test tells the two apart.
#[test]
fn effective_stress_follows_the_deformation_of_the_reference_cell() {
    let (p_ext, tau) = (1e-3, tau());
    let scale = p_ext + tau.amax();
    let sym_shear = Matrix3::new(1.02, 0.05, 0.0, 0.05, 0.99, 0.0, 0.0, 0.0, 1.0);
    let simple_shear = Matrix3::new(1.0, 0.05, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) * Matrix3::from_diagonal(&Vector3::new(1.02, 0.99, 1.01));
    let pi = Matrix3::from_diagonal_element(p_ext);
    for (h0, f) in [(Matrix3::identity() * 2.5, sym_shear), (sheared(2.5, 0.3), simple_shear)] {
        let p = random_packing(ShapeKind::Cube, 4, h0, 3);
        let stress = ExternalStress { p_ext, tau, h0 };
        let obj = Enthalpy::new(p, stress, EnthalpyConfig::default()).unwrap();
        let hf = f * h0;
        let cell = cell::Cell::from_lattice_vectors(hf).unwrap();
        // Symmetric square root of g = (F h_0)ᵀ (F h_0), computed here.
        let eig = nalgebra::SymmetricEigen::new(hf.transpose() * hf);
        let root = eig.eigenvectors * Matrix3::from_diagonal(&eig.eigenvalues.map(f64::sqrt)) * eig.eigenvectors.transpose();
        let r = root * hf.try_inverse().unwrap();
        assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-13 && (r.determinant() - 1.0).abs() < 1e-13);
        let (v0, v) = (h0.determinant(), hf.determinant());
        let want = pi + r * f * tau * f.transpose() * r.transpose() * (v0 / v);
        if h0 == Matrix3::identity() * 2.5 {
            assert!((r - Matrix3::identity()).amax() < 1e-13, "symmetric F: no rotation");
            let direct = pi + f * tau * f / f.determinant();
            assert!((direct - want).amax() < 1e-15 * scale);
        }
        let eff = obj.effective_stress(&cell);
        assert!((eff - want).amax() < 1e-12 * scale, "σ_eff {eff} vs p I + (V0/V) F τ Fᵀ {want}");
        // The strain moved σ_eff away from the nominal stress by O(|ε| |τ|), far above the
        // tolerance, so the comparison above is not the h = h_0 one.
        assert!((eff - obj.stress().nominal()).amax() > 1e-3 * tau.amax());
        if h0 != Matrix3::identity() * 2.5 {
            let inv = h0.try_inverse().unwrap();
            let transposed = inv.transpose() * tau * inv * v0;
            let wrong = pi + cell.h() * transposed * cell.h() / cell.volume();
            assert!((wrong - want).amax() > 1e-2 * tau.amax(), "h_0⁻ᵀ τ h_0⁻¹ would be {wrong}");
        }
    }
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
