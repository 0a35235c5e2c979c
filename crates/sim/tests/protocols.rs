//! The protocols on small systems: jam (both cell modes, the issue's convergence definition),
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
