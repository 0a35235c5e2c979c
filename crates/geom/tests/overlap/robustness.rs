//! Robustness: nearly parallel and coincident faces, vertices on faces, tiny overlaps, pairs
//! just touching, and a fixed-seed sweep over 10^5 random poses (finite, bounded, continuous,
//! never NaN, never a panic).

use geom::{overlap, Body, Pose, Shape, ShapeKind};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::common::*;

const TILTS: [f64; 9] = [0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 0.017453292519943295];

/// A's top face and B's (a long box) bottom face face each other, depth δ = 0.1, B tilted by θ
/// about x. I = {x ∈ [-0.2, 0.5], y ∈ [-1/2, 1/2], z_b(y) <= z <= 1/2} with
/// z_b(y) = z_c - sec θ / 2 + tan θ (y - 0.2), z_c = 1 - δ, so with depth(y) = 1/2 - z_b(y):
/// V = 0.7 (δ + (sec θ - 1)/2 + 0.2 tan θ) and S = (V / 0.7, 0.7 (depth(½) - depth(-½)), 0.7)
/// = (V / 0.7, -0.7 tan θ, 0.7).
#[test]
fn facing_faces_tilted_from_1e_9_to_one_degree() {
    let a = cube();
    let b = cuboid(0.5, 1.5, 0.5);
    let delta = 0.1;
    for &th in &TILTS {
        let pb = Pose::new(V3::new(0.3, 0.2, 1.0 - delta), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), th));
        let pa = Pose::new(V3::zeros(), UnitQuaternion::identity());
        let o = overlap(&a, &pa, &b, &pb).unwrap().unwrap();
        let v = 0.7 * (delta + 0.5 * (1.0 / th.cos() - 1.0) + 0.2 * th.tan());
        let s = V3::new(v / 0.7, -0.7 * th.tan(), 0.7);
        assert!((o.volume - v).abs() <= 1e-14, "θ = {th:e}: V {} vs {v}", o.volume);
        assert!((o.dv_dr_a - s).norm() <= 1e-13, "θ = {th:e}: S {:?} vs {s:?}", o.dv_dr_a);
    }
}

/// B's top face nearly coincides with A's top face (same outward normal) and crosses it along
/// the line y = y0: I = A ∩ {z <= 1/2 + tan θ (y - y0)}, so V = 1 - tan θ (y0 + 1/2)² / 2 and
/// S = (0, tan θ (y0 + 1/2), -(y0 + 1/2)) for θ > 0 (the faces split consistently along one
/// line however small θ is); at θ = 0 the coincident-plane rule keeps A's whole top face,
/// S = 0 (the one-sided derivative for A moving inward).
#[test]
fn same_side_faces_crossing_at_tilts_from_1e_9_to_one_degree() {
    let a = cube();
    let b = cuboid(3.0, 3.0, 2.0);
    let y0 = 0.1;
    let mut r = rng(0xC0);
    for &th in &TILTS {
        for frame_k in 0..4 {
            // The same configuration in random frames: rounding then perturbs the planes.
            let (fq, fr) = if frame_k == 0 {
                (UnitQuaternion::identity(), V3::zeros())
            } else {
                (random_rotation(&mut r), V3::new(r.random_range(-9.0..9.0), r.random_range(-9.0..9.0), 0.3))
            };
            let qb = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), th);
            // B's top face passes through (0, y0, 1/2): centre = that point - 2 (its normal).
            let nb = qb * V3::z();
            let cb = V3::new(0.0, y0, 0.5) - 2.0 * nb;
            let pa = Pose::new(fr, fq);
            let pb = Pose::new(fq * cb + fr, fq * qb);
            let o = overlap(&a, &pa, &b, &pb).unwrap().unwrap();
            let w = overlap(&b, &pb, &a, &pa).unwrap().unwrap();
            let v = 1.0 - th.tan() * (y0 + 0.5).powi(2) / 2.0;
            // Frames of size ~10 round the poses at ~1e-15.
            let vtol = if frame_k == 0 { 1e-14 } else { 1e-13 };
            assert!((o.volume - v).abs() <= vtol, "θ = {th:e} frame {frame_k}: V {} vs {v}", o.volume);
            assert!((w.volume - v).abs() <= vtol, "θ = {th:e} frame {frame_k}: V_ba {} vs {v}", w.volume);
            // The crossing line is ill-conditioned: rounding moves it by ~ε / θ, and S with it.
            let s = fq * V3::new(0.0, th.tan() * (y0 + 0.5), -(y0 + 0.5));
            let stol = 1e-12 + 1e-14 / th.max(1e-300);
            if th > 1e-12 {
                assert!((o.dv_dr_a - s).norm() <= stol, "θ = {th:e} frame {frame_k}: S {:?} vs {s:?}", o.dv_dr_a);
            } else if frame_k == 0 {
                assert!(o.dv_dr_a.norm() <= 1e-14, "θ = 0: S {:?}", o.dv_dr_a);
            }
            assert!(o.dv_dr_a.iter().chain(o.dv_dtheta_a.iter()).chain(o.dv_dtheta_b.iter()).all(|x| x.is_finite()));
        }
    }
}

/// A vertex of B exactly on A's face, and pushed in by d down to V ~ 1e-16.
#[test]
fn vertex_on_a_face_and_tiny_overlaps() {
    let cube = cube();
    let diag = V3::new(1.0, 1.0, 1.0).normalize();
    let q = UnitQuaternion::rotation_between(&diag, &V3::z()).unwrap();
    let pa = Pose::new(V3::zeros(), UnitQuaternion::identity());
    let h = 0.75f64.sqrt();
    // Exactly touching (to rounding of the rotated vertex): zero or a rounding-sized volume.
    let touch = Pose::new(V3::new(0.1, 0.2, 0.5 + h), q);
    let v0 = overlap(&cube, &pa, &cube, &touch).unwrap().map_or(0.0, |o| o.volume);
    assert!(v0 <= 1e-40, "touching: V {v0}");
    for &d in &[1e-5, 3e-5, 1e-4, 1e-3] {
        let pb = Pose::new(V3::new(0.1, 0.2, 0.5 + h - d), q);
        let o = overlap(&cube, &pa, &cube, &pb).unwrap().unwrap();
        // The achieved depth differs from d by the rounding of B's vertex (~1e-16).
        let v = 3f64.sqrt() / 2.0 * d * d * d;
        assert!((o.volume - v).abs() <= v * 1e-15 / d * 10.0, "d = {d}: V {} vs {v}", o.volume);
    }
}

/// The smallest overlaps: B pushed a relative 10^-k past the touching distance along random
/// directions; V must be positive, tiny, and continuous with the touching limit.
#[test]
fn overlaps_down_to_1e_12() {
    let mut r = rng(0x712);
    for (name, a, b) in all_pairs() {
        for _ in 0..20 {
            let (pa, mut pb) = random_pair(&mut r, &a, &b);
            let u = random_unit(&mut r);
            let rho = touching_distance(&a, &pa, &b, &pb, &u);
            let mut last = f64::INFINITY;
            for k in 2..=6 {
                let eps = 10f64.powi(-k);
                pb.r = pa.r + rho * (1.0 - eps) * u;
                let v = vol(&a, &pa, &b, &pb);
                assert!(v.is_finite() && v >= 0.0 && v < last, "{name}: V {v} at 1 - {eps:e}");
                last = v;
            }
            // Depth ~1e-6 rho: V ~ 1e-12 .. 1e-18 depending on the contact type (face, edge, vertex).
            assert!(last < 1e-9, "{name}: {last}");
        }
    }
}

/// Distance along u at which B (centroid at pa.r + ρ u) just touches A, by bisection.
fn touching_distance(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose, u: &V3) -> f64 {
    let (mut lo, mut hi) = (0.0, a.circumradius() + b.circumradius());
    let mut p = *pb;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        p.r = pa.r + mid * u;
        if vol(a, pa, b, &p) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-16 * hi {
            break;
        }
    }
    lo
}

/// Total face area of a polyhedral shape.
fn surface(s: &Shape) -> f64 {
    let p = poly(s);
    p.faces
        .iter()
        .enumerate()
        .map(|(f, face)| {
            let p0 = p.vertices[face[0]];
            (1..face.len() - 1)
                .map(|k| 0.5 * (p.vertices[face[k]] - p0).cross(&(p.vertices[face[k + 1]] - p0)).dot(&p.planes[f].n))
                .sum::<f64>()
        })
        .sum()
}

/// Poses that stress the kernel: near-parallel and coincident faces (orientations snapped to
/// a right-angle rotation and tilted by 10^-u, u up to 16, or not at all), centroids on a grid
/// (vertices on faces, coincident planes) or pushed to the edge of touching.
/// Orientations: B random, or A's snapped to a right-angle rotation and tilted by 10^-u (u up
/// to 16) or not at all.
fn stress_orientations(r: &mut ChaCha8Rng) -> (UnitQuaternion<f64>, UnitQuaternion<f64>) {
    let qa = if r.random::<f64>() < 0.5 { UnitQuaternion::identity() } else { random_rotation(r) };
    let qb = match r.random_range(0..3) {
        0 => random_rotation(r),
        _ => {
            let axes = [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()];
            let snap = UnitQuaternion::from_axis_angle(&axes[r.random_range(0..3)], r.random_range(0..4) as f64 * std::f64::consts::FRAC_PI_2);
            let tilt = if r.random::<f64>() < 0.3 { 0.0 } else { 10f64.powf(-r.random_range(0.0..16.0)) };
            qa * snap * UnitQuaternion::from_axis_angle(&axes[r.random_range(0..3)], tilt)
        }
    };
    (qa, qb)
}

/// `touching` is a pool of (q_A, q_B, u, ρ): B at ρ u just touches A (bisection is costly, so
/// the pool is drawn once per shape pair and perturbed here).
fn stress_pose(r: &mut ChaCha8Rng, a: &Shape, b: &Shape, touching: &[(Pose, Pose, V3, f64)]) -> (Pose, Pose) {
    let reach = a.circumradius() + b.circumradius();
    let (qa, qb) = stress_orientations(r);
    let (qa, qb, d) = match r.random_range(0..3) {
        0 => (qa, qb, reach * r.random::<f64>().cbrt() * random_unit(r)),
        1 => {
            // Grid offsets in A's frame: multiples of 1/4 of the inradius sum.
            let g = 0.25 * (a.inradius() + b.inradius());
            let c = V3::new(r.random_range(-6..=6) as f64, r.random_range(-6..=6) as f64, r.random_range(-6..=6) as f64);
            (qa, qb, qa * c * g)
        }
        _ => {
            let (pa, pb, u, rho) = &touching[r.random_range(0..touching.len())];
            (pa.q, pb.q, rho * (1.0 + r.random_range(-1.0..1.0) * 10f64.powf(-r.random_range(0.0..15.0))) * u)
        }
    };
    let ra = V3::new(r.random_range(-3.0..3.0), r.random_range(-3.0..3.0), r.random_range(-3.0..3.0));
    (Pose::new(ra, qa), Pose::new(ra + d, qb))
}

/// A random small perturbation of a pose: translation and rotation of size 10^-u.
fn nudge(r: &mut ChaCha8Rng, p: &Pose) -> (Pose, f64, f64) {
    let dr = 10f64.powf(-r.random_range(3.0..13.0)) * random_unit(r);
    let dth = 10f64.powf(-r.random_range(3.0..13.0)) * random_unit(r);
    (Pose::new(p.r + dr, UnitQuaternion::from_scaled_axis(dth) * p.q), dr.norm(), dth.norm())
}

/// 10^5 stressed poses over all shape pairs: every result finite, 0 <= V <= 1, V_ab = V_ba,
/// |S| and |dV/dθ| within their geometric bounds, and V Lipschitz-continuous under small pose
/// changes: |ΔV| <= Σ_grains (SA |Δr| + R SA |Δθ|) + rounding, since |dV/dr| <= SA (surface
/// area) and |dV/dθ| <= R SA (circumradius R).
#[test]
fn sweep_of_1e5_stressed_poses() {
    let mut r = rng(0x5EE9);
    let pairs = all_pairs();
    let per_pair = 100_000 / pairs.len() + 1;
    let mut n = 0;
    for (name, a, b) in &pairs {
        let (sa, sb) = (surface(a), surface(b));
        let (ra, rb) = (a.circumradius(), b.circumradius());
        let touching: Vec<_> = (0..100)
            .map(|_| {
                let (qa, qb) = stress_orientations(&mut r);
                let (pa, pb) = (Pose::new(V3::zeros(), qa), Pose::new(V3::zeros(), qb));
                let u = random_unit(&mut r);
                let rho = touching_distance(a, &pa, b, &pb, &u);
                (pa, pb, u, rho)
            })
            .collect();
        for _ in 0..per_pair {
            n += 1;
            let (pa, pb) = stress_pose(&mut r, a, b, &touching);
            let o = overlap(a, &pa, b, &pb).unwrap();
            let w = overlap(b, &pb, a, &pa).unwrap();
            let (v, vw) = (o.map_or(0.0, |o| o.volume), w.map_or(0.0, |o| o.volume));
            assert!(v.is_finite() && (0.0..=1.0 + 1e-12).contains(&v), "{name}: V {v} at {pa:?} {pb:?}");
            assert!((v - vw).abs() <= 1e-12, "{name}: V_ab {v} V_ba {vw} at {pa:?} {pb:?}");
            if let Some(o) = o {
                assert!(o.dv_dr_a.norm() <= sa * (1.0 + 1e-9), "{name}: |S| {} at {pa:?} {pb:?}", o.dv_dr_a.norm());
                assert!(o.dv_dtheta_a.norm() <= ra * sa * (1.0 + 1e-9), "{name}: dV/dθ_A {:?}", o.dv_dtheta_a);
                assert!(o.dv_dtheta_b.norm() <= rb * sb * (1.0 + 1e-9), "{name}: dV/dθ_B {:?}", o.dv_dtheta_b);
                assert!(o.depth() > 0.0 && !o.depth().is_nan());
            }
            let (pa2, dra, dta) = nudge(&mut r, &pa);
            let (pb2, drb, dtb) = nudge(&mut r, &pb);
            let v2 = vol(a, &pa2, b, &pb2);
            let bound = sa * dra + ra * sa * dta + sb * drb + rb * sb * dtb + 1e-13;
            assert!((v2 - v).abs() <= bound, "{name}: jump {:e} > {bound:e} at {pa:?} {pb:?}", v2 - v);
        }
    }
    assert!(n >= 100_000);
}

#[test]
fn sphere_sweep() {
    let mut r = rng(0x5F5);
    let mk = |radius| Shape { kind: ShapeKind::Sphere, body: Body::Sphere { radius } };
    for _ in 0..20_000 {
        let (r1, r2) = (r.random_range(0.1..1.0), r.random_range(0.1..1.0));
        let d = (r1 + r2) * r.random::<f64>().powi(3);
        let pa = Pose::new(V3::zeros(), UnitQuaternion::identity());
        let pb = Pose::new(d * random_unit(&mut r), UnitQuaternion::identity());
        if let Some(o) = overlap(&mk(r1), &pa, &mk(r2), &pb).unwrap() {
            let vmax = 4.0 / 3.0 * std::f64::consts::PI * r1.min(r2).powi(3);
            assert!(o.volume > 0.0 && o.volume <= vmax * (1.0 + 1e-14));
            assert!(o.dv_dr_a.iter().all(|x| x.is_finite()));
            assert!(o.dv_dr_a.norm() <= std::f64::consts::PI * r1.min(r2).powi(2) * (1.0 + 1e-14));
        }
    }
}
