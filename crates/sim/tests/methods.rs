//! Where the methods fail (docs/methods.md), pinned on cheap cases: 20 tetrahedra in a
//! variable cell, jammed at p = 1e-3 from φ_0 = 0.001 and relaxed to 1e-4 from the common
//! L-BFGS packing (`sim::compare`). docs/methods.md has the measured table at N = 100 and 400;
//! these tests pin the qualitative findings with margins, not the counts.
//!
//! Measured on seeds 1, 2, 3 with the Gauss–Newton block preconditioner (iterations; caps
//! 5000; counts move as the engine changes, the margins below should not):
//! - jam at 1e-3: lbfgs 459 / 752 / 626, lbfgs-nopre 4667 / 4586 / 1919 (3.1–10x), FIRE
//!   capped / capped / 3989, CG 1602 / 1056 / 650 with 2.2–2.3 evaluations per iteration
//!   (lbfgs 1.05–1.09);
//! - 1e-3 -> 1e-4 from the common start: lbfgs 1191 / 669 / 674, lbfgs-nopre and FIRE capped at
//!   5000 on every seed, CG 3350 / 3170 / 2949 (2.4 evaluations per iteration).

use geom::ShapeKind;
use packing::CellMode;
use sim::compare::{compare, Caps, CompareSpec, MethodId, Row, Scenario};
use sim::minimize::Status;

fn spec(methods: &[MethodId], pressures: &[f64], cap: usize) -> CompareSpec {
    CompareSpec {
        shape: ShapeKind::Tetrahedron,
        n: 20,
        seed: 1,
        mode: CellMode::Variable,
        pressures: pressures.to_vec(),
        methods: methods.to_vec(),
        jam: true,
        chain: false,
        common: false,
        caps: Caps { jam_iterations: cap, jam_evaluations: 2 * cap, relax_iterations: cap, relax_evaluations: 2 * cap },
        ..CompareSpec::default()
    }
}

fn find<'a>(rows: &'a [Row], method: &str, scenario: Scenario, p: f64) -> &'a Row {
    rows.iter().find(|r| r.method == method && r.scenario == scenario && r.p_ext == p).unwrap_or_else(|| panic!("no {method} {scenario:?} row at {p}"))
}

#[test]
fn unpreconditioned_lbfgs_needs_at_least_one_and_a_half_times_the_iterations_to_jam() {
    // Summed over three seeds: one jam's count scatters by up to 4x under rounding-only changes
    // (seed 1's preconditioned jam takes 459 iterations with sequential dot products and 2049
    // with the blocked ones), the sum much less.
    let (mut pre_sum, mut nopre_sum) = (0, 0);
    for seed in [1, 2, 3] {
        let mut s = spec(&[MethodId::LbfgsNoPre], &[1e-3], 8000);
        s.seed = seed;
        let rows = compare(&s, |_| {}).unwrap();
        assert_eq!(rows.len(), 2, "the reference jam and one other");
        let pre = find(&rows, "lbfgs", Scenario::Jam, 1e-3);
        let nopre = find(&rows, "lbfgs-nopre", Scenario::Jam, 1e-3);
        assert!(pre.converged && nopre.converged, "seed {seed}: {pre:?}\n{nopre:?}");
        // Both reach the same jammed state class: φ well above random loose packing.
        assert!(pre.phi > 0.7 && nopre.phi > 0.7, "seed {seed}: {} {}", pre.phi, nopre.phi);
        eprintln!("seed {seed}: pre {} nopre {}", pre.iterations, nopre.iterations);
        pre_sum += pre.iterations;
        nopre_sum += nopre.iterations;
    }
    // Measured 3.1-10x per seed with the 12:20 engine and 1.99x on seed 1 after the evaluation
    // reordering of 13:00; the pinned margin is 1.5x on the sum.
    assert!(2 * nopre_sum >= 3 * pre_sum, "nopre {nopre_sum} vs pre {pre_sum}");
}

#[test]
fn fire_and_unpreconditioned_lbfgs_hit_the_cap_where_lbfgs_relaxes_to_lower_pressure() {
    let cap = 3000;
    let mut s = spec(&[MethodId::LbfgsNoPre, MethodId::Fire], &[1e-3, 1e-4], cap);
    s.jam = false;
    s.common = true;
    let rows = compare(&s, |_| {}).unwrap();
    let reference = find(&rows, "lbfgs", Scenario::Chain, 1e-4);
    // Measured 669-1191 iterations on three seeds: well inside the cap.
    assert!(reference.converged && reference.iterations < cap, "{reference:?}");
    for m in ["lbfgs-nopre", "fire"] {
        let r = find(&rows, m, Scenario::Common, 1e-4);
        assert_eq!(r.p_start, Some(1e-3));
        assert_eq!(r.start_converged, Some(true));
        // Measured: still unconverged at 5000 iterations on every seed.
        assert_eq!(r.status, Status::IterationCap, "{r:?}");
        assert!(!r.converged && r.iterations == cap && r.max_iterations == cap);
        // Capped, not lost: the volume is nearly right, the residual forces are not.
        assert!((r.p_ratio - 1.0).abs() < 0.05, "{m}: p_int/p_ext = {}", r.p_ratio);
        assert!(r.residuals.force.unwrap() > s.tol, "{m}: {:?}", r.residuals);
    }
}

#[test]
fn cg_spends_more_evaluations_per_iteration_than_lbfgs() {
    let rows = compare(&spec(&[MethodId::Cg], &[1e-3], 6000), |_| {}).unwrap();
    let lb = find(&rows, "lbfgs", Scenario::Jam, 1e-3);
    let cg = find(&rows, "cg", Scenario::Jam, 1e-3);
    assert!(lb.converged && cg.converged, "{lb:?}\n{cg:?}");
    let per = |r: &Row| r.evaluations as f64 / r.iterations as f64;
    // Measured: CG 2.2-2.3 (near-exact line searches, c2 = 0.1), L-BFGS 1.05-1.09 (the unit
    // step is accepted almost always).
    assert!(per(cg) > 1.6, "CG {} evaluations per iteration", per(cg));
    assert!(per(lb) < 1.3, "L-BFGS {} evaluations per iteration", per(lb));
    assert!(per(cg) > 1.4 * per(lb));
}

#[test]
fn rows_follow_the_scenarios_and_are_reproducible() {
    // Spheres, N = 10: cheap; the caps are small on purpose so some rows are capped.
    let s = CompareSpec {
        shape: ShapeKind::Sphere,
        n: 10,
        seed: 2,
        pressures: vec![1e-3, 1e-4, 1e-5],
        caps: Caps { jam_iterations: 400, jam_evaluations: 800, relax_iterations: 150, relax_evaluations: 300 },
        ..CompareSpec::default()
    };
    let mut seen = 0;
    let rows = compare(&s, |_| seen += 1).unwrap();
    assert_eq!(seen, rows.len());
    // lbfgs: jam + 2 chain; each of the 3 others: jam + 2 chain + 2 common.
    assert_eq!(rows.len(), 3 + 3 * 5);
    assert!(!rows.iter().any(|r| r.method == "lbfgs" && r.scenario == Scenario::Common), "lbfgs common rows equal its chain rows");
    for r in &rows {
        assert!(r.error.is_none(), "{r:?}");
        assert_eq!(r.converged, r.status == Status::Converged);
        assert!(r.evaluations >= r.iterations);
        match r.scenario {
            Scenario::Jam => {
                assert_eq!((r.p_ext, r.p_start, r.max_iterations), (1e-3, None, 400));
                assert!(r.precompression.is_some(), "the variable cell precompresses");
            }
            Scenario::Chain | Scenario::Common => {
                assert_eq!(r.max_iterations, 150);
                assert!(r.iterations <= 150);
                let p_start = r.p_start.unwrap();
                let k = s.pressures.iter().position(|p| *p == r.p_ext).unwrap();
                assert_eq!(p_start, s.pressures[k - 1], "start is the previous rung");
                // The start of a common row is the reference row at the previous pressure.
                let from_method = if r.scenario == Scenario::Common { "lbfgs" } else { r.method };
                let from = rows
                    .iter()
                    .find(|q| q.method == from_method && q.p_ext == p_start && q.scenario != Scenario::Common)
                    .expect("start row");
                assert_eq!(r.start_converged, Some(from.converged));
            }
        }
        assert!(r.shape_drift.is_finite() && r.anisotropy >= 1.0);
    }
    // Same inputs, same rows (timings aside).
    let again = compare(&s, |_| {}).unwrap();
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!((a.method, a.scenario, a.status, a.iterations, a.evaluations), (b.method, b.scenario, b.status, b.iterations, b.evaluations));
        assert_eq!(a.enthalpy.to_bits(), b.enthalpy.to_bits());
    }
}

#[test]
fn without_the_cell_block_unpreconditioned_lbfgs_converges() {
    // The same relaxation 1e-3 -> 1e-4 in the fixed-shape cell (volume only): lbfgs-nopre
    // converges (measured 1424 / 2706 / 1492 iterations on seeds 1-3, 1.7-2.5x lbfgs), while in
    // the variable cell it is capped at 5000 on every seed (the test above): what the
    // preconditioner buys most is the scaling of the cell's metric variables against the
    // grains'.
    let mut s = spec(&[MethodId::LbfgsNoPre], &[1e-3, 1e-4], 5000);
    s.mode = CellMode::FixedShape;
    s.jam = false;
    s.common = true;
    let rows = compare(&s, |_| {}).unwrap();
    let reference = find(&rows, "lbfgs", Scenario::Chain, 1e-4);
    let nopre = find(&rows, "lbfgs-nopre", Scenario::Common, 1e-4);
    assert!(reference.converged, "{reference:?}");
    assert!(nopre.converged, "{nopre:?}");
    assert!(nopre.iterations > reference.iterations, "preconditioning still helps: {} vs {}", nopre.iterations, reference.iterations);
    assert!(nopre.residuals.stress.is_none() && nopre.shape_drift < 1e-12, "the cubic shape is kept");
}
