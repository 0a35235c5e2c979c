//! Integration tests of the pair search and the neighbour list against brute force.

use cell::{
    brute_force, pairs_brute_force, pairs_within, pairs_within_with, Cell, ImagePair, NeighborList,
    PairCutoff, PairSearchConfig,
};
use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random triclinic lattice vectors: edge lengths with aspect ratios up to 10 (thin cells),
/// tilts up to 60 degrees from the perpendicular, sometimes a unimodular change of basis on
/// top (tilts beyond 70 degrees, same lattice).
fn random_lattice(rng: &mut ChaCha8Rng, scale: f64) -> Matrix3<f64> {
    let lens: [f64; 3] = std::array::from_fn(|_| scale * rng.random_range(0.3..1.0));
    let mut lens = lens;
    if rng.random_range(0.0..1.0) < 0.3 {
        lens[rng.random_range(0..3usize)] *= 0.1; // thin slab
    }
    let tmax = 60f64.to_radians().tan();
    let t: [f64; 3] = std::array::from_fn(|_| rng.random_range(-tmax..tmax));
    let mut h = Matrix3::new(
        lens[0],
        t[0] * lens[1],
        t[1] * lens[2],
        0.0,
        lens[1],
        t[2] * lens[2],
        0.0,
        0.0,
        lens[2],
    );
    if rng.random_range(0.0..1.0) < 0.25 {
        let u = Matrix3::new(
            1.0,
            rng.random_range(-3..=3) as f64,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        h *= u;
    }
    h
}

fn random_frac(rng: &mut ChaCha8Rng, n: usize, spread: f64) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| Vector3::from_fn(|_, _| rng.random_range(-spread..spread)))
        .collect()
}

/// Brute-force cost estimate: N^2 / 2 pairs times the image box per pair.
fn brute_cost(cell: &Cell, n: usize, c: f64) -> f64 {
    let w = cell.perpendicular_widths();
    (n * n) as f64 / 2.0 * (0..3).map(|k| 2.0 * c / w[k] + 3.0).product::<f64>()
}

#[test]
fn cell_list_equals_brute_force_on_random_cells() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut cases = 0;
    let mut larger_than_cell = 0;
    let mut total_pairs = 0usize;
    let mut self_image_pairs = 0usize;
    while cases < 240 {
        let n = (rng.random_range(0.0f64..1.0).powi(2) * 300.0)
            .ceil()
            .max(1.0) as usize;
        let scale = rng.random_range(1.0..6.0);
        let cell = Cell::from_lattice_vectors(random_lattice(&mut rng, scale)).unwrap();
        let spacing = (cell.volume() / n as f64).cbrt();
        let wmin = cell.perpendicular_widths().min();
        let c = if rng.random_range(0.0..1.0) < 0.3 {
            wmin * rng.random_range(1.0..2.5) // cutoff larger than the cell width
        } else {
            spacing * rng.random_range(0.3..2.0)
        };
        if brute_cost(&cell, n, c) > 4e6 {
            continue; // keep the reference affordable
        }
        let frac = random_frac(&mut rng, n, 3.0);
        let bf = pairs_brute_force(&cell, &frac, c);
        let cl = pairs_within(&cell, &frac, c);
        assert_eq!(
            cl,
            bf,
            "case {cases}: n {n}, c {c}, widths {:?}",
            cell.perpendicular_widths()
        );
        // every reported pair really is within the cutoff
        for p in &bf {
            assert!(p.separation(&cell, &frac).norm() < c);
        }
        if c > wmin {
            larger_than_cell += 1;
        }
        total_pairs += bf.len();
        self_image_pairs += bf.iter().filter(|p| p.i == p.j).count();
        cases += 1;
    }
    // the sample really exercised the hard cases
    assert!(larger_than_cell >= 40, "{larger_than_cell}");
    assert!(self_image_pairs > 100, "{self_image_pairs}");
    assert!(total_pairs > 10_000, "{total_pairs}");
}

#[test]
fn per_pair_radii_cutoffs_equal_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for case in 0..40 {
        let n = rng.random_range(1..120usize);
        let cell = Cell::from_lattice_vectors(random_lattice(&mut rng, 4.0)).unwrap();
        let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.1..1.0)).collect();
        let extra = rng.random_range(0.0..0.3);
        let frac = random_frac(&mut rng, n, 2.0);
        let rule = PairCutoff::Radii {
            radii: radii.clone(),
            extra,
        };
        let (cl, _) = pairs_within_with(&cell, &frac, &rule, &PairSearchConfig::default()).unwrap();
        let bf = brute_force(&cell, &frac, &rule);
        assert_eq!(cl, bf, "case {case}");
        for p in &bf {
            let c = radii[p.i as usize] + radii[p.j as usize] + extra;
            assert!(p.separation(&cell, &frac).norm() < c);
        }
    }
}

/// Sorted separations per (i, j): independent of the basis chosen for the lattice.
fn distance_signature(
    cell: &Cell,
    frac: &[Vector3<f64>],
    pairs: &[ImagePair],
) -> Vec<(u32, u32, f64)> {
    let mut v: Vec<(u32, u32, f64)> = pairs
        .iter()
        .map(|p| (p.i, p.j, p.separation(cell, frac).norm()))
        .collect();
    v.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
    v
}

#[test]
fn same_lattice_in_a_sheared_basis_gives_the_same_pairs() {
    // Independent check of the brute force too: h' = h U (U unimodular, up to 80° tilt)
    // describes the same lattice; with s' = U^-1 s the set of separations must not change.
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    for case in 0..30 {
        let h = random_lattice(&mut rng, 3.0);
        let k = rng.random_range(2..=6) as f64
            * if rng.random_range(0.0..1.0) < 0.5 {
                1.0
            } else {
                -1.0
            };
        let u = Matrix3::new(1.0, k, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0);
        let u_inv = u.try_inverse().unwrap();
        let a = Cell::from_lattice_vectors(h).unwrap();
        let b = Cell::from_lattice_vectors(h * u).unwrap();
        let n = rng.random_range(1..40usize);
        let frac_a = random_frac(&mut rng, n, 1.0);
        let frac_b: Vec<Vector3<f64>> = frac_a.iter().map(|s| u_inv * s).collect();
        let c = a.perpendicular_widths().min() * rng.random_range(0.5..1.5);
        let pa = pairs_within(&a, &frac_a, c);
        let pb = pairs_within(&b, &frac_b, c);
        assert_eq!(pb, pairs_brute_force(&b, &frac_b, c));
        let (sa, sb) = (
            distance_signature(&a, &frac_a, &pa),
            distance_signature(&b, &frac_b, &pb),
        );
        assert_eq!(sa.len(), sb.len(), "case {case}");
        for (x, y) in sa.iter().zip(&sb) {
            assert_eq!((x.0, x.1), (y.0, y.1));
            assert!((x.2 - y.2).abs() < 1e-10, "case {case}: {x:?} {y:?}");
        }
    }
}

#[test]
fn cell_list_work_is_linear_in_n() {
    // candidates examined per grain stay bounded as N grows (dense and dilute)
    let per_grain = |n: usize, phi: f64| {
        let w = cell::bench_support::random_workload(n, phi, 0.7, 2.5, 7);
        let (_, stats) = cell::bench_support::run_pair_search(&w);
        assert!(stats.bins.iter().product::<usize>() as f64 <= 4.0 * n as f64);
        stats.candidates as f64 / n as f64
    };
    let dense_small = per_grain(400, 0.6);
    let dense_large = per_grain(12800, 0.6);
    assert!(
        dense_large < 1.6 * dense_small,
        "{dense_small} -> {dense_large}"
    );
    let dilute_small = per_grain(400, 0.001);
    let dilute_large = per_grain(12800, 0.001);
    assert!(
        dilute_large < 1.6 * dilute_small.max(1.0),
        "{dilute_small} -> {dilute_large}"
    );
}

mod neighbor_list {
    use super::*;

    fn in_range(nl: &NeighborList, cell: &Cell, frac: &[Vector3<f64>]) -> Vec<ImagePair> {
        nl.pairs_in_range(cell, frac).map(|(p, _)| p).collect()
    }

    /// Parameters of a random walk of grains in a deforming cell.
    struct Walk {
        seed: u64,
        n: usize,
        cutoff: f64,
        skin: f64,
        /// initial packing fraction for grains of unit volume
        phi0: f64,
        steps: usize,
        /// largest Cartesian move per grain component and step
        step_len: f64,
        /// largest entry of the random part of the per-step deformation (shear, rotation)
        cell_rate: f64,
        /// isotropic length factor per step
        contraction: f64,
    }

    /// After every step the list must give exactly brute force. Returns (builds, steps
    /// served without rebuild, final packing fraction).
    fn walk(p: Walk) -> (u64, usize, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let mut h = random_lattice(&mut rng, 1.0);
        h *= (p.n as f64 / p.phi0 / h.determinant()).cbrt();
        let mut cell = Cell::from_lattice_vectors(h).unwrap();
        let mut frac = random_frac(&mut rng, p.n, 1.0);
        let mut nl = NeighborList::build(&cell, &frac, p.cutoff, p.skin).unwrap();
        let mut kept = 0;
        for step in 0..p.steps {
            for s in frac.iter_mut() {
                let dr = Vector3::from_fn(|_, _| rng.random_range(-p.step_len..p.step_len));
                *s += cell.to_fractional(&dr);
            }
            let a = Matrix3::from_fn(|_, _| rng.random_range(-p.cell_rate..p.cell_rate));
            h = (Matrix3::identity() * p.contraction + a) * h;
            cell = Cell::from_lattice_vectors(h).unwrap();
            if !nl.update(&cell, &frac).unwrap() {
                kept += 1;
            }
            assert_eq!(
                in_range(&nl, &cell, &frac),
                pairs_brute_force(&cell, &frac, p.cutoff),
                "step {step}"
            );
        }
        (nl.builds(), kept, p.n as f64 / cell.volume())
    }

    #[test]
    fn never_misses_a_pair_during_a_jam_like_compression() {
        // phi 0.001 -> ~0.6 (the cell shrinks ~8.4x in length) with random shears and
        // rotations of up to 0.3% per step; cutoff 2.5 = 2 x circumradius of a unit tetrahedron
        let steps = 400;
        let contraction = (0.6f64 / 0.001).powf(-1.0 / 3.0 / steps as f64);
        let (builds, kept, phi) = walk(Walk {
            seed: 30,
            n: 64,
            cutoff: 2.5,
            skin: 0.5,
            phi0: 0.001,
            steps,
            step_len: 0.02,
            cell_rate: 0.003,
            contraction,
        });
        assert!(phi > 0.3, "final phi {phi}");
        assert!(
            kept > steps / 2,
            "list reused in only {kept} steps ({builds} builds): test exercises little"
        );
        assert!(builds > 5, "{builds}");
    }

    #[test]
    fn never_misses_a_pair_under_larger_moves_and_expansion() {
        let (builds, kept, _) = walk(Walk {
            seed: 31,
            n: 120,
            cutoff: 1.0,
            skin: 0.3,
            phi0: 0.2,
            steps: 200,
            step_len: 0.04,
            cell_rate: 0.01,
            contraction: 1.003,
        });
        assert!(kept > 50 && builds > 10, "kept {kept}, builds {builds}");
    }

    #[test]
    fn tiny_moves_rebuild_rarely() {
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        let cell = Cell::from_lattice_vectors(random_lattice(&mut rng, 6.0)).unwrap();
        let mut frac = random_frac(&mut rng, 200, 1.0);
        let mut nl = NeighborList::build(&cell, &frac, 1.0, 0.3).unwrap();
        for _ in 0..500 {
            for s in frac.iter_mut() {
                let dr = Vector3::from_fn(|_, _| rng.random_range(-1e-4..1e-4));
                *s += cell.to_fractional(&dr);
            }
            nl.update(&cell, &frac).unwrap();
        }
        // worst case drift 500 * 1.7e-4 * 2 = 0.17 < skin 0.3: no rebuild at all
        assert_eq!(nl.builds(), 1);
        assert_eq!(
            in_range(&nl, &cell, &frac),
            pairs_brute_force(&cell, &frac, 1.0)
        );
    }

    #[test]
    fn approaching_pair_forces_rebuild_before_it_is_missed() {
        // two grains just outside cutoff + skin, approaching along x; without rebuild they
        // must never come within the cutoff unnoticed
        let (c, skin) = (1.0, 0.2);
        let cell = Cell::cubic(10.0);
        let mut frac = vec![
            Vector3::new(0.1, 0.5, 0.5),
            Vector3::new(0.1 + (c + skin + 1e-9) / 10.0, 0.5, 0.5),
        ];
        let nl = NeighborList::build(&cell, &frac, c, skin).unwrap();
        assert!(nl.pairs().is_empty());
        let mut flagged = false;
        for _ in 0..200 {
            frac[1].x -= 0.001 / 10.0;
            let d = (frac[1].x - frac[0].x) * 10.0;
            if nl.needs_rebuild(&cell, &frac) {
                flagged = true;
                assert!(d < c + skin, "flagged too early at d = {d}");
                break;
            }
            assert!(d >= c, "missed pair at d = {d}");
        }
        assert!(flagged);
    }

    #[test]
    fn isotropic_contraction_threshold_is_the_proved_one() {
        // pure contraction h = f h_ref: the criterion allows exactly (1 - f)(c + skin) <= skin
        let (c, skin) = (1.0, 0.25);
        let frac = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.5, 0.0, 0.0)];
        let nl = NeighborList::build(&Cell::cubic(2.6), &frac, c, skin).unwrap();
        assert!(nl.pairs().is_empty()); // distance 1.3 > c + skin
        let f_crit = c / (c + skin); // 0.8: distance 1.3 f_crit = 1.04 >= c, still safe
        assert!(!nl.needs_rebuild(&Cell::cubic(2.6 * (f_crit + 1e-6)), &frac));
        assert!(nl.needs_rebuild(&Cell::cubic(2.6 * (f_crit - 1e-6)), &frac));
        // expansion never forces a rebuild by itself
        assert!(!nl.needs_rebuild(&Cell::cubic(2.6 * 3.0), &frac));
    }

    #[test]
    fn wrapping_or_changing_grains_forces_rebuild() {
        let cell = Cell::cubic(3.0);
        let mut frac = vec![Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.5, 0.5, 0.5)];
        let nl = NeighborList::build(&cell, &frac, 1.0, 0.2).unwrap();
        assert!(!nl.needs_rebuild(&cell, &frac));
        frac[0].x += 1.0;
        assert!(nl.needs_rebuild(&cell, &frac));
        assert!(nl.needs_rebuild(&cell, &frac[..1]));
        assert!(NeighborList::build(&cell, &frac, 1.0, -0.1).is_err());
    }

    #[test]
    fn radii_list_never_misses_under_deformation() {
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        let n = 100;
        let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.3..0.7)).collect();
        let mut h = random_lattice(&mut rng, 5.0);
        let mut cell = Cell::from_lattice_vectors(h).unwrap();
        let mut frac = random_frac(&mut rng, n, 1.0);
        let mut nl = NeighborList::build_radii(&cell, &frac, &radii, 0.25).unwrap();
        for step in 0..150 {
            for s in frac.iter_mut() {
                let dr = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
                *s += cell.to_fractional(&dr);
            }
            let a = Matrix3::from_fn(|_, _| rng.random_range(-0.005..0.005));
            h = (Matrix3::identity() * 0.997 + a) * h;
            cell = Cell::from_lattice_vectors(h).unwrap();
            nl.update(&cell, &frac).unwrap();
            let got: Vec<ImagePair> = nl.pairs_in_range(&cell, &frac).map(|(p, _)| p).collect();
            assert_eq!(
                got,
                cell::pairs_brute_force_radii(&cell, &frac, &radii, 0.0),
                "step {step}"
            );
        }
        assert!(nl.builds() < 100);
    }
}
