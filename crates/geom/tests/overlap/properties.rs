//! Symmetries, invariances and a Monte Carlo check of the volume on random pairs.

use geom::{overlap, Pose};
use nalgebra::{Matrix3, UnitQuaternion};
use rand::RngExt;

use crate::common::*;

/// Pairs per shape pair in the property tests.
const PAIRS: usize = 200;

#[test]
fn swapping_the_grains_swaps_the_results() {
    let mut r = rng(0x5A);
    for (name, a, b) in all_pairs() {
        for _ in 0..PAIRS {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            let w = overlap(&b, &pb, &a, &pa).unwrap().expect("V_ba > 0 when V_ab > 0");
            // The two evaluations round differently (one in A's frame, one in B's): V to ~ε,
            // the gradients to ~ε times their conditioning; 1e-9 leaves room for both.
            assert!((o.volume - w.volume).abs() <= 1e-12 * o.volume + 1e-15, "{name}: {} vs {}", o.volume, w.volume);
            let tol = 1e-9 * o.dv_dr_a.norm() + 1e-13;
            assert!((o.dv_dr_a + w.dv_dr_a).norm() <= tol, "{name}: S_ab {:?} vs S_ba {:?}", o.dv_dr_a, w.dv_dr_a);
            assert!((o.dv_dtheta_a - w.dv_dtheta_b).norm() <= tol, "{name}: dV/dθ_A");
            assert!((o.dv_dtheta_b - w.dv_dtheta_a).norm() <= tol, "{name}: dV/dθ_B");
            assert_eq!(o.faces_a, w.faces_b, "{name}");
            assert_eq!(o.faces_b, w.faces_a, "{name}");
            // F_A = -F_B within one evaluation, and the force on B from the swapped call.
            let (y, vp) = (1.0, 1.0);
            assert_eq!(o.force_on_a(y, vp), -o.force_on_b(y, vp));
            assert!((o.force_on_b(y, vp) - w.force_on_a(y, vp)).norm() <= tol * o.volume);
            assert!((o.torque_on_b(y, vp) - w.torque_on_a(y, vp)).norm() <= tol * o.volume);
        }
    }
}

#[test]
fn energy_force_and_torque_follow_from_the_volume() {
    let mut r = rng(0xE7);
    let (a, b) = (cube(), tetra());
    for _ in 0..PAIRS {
        let (_, _, o) = random_overlapping(&mut r, &a, &b);
        let (y, vp) = (2.5, 0.8);
        assert_eq!(o.energy(y, vp), 0.25 * y * o.volume * o.volume / vp);
        assert!((o.force_on_a(y, vp) + 0.5 * y * o.volume / vp * o.dv_dr_a).norm() <= 1e-15);
        assert!((o.torque_on_a(y, vp) + 0.5 * y * o.volume / vp * o.dv_dtheta_a).norm() <= 1e-15);
        assert!((o.torque_on_b(y, vp) + 0.5 * y * o.volume / vp * o.dv_dtheta_b).norm() <= 1e-15);
        assert!((o.depth() - o.volume / o.dv_dr_a.norm()).abs() <= 1e-15 * o.depth());
    }
}

/// τ_A + τ_B + r_A × F_A + r_B × F_B = 0: the contact forces carry no net torque about any
/// point. In volume terms dV/dθ_A + dV/dθ_B + (r_A - r_B) × S = ∮ x × n dA = 0, which holds only
/// if the pieces close up into ∂I (one piece per coincident face, consistent splits).
#[test]
fn no_net_torque_about_a_common_point() {
    let mut r = rng(0x70);
    for (name, a, b) in all_pairs() {
        for _ in 0..PAIRS {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            let (fa, fb) = (o.force_on_a(1.0, 1.0), o.force_on_b(1.0, 1.0));
            let net = o.torque_on_a(1.0, 1.0) + o.torque_on_b(1.0, 1.0) + pa.r.cross(&fa) + pb.r.cross(&fb);
            // Lever arms up to |r| ~ 9: rounding ~ ε |r| |F|.
            let scale = (pa.r.norm() + 1.0) * fa.norm() + 1e-300;
            assert!(net.norm() <= 1e-12 * scale, "{name}: net torque {:?} (|F| {:e})", net, fa.norm());
        }
    }
}

fn rigidly_moved(p: &Pose, q: &UnitQuaternion<f64>, shift: &V3) -> Pose {
    Pose::new(q * p.r + shift, q * p.q)
}

#[test]
fn unchanged_by_a_common_rigid_motion() {
    let mut r = rng(0x71);
    for (name, a, b) in all_pairs() {
        for _ in 0..PAIRS {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            let q = random_rotation(&mut r);
            let shift = V3::new(r.random_range(-50.0..50.0), r.random_range(-50.0..50.0), r.random_range(-50.0..50.0));
            let w = overlap(&a, &rigidly_moved(&pa, &q, &shift), &b, &rigidly_moved(&pb, &q, &shift)).unwrap().unwrap();
            // Positions up to ~60: the moved poses are exact to ~60 ε; V to that over the depth.
            assert!((o.volume - w.volume).abs() <= 1e-11 * o.volume + 1e-14, "{name}: V {} vs {}", o.volume, w.volume);
            let tol = 1e-8 * o.dv_dr_a.norm() + 1e-12;
            assert!((q * o.dv_dr_a - w.dv_dr_a).norm() <= tol, "{name}: S");
            assert!((q * o.dv_dtheta_a - w.dv_dtheta_a).norm() <= tol, "{name}: dV/dθ_A");
            assert!((q * o.dv_dtheta_b - w.dv_dtheta_b).norm() <= tol, "{name}: dV/dθ_B");
        }
    }
}

/// Translating both grains by a lattice vector h n (h a sheared cell, n integer) changes
/// nothing: the periodic image of a pair is the same pair.
#[test]
fn unchanged_by_a_lattice_shift() {
    let mut r = rng(0x72);
    let h = Matrix3::new(7.3, 4.1, -2.2, 0.0, 6.8, 3.9, 0.0, 0.0, 7.7);
    for (name, a, b) in all_pairs() {
        for _ in 0..PAIRS {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            let n = V3::new(r.random_range(-3..=3) as f64, r.random_range(-3..=3) as f64, r.random_range(-3..=3) as f64);
            let l = h * n;
            let w = overlap(&a, &Pose::new(pa.r + l, pa.q), &b, &Pose::new(pb.r + l, pb.q)).unwrap().unwrap();
            assert!((o.volume - w.volume).abs() <= 1e-11 * o.volume + 1e-14, "{name}: V {} vs {}", o.volume, w.volume);
            let tol = 1e-8 * o.dv_dr_a.norm() + 1e-12;
            assert!((o.dv_dr_a - w.dv_dr_a).norm() <= tol, "{name}: S");
            assert!((o.dv_dtheta_a - w.dv_dtheta_a).norm() <= tol, "{name}: dV/dθ_A");
            assert!((o.dv_dtheta_b - w.dv_dtheta_b).norm() <= tol, "{name}: dV/dθ_B");
        }
    }
}

#[test]
fn volume_is_between_zero_and_the_smaller_grain() {
    let mut r = rng(0x73);
    for (name, a, b) in all_pairs() {
        for _ in 0..PAIRS {
            let (pa, pb) = random_pair(&mut r, &a, &b);
            if let Some(o) = overlap(&a, &pa, &b, &pb).unwrap() {
                assert!(o.volume > 0.0 && o.volume <= 1.0 + 1e-12, "{name}: V {}", o.volume);
            }
        }
        // A grain with itself at the same pose: I = A, V = 1.
        let p = Pose::new(V3::new(0.3, -0.2, 0.1), random_rotation(&mut r));
        let o = overlap(&a, &p, &a, &p).unwrap().unwrap();
        assert!((o.volume - 1.0).abs() <= 1e-13, "{name}: self-overlap {}", o.volume);
    }
}

/// Is the lab point x inside the grain at pose p?
fn inside(s: &geom::Shape, p: &Pose, x: &V3) -> bool {
    poly(s).contains(&p.q.inverse_transform_vector(&(x - p.r)))
}

/// Monte Carlo: points uniform in the intersection of the grains' bounding boxes; the hit
/// fraction times the box volume estimates V with standard error σ = box · sqrt(p(1-p)/N).
#[test]
fn monte_carlo_volume_agrees_within_four_sigma() {
    let mut r = rng(0x3C);
    const N: usize = 40_000;
    for (name, a, b) in all_pairs() {
        for _ in 0..6 {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            let (ra, rb) = (a.circumradius(), b.circumradius());
            let lo = (pa.r - V3::repeat(ra)).sup(&(pb.r - V3::repeat(rb)));
            let hi = (pa.r + V3::repeat(ra)).inf(&(pb.r + V3::repeat(rb)));
            let ext = hi - lo;
            let box_v = ext.x * ext.y * ext.z;
            let mut hits = 0usize;
            for _ in 0..N {
                let x = lo + V3::new(r.random::<f64>() * ext.x, r.random::<f64>() * ext.y, r.random::<f64>() * ext.z);
                if inside(&a, &pa, &x) && inside(&b, &pb, &x) {
                    hits += 1;
                }
            }
            let p = hits as f64 / N as f64;
            let est = box_v * p;
            let sigma = box_v * (p * (1.0 - p) / N as f64).sqrt().max(1.0 / N as f64);
            assert!((est - o.volume).abs() <= 4.0 * sigma, "{name}: MC {est} ± {sigma} vs {}", o.volume);
        }
    }
}
