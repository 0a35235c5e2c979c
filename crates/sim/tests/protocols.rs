//! The protocols on small systems: jam (both cell modes, the convergence definition of docs/design.md §3.7),
//! determinism across thread counts, the ladder's φ_J on spheres (random close packing), shear
//! response, and what the minimizers do on the same jam.

use geom::ShapeKind;
use packing::CellMode;
use sim::minimize::{Criterion, Method, Status};
use sim::protocol::{jam, ladder, shear, JamSpec, RelaxOptions, Schedule};

fn opts(method: &str) -> RelaxOptions {
    RelaxOptions {
        method: Method::from_name(method).unwrap(),
        criterion: Criterion { max_iterations: 30_000, ..Criterion::default() },
        ..RelaxOptions::default()
    }
}

#[test]
fn jam_spheres_variable_cell_meets_the_issue_criterion() {
    let spec = JamSpec { shape: ShapeKind::Sphere, n: 64, seed: 4, ..JamSpec::default() };
    let j = jam(&spec, &opts("lbfgs"), None).unwrap();
    let r = &j.relaxed;
    assert_eq!(r.report.status, Status::Converged, "{:?}", r.report);
    assert_eq!(j.precompression.as_ref().unwrap().status, Status::Converged);
    let s = &r.summary;
    // The issue: p_int/p_ext within 1e-3 of 1; every deviatoric component below 1e-3 p_ext.
    assert!((s.p_int / s.p_ext - 1.0).abs() < 1e-3);
    let dev = s.stress_sym - nalgebra::Matrix3::from_diagonal_element(s.p_int);
    assert!(dev.amax() < 1e-3 * s.p_ext, "deviatoric stress {dev}");
    assert!(r.report.residuals.force.unwrap() <= 1e-3);
    // Jammed: above random close packing at this pressure (⟨δ⟩ ≈ 0.02 adds ~0.09), below a
    // compressed FCC crystal (0.74 + overlaps; small variable cells may crystallise), and at
    // least isostatic (Z >= 6, rattlers included in N).
    assert!(s.phi > 0.64 && s.phi < 0.86, "φ = {}", s.phi);
    assert!(s.z > 5.5, "Z = {}", s.z);
    // The cell shrank by ~8.6x in length and stayed a reasonable shape (precompression).
    let ev = r.packing.cell.metric_eigenvalues();
    assert!(ev[2] / ev[0] < 10.0, "metric eigenvalues {ev:?}");
    assert_eq!(r.packing.meta.cell_mode, CellMode::Variable);
    assert_eq!(r.packing.meta.p_ext, 1e-4);
    assert!(r.stats.list_builds > 5, "the neighbour list followed the compression");
}

#[test]
fn jam_tetrahedra_both_cell_modes_converge() {
    for mode in [CellMode::FixedShape, CellMode::Variable] {
        let spec = JamSpec { shape: ShapeKind::Tetrahedron, n: 12, seed: 7, mode, ..JamSpec::default() };
        let j = jam(&spec, &opts("lbfgs"), None).unwrap();
        let r = &j.relaxed;
        assert_eq!(r.report.status, Status::Converged, "{mode:?}: {:?}", r.report);
        assert!(r.report.residuals.torque.unwrap() <= 1e-3);
        assert!((r.summary.p_int / r.summary.p_ext - 1.0).abs() < 1e-3);
        if mode == CellMode::FixedShape {
            let g = r.packing.cell.metric();
            assert!((g - nalgebra::Matrix3::from_diagonal_element(g[(0, 0)])).amax() <= 1e-12 * g[(0, 0)], "cubic cell kept");
            assert!(r.report.residuals.stress.is_none());
        } else {
            assert!(r.report.residuals.stress.unwrap() <= 1e-3);
        }
    }
}

#[test]
fn jam_is_bit_identical_with_one_and_two_threads() {
    let spec = JamSpec { shape: ShapeKind::Tetrahedron, n: 14, seed: 3, ..JamSpec::default() };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| jam(&spec, &opts("lbfgs"), None).unwrap())
    };
    let (a, b) = (run(1), run(2));
    let (ra, rb) = (&a.relaxed, &b.relaxed);
    assert_eq!(ra.report.iterations, rb.report.iterations);
    assert_eq!(ra.report.evaluations, rb.report.evaluations);
    assert_eq!(ra.report.value.to_bits(), rb.report.value.to_bits());
    assert_eq!(ra.packing.s, rb.packing.s);
    assert_eq!(ra.packing.q, rb.packing.q);
    assert_eq!(ra.packing.cell.metric(), rb.packing.cell.metric());
    assert_eq!(packing::xyz::to_xyz(&ra.packing).unwrap(), packing::xyz::to_xyz(&rb.packing).unwrap());
}

#[test]
fn ladder_on_spheres_extrapolates_to_random_close_packing() {
    let spec = JamSpec { shape: ShapeKind::Sphere, n: 100, seed: 3, ..JamSpec::default() };
    let o = opts("lbfgs");
    let j = jam(&spec, &o, None).unwrap();
    let mut o2 = o.clone();
    o2.enthalpy.mode = CellMode::Variable;
    let pressures = [1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7];
    let mut seen = 0;
    let l = ladder(j.relaxed.packing, &pressures, 4, &o2, None, |_| seen += 1).unwrap();
    assert_eq!(seen, pressures.len());
    assert!(l.steps.iter().all(|s| s.report.status == Status::Converged));
    // Lower pressure: lower density and shallower contacts.
    for w in l.steps.windows(2) {
        assert!(w[1].summary.phi < w[0].summary.phi && w[1].summary.mean_depth < w[0].summary.mean_depth);
    }
    let f = l.fit.expect("fit");
    assert_eq!(f.n_points, 4);
    // Frictionless monodisperse spheres jam near random close packing, φ ≈ 0.64 (finite-N
    // spread of about ±0.01 at N = 100).
    assert!((f.phi_j - 0.64).abs() < 0.02, "φ_J = {} ± {}", f.phi_j, f.phi_j_stderr);
    assert!(f.r2 > 0.99 && f.phi_j_stderr < 0.005, "{f:?}");
}

#[test]
fn small_oscillatory_shear_is_elastic_and_opposes_the_stress_sign() {
    let spec = JamSpec { shape: ShapeKind::Sphere, n: 64, seed: 5, ..JamSpec::default() };
    let o = opts("lbfgs");
    let j = jam(&spec, &o, None).unwrap();
    let p = j.relaxed.summary.p_int;
    let sched = Schedule::Oscillatory { amplitude: 2e-2 * p, steps_per_period: 8, cycles: 1 };
    let h = shear(j.relaxed.packing, &sched, &o, None, |_| {}).unwrap();
    assert_eq!(h.steps.len(), 9);
    assert!(h.steps.iter().all(|s| s.report.status == Status::Converged));
    let exy = |t: usize| h.steps[t].strain[(0, 1)];
    // Compression-positive stress: a positive Δτ_xy is resisted by a negative shear strain
    // (the enthalpy term +Δτ g_xy); a small cycle returns near its start.
    assert!(exy(2) < 0.0 && exy(6) > 0.0, "ε_xy at quarter periods: {} {}", exy(2), exy(6));
    assert!((exy(2) + exy(6)).abs() < 0.3 * exy(2).abs(), "nearly symmetric response");
    assert!(exy(8).abs() < 0.2 * exy(2).abs(), "elastic: strain returns ({} vs {})", exy(8), exy(2));
    // The internal shear stress follows the applied one.
    let s2 = h.steps[2].summary.stress_sym[(0, 1)] - h.sigma0[(0, 1)];
    assert!((s2 - 2e-2 * p).abs() < 2e-3 * p, "σ_xy - σ⁰_xy = {s2:e} vs Δτ = {:e}", 2e-2 * p);
}

/// Shear of polyhedra (torques matter) applies exactly the scheduled stress, component by
/// component: the shear protocol's contract (its module doc) is σ_ext(t) = σ⁰ + Δτ(t)(e_x e_yᵀ +
/// e_y e_xᵀ), every other component held, and each step is relaxed until
/// |sym σ_int − σ_eff|_ij ≤ tol p (tol = the criterion's stress tolerance, p = tr σ⁰/3), where
/// σ_eff = p I + (V_0/V) F τ(t) Fᵀ, F = h~ h_0⁻¹, is what the enthalpy balances (enthalpy module
/// doc). So every component of sym σ(t) − σ⁰ − Δτ(t)(e_x e_yᵀ + e_y e_xᵀ) is bounded by tol p plus
/// |σ_eff − σ_ext(t)|, the finite-strain departure, computed here from each step's strain
/// (g = h_0ᵀ (2ε + I) h_0, h_0 symmetric) independently of the code's Σ; and each step meets
/// the torque tolerance.
#[test]
fn oscillatory_shear_of_tetrahedra_applies_the_scheduled_stress_in_every_component() {
    let spec = JamSpec { shape: ShapeKind::Tetrahedron, n: 12, seed: 7, ..JamSpec::default() };
    let o = opts("lbfgs");
    let j = jam(&spec, &o, None).unwrap();
    assert_eq!(j.relaxed.report.status, Status::Converged);
    let amp = 2e-2 * j.relaxed.summary.p_int;
    let sched = Schedule::Oscillatory { amplitude: amp, steps_per_period: 4, cycles: 1 };
    let h = shear(j.relaxed.packing, &sched, &o, None, |_| {}).unwrap();
    assert_eq!(h.steps.len(), 5);
    let p = h.sigma0.trace() / 3.0;
    let tau0 = h.sigma0 - nalgebra::Matrix3::from_diagonal_element(p);
    let mut e_xy = nalgebra::Matrix3::zeros();
    e_xy[(0, 1)] = 1.0;
    e_xy[(1, 0)] = 1.0;
    let h0 = h.h0;
    assert!((h0 - h0.transpose()).amax() == 0.0, "h_0 is the symmetric h~ of the jammed cell");
    let (tol, tol_t) = (o.criterion.stress, o.criterion.torque);
    let mut largest_departure = 0.0f64;
    for step in &h.steps {
        assert_eq!(step.report.status, Status::Converged, "t = {}: {:?}", step.t, step.report);
        assert!(step.report.residuals.torque.unwrap() <= tol_t);
        let g = h0.transpose() * (step.strain * 2.0 + nalgebra::Matrix3::identity()) * h0;
        let c = cell::Cell::from_metric(g).unwrap();
        assert!((c.volume() / step.summary.volume - 1.0).abs() < 1e-12, "the strain reproduces the cell");
        let f = c.h() * h0.try_inverse().unwrap();
        let nominal = h.sigma0 + e_xy * step.dtau;
        let eff = nalgebra::Matrix3::from_diagonal_element(p) + f * (tau0 + e_xy * step.dtau) * f.transpose() * (h0.determinant() / c.volume());
        let departure = (eff - nominal).amax();
        largest_departure = largest_departure.max(departure);
        let balance = (step.summary.stress_sym - eff).amax();
        assert!(balance <= tol * p * (1.0 + 1e-9), "t = {}: |sym σ − σ_eff| = {balance:e} > {:e}", step.t, tol * p);
        let d = step.summary.stress_sym - nominal;
        assert!(d.amax() <= tol * p * (1.0 + 1e-9) + departure, "t = {}: sym σ − σ⁰ − Δτ E = {d:e} (departure {departure:e})", step.t);
    }
    // The loads were real (Δτ = ±amp at t = 1, 3). The departure is O(|ε| Δτ): measured 5.2e-8
    // at t = 1 (2.6 % of Δτ, half of tol p) with |ε|_max = 1.7e-2 — this small packing is soft
    // and yields (ε_xy does not return at t = 2), so the strains are not the 1e-3 the enthalpy
    // module doc has in mind and the departure is not negligible against tol p.
    assert!((h.steps[1].dtau - amp).abs() < 1e-12 * amp && (h.steps[3].dtau + amp).abs() < 1e-12 * amp);
    let eps_max = h.steps.iter().map(|step| step.strain.amax()).fold(0.0, f64::max);
    assert!(largest_departure <= 3.0 * eps_max * (amp + tau0.amax()), "finite-strain departure {largest_departure:e}, |ε| {eps_max:e}");
}

#[test]
fn where_methods_differ_on_a_variable_cell_jam() {
    // Measured (N = 100 spheres, seed 3): L-BFGS 848 iterations, unpreconditioned 2597, FIRE
    // 2328, CG 906 (2083 evaluations). On N = 60 (seed 3) FIRE does not converge in 30 000
    // steps: its inertial cell dynamics drift the cell's shape (g's eigenvalues spread 19x)
    // and it stalls with force residual ~0.9, while L-BFGS converges in ~300 iterations.
    // Pinned: the quasi-Newton methods converge, dropping the preconditioner costs >= 1.5x
    // the iterations, and FIRE needs > 10x L-BFGS's iterations or stalls. All measured with
    // L-BFGS memory 10, pinned here: with the default 120 the unpreconditioned L-BFGS learns
    // much of the scaling itself from its longer history (385 against 550 iterations, 1.43x).
    let spec = JamSpec { shape: ShapeKind::Sphere, n: 60, seed: 3, ..JamSpec::default() };
    let mut it = std::collections::BTreeMap::new();
    for m in ["lbfgs", "lbfgs-nopre", "fire", "cg"] {
        let mut o = opts(m);
        if let Method::Lbfgs(l) = &mut o.method {
            l.memory = 10;
        }
        let j = jam(&spec, &o, None).unwrap();
        if m != "fire" {
            assert_eq!(j.relaxed.report.status, Status::Converged, "{m}");
        }
        it.insert(m, (j.relaxed.report.iterations, j.relaxed.report.status));
    }
    assert!(it["lbfgs-nopre"].0 as f64 >= 1.5 * it["lbfgs"].0 as f64, "{it:?}");
    assert!(it["fire"].1 != Status::Converged || it["fire"].0 > 10 * it["lbfgs"].0, "{it:?}");
}

/// Relax with every residual at `tol` (force, torque, pressure, stress) and a generous cap.
fn tight(mode: CellMode, tol: f64) -> RelaxOptions {
    let mut o = opts("lbfgs");
    o.criterion = Criterion { force: tol, torque: tol, pressure: tol, stress: tol, ..o.criterion };
    o.enthalpy.mode = mode;
    o
}

/// Newton's method on a scalar function with its derivative, from `x`.
fn newton(mut x: f64, f: impl Fn(f64) -> (f64, f64)) -> f64 {
    for _ in 0..50 {
        let (v, d) = f(x);
        let step = v / d;
        x -= step;
        if step.abs() <= 1e-15 * x.abs() {
            break;
        }
    }
    x
}

/// A known answer: a simple-cubic crystal of 3×3×3 aligned unit cubes in a fixed-shape (cubic)
/// cell at p_ext = 1e-3, started off its equilibrium spacing, relaxes to the analytic one.
///
/// Lattice spacing a = 1 − δ (0 < δ < 1/2): a cube overlaps its 6 face neighbours (offset a e_x
/// etc.) in a 1 × 1 × δ slab, its 12 edge neighbours (a e_x + a e_y, ...) in 1 × δ × δ and its 8
/// corner neighbours in δ × δ × δ; neighbours at 2a > 1 do not overlap, nor do own images (3a).
/// Per grain that is 3 + 6 + 4 = 13 contacts (each shared by two grains), so with
/// E = ¼ V² (Y = V_p = 1) and V = N a³:
///
///   H/N = ¼ (3 δ² + 6 δ⁴ + 4 δ⁶) + p a³,   dH/da = 0  ⇔  1.5 δ + 6 δ³ + 6 δ⁵ = 3 p (1 − δ)²,
///
/// solved here by Newton (δ ≈ 2p: 1.992e-3; the edge and corner terms shift δ by 1.6e-5
/// relative, more than the tolerances below). Force on a from its +x face neighbour is
/// −½ V ∂V/∂r_a = −½ δ e_x with branch −a e_x, an edge one's −½ δ² (δ, δ, 0) with branch
/// −a (1, 1, 0), a corner one's −½ δ³ δ² (1, 1, 1): summed, σ_int = p_int I with
/// p_int = (½ δ + 2 δ³ + 2 δ⁵)/a², which is p_ext exactly at the root above (the same
/// equation), and τ_max = 0. Contact depth V/|∂V/∂r_a|: δ (face), δ/√2 (edge), δ/√3 (corner),
/// so ⟨δ⟩ = (3 δ + 6 δ/√2 + 4 δ/√3)/13 and Z = 2 · 13 = 26 (every overlapping image pair is a
/// contact; only 6 of them face-face). φ = 1/a³.
///
/// The kernel's forces and torques vanish there by symmetry, yet the crystal is not a minimum:
/// sliding a face pair shrinks its overlap area at first order (|shift|). So the test also pins
/// that the minimizer, given zero forces and torques, keeps the symmetric state (positions and
/// orientations unchanged), which the analytic answer assumes.
#[test]
fn simple_cubic_crystal_of_cubes_relaxes_to_the_analytic_spacing() {
    let p_ext = 1e-3;
    let delta = newton(2.0 * p_ext, |d| {
        (1.5 * d + 6.0 * d.powi(3) + 6.0 * d.powi(5) - 3.0 * p_ext * (1.0 - d).powi(2), 1.5 + 18.0 * d * d + 30.0 * d.powi(4) + 6.0 * p_ext * (1.0 - d))
    });
    let a = 1.0 - delta;
    assert!((delta / (2.0 * p_ext) - 1.0).abs() < 0.01, "δ = {delta}");
    let m = 3;
    let mut s = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                s.push(nalgebra::Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) / m as f64);
            }
        }
    }
    let n = s.len();
    let shape = geom::Shape::new(ShapeKind::Cube).unwrap();
    // Start 1.5x over-compressed: the cell must expand.
    let a0 = 1.0 - 1.5 * delta;
    let start = packing::Packing::new(shape, cell::Cell::cubic(m as f64 * a0), s.clone(), vec![nalgebra::UnitQuaternion::identity(); n]).unwrap();
    let r = sim::protocol::relax(start, sim::ExternalStress::hydrostatic(p_ext), &tight(CellMode::FixedShape, 1e-10), None).unwrap();
    assert_eq!(r.report.status, Status::Converged, "{:?}", r.report);
    let sm = &r.summary;
    let rel = |x: f64, want: f64| (x / want - 1.0).abs();
    assert!(rel(sm.volume, n as f64 * a.powi(3)) < 1e-9, "V = {} vs {}", sm.volume, n as f64 * a.powi(3));
    assert!(rel(sm.phi, 1.0 / a.powi(3)) < 1e-9, "φ = {} vs {}", sm.phi, 1.0 / a.powi(3));
    assert_eq!(sm.n_contacts, 13 * n);
    assert_eq!(sm.z, 26.0);
    let depth = (3.0 + 6.0 / 2f64.sqrt() + 4.0 / 3f64.sqrt()) * delta / 13.0;
    assert!(rel(sm.mean_depth, depth) < 1e-9, "⟨δ⟩ = {} vs {depth}", sm.mean_depth);
    let dev = sm.stress_sym - nalgebra::Matrix3::from_diagonal_element(p_ext);
    assert!(dev.amax() < 1e-8 * p_ext, "σ_int - p_ext I = {dev}");
    assert!(sm.tau_max < 1e-8 * p_ext && sm.stress_antisym_norm < 1e-8 * p_ext);
    // Per grain: 26 contacts, of which 6 face-face with V = δ; energy and cell as derived.
    let ev = packing::evaluate(&r.packing).unwrap();
    let mut per_grain = vec![(0usize, 0usize); n];
    for c in &ev.contacts {
        assert_ne!(c.i, c.j, "no own-image contact at 3a");
        let v = c.overlap.volume;
        let face = v > 0.5 * delta;
        if face {
            assert!(rel(v, delta) < 1e-9, "face overlap {v} vs δ = {delta}");
        }
        for g in [c.i, c.j] {
            per_grain[g].0 += 1;
            per_grain[g].1 += face as usize;
        }
    }
    assert!(per_grain.iter().all(|&z| z == (26, 6)), "{per_grain:?}");
    let u = 0.25 * (3.0 * delta.powi(2) + 6.0 * delta.powi(4) + 4.0 * delta.powi(6)) * n as f64;
    assert!(rel(sm.energy, u) < 1e-9, "U = {} vs {u}", sm.energy);
    let g = r.packing.cell.metric();
    assert!((g - nalgebra::Matrix3::from_diagonal_element(g[(0, 0)])).amax() <= 1e-12 * g[(0, 0)], "cell stays cubic");
    for (i, (si, qi)) in r.packing.s.iter().zip(&r.packing.q).enumerate() {
        assert!((si - s[i]).amax() < 1e-12 && qi.angle() < 1e-12, "grain {i} left its lattice site: {si:?} {}", qi.angle());
    }
}

/// A known answer with the sphere lens: an FCC crystal of 32 unit-volume spheres (2×2×2
/// conventional cells) in a variable cell at p_ext = 1e-3 relaxes to the analytic spacing.
///
/// Radius R = (3/4π)^(1/3), nearest-neighbour distance d < 2R (12 neighbours, 6 contacts per
/// grain; next neighbours at √2 d > 2R), volume per grain d³/√2. The lens volume is
/// V(d) = π (4R + d)(2R − d)² / 12 with V'(d) = −A(d), A = π (4R² − d²)/4 the area of the
/// contact disc. With E = ¼ V²: H/N = (6/4) V² + p d³/√2, and dH/dd = 0 ⇔
/// V(d) A(d) = p d²/√2, solved here by Newton. Stress: a contact contributes
/// F ⊗ (r_a − r_b) = ½ V A d n n, and Σ n n over the 6 contact directions per grain is 2 I, so
/// σ_int = √2 V A / d² I = p_ext I at the root (the same equation): τ_max = 0. Depth V/|∂V/∂r_a|
/// = V/A, Z = 12, φ = √2/d³. Variable cell: the cubic crystal balances all six g_ij.
#[test]
fn fcc_crystal_of_spheres_relaxes_to_the_analytic_spacing() {
    let p_ext = 1e-3;
    let pi = std::f64::consts::PI;
    let rad = (3.0 / (4.0 * pi)).cbrt();
    let lens = |d: f64| pi * (4.0 * rad + d) * (2.0 * rad - d).powi(2) / 12.0;
    let disc = |d: f64| pi * (4.0 * rad * rad - d * d) / 4.0;
    let sq2 = 2f64.sqrt();
    let d = newton(2.0 * rad * (1.0 - 1e-3), |d| {
        (lens(d) * disc(d) - p_ext * d * d / sq2, -disc(d).powi(2) - lens(d) * pi * d / 2.0 - 2.0 * p_ext * d / sq2)
    });
    // V A ≈ π² R² h³ / 2 for the gap h = 2R − d, so h ≈ (√2 p d² / π² R²)^(1/3) ≈ 0.083.
    assert!((2.0 * rad - d - 0.083).abs() < 0.003, "d = {d}");
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let mut s = Vec::new();
    for i in 0..2 {
        for j in 0..2 {
            for k in 0..2 {
                for b in basis {
                    s.push(nalgebra::Vector3::new(i as f64 + b[0] + 0.25, j as f64 + b[1] + 0.25, k as f64 + b[2] + 0.25) / 2.0);
                }
            }
        }
    }
    let n = s.len();
    // Start with the overlap 0.6x its equilibrium value: the cell must shrink.
    let d0 = 2.0 * rad - 0.6 * (2.0 * rad - d);
    let shape = geom::Shape::new(ShapeKind::Sphere).unwrap();
    let start = packing::Packing::new(shape, cell::Cell::cubic(2.0 * sq2 * d0), s.clone(), vec![nalgebra::UnitQuaternion::identity(); n]).unwrap();
    let r = sim::protocol::relax(start, sim::ExternalStress::hydrostatic(p_ext), &tight(CellMode::Variable, 1e-10), None).unwrap();
    assert_eq!(r.report.status, Status::Converged, "{:?}", r.report);
    let sm = &r.summary;
    let rel = |x: f64, want: f64| (x / want - 1.0).abs();
    assert!(rel(sm.phi, sq2 / d.powi(3)) < 1e-9, "φ = {} vs {}", sm.phi, sq2 / d.powi(3));
    assert_eq!(sm.n_contacts, 6 * n);
    assert_eq!(sm.z, 12.0);
    assert!(rel(sm.mean_depth, lens(d) / disc(d)) < 1e-8, "⟨δ⟩ = {} vs {}", sm.mean_depth, lens(d) / disc(d));
    assert!(rel(sm.energy, 1.5 * lens(d).powi(2) * n as f64) < 1e-8);
    let dev = sm.stress_sym - nalgebra::Matrix3::from_diagonal_element(p_ext);
    assert!(dev.amax() < 1e-9 * p_ext, "σ_int - p_ext I = {dev}");
    assert!(sm.tau_max < 1e-9 * p_ext);
    let ev = packing::evaluate(&r.packing).unwrap();
    for c in &ev.contacts {
        assert!(rel(c.branch.norm(), d) < 1e-9 && rel(c.overlap.volume, lens(d)) < 1e-8, "contact at {} with V {}", c.branch.norm(), c.overlap.volume);
    }
    // The cell stayed cubic: g = c I.
    let g = r.packing.cell.metric();
    assert!((g - nalgebra::Matrix3::from_diagonal_element(g[(0, 0)])).amax() <= 1e-9 * g[(0, 0)], "g = {g}");
}
