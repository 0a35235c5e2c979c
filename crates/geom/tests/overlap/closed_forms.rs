//! Cases whose overlap is known in closed form, independently of the kernel.

use std::f64::consts::PI;

use geom::{overlap, Body, Pose, Shape, ShapeKind};
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::*;

/// Index of the face of `s` (body frame) with outward normal `n`.
fn face_with_normal(s: &Shape, n: V3) -> usize {
    poly(s).planes.iter().position(|p| (p.n - n).norm() < 1e-12).expect("face")
}

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::new(V3::new(x, y, z), UnitQuaternion::identity())
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn vclose(a: &V3, b: &V3, tol: f64) -> bool {
    (a - b).norm() <= tol
}

/// Aligned unit cubes offset by c: I is the box of sides 1 - |c_k|, V = Π_k (1 - |c_k|);
/// ∂V/∂r_A,k = sign(c_k) Π_{l≠k} (1 - |c_l|) (0 at c_k = 0: A's two faces normal to k are
/// then both kept whole by the coincident-plane rule and cancel).
fn aligned_box_case(c: V3, frame: &Pose) {
    let cube = Shape::new(ShapeKind::Cube).unwrap();
    let pa = Pose::new(frame.r, frame.q);
    let pb = Pose::new(frame.r + frame.q * c, frame.q);
    let side = V3::new(1.0 - c.x.abs(), 1.0 - c.y.abs(), 1.0 - c.z.abs());
    let v = side.x * side.y * side.z;
    let o = overlap(&cube, &pa, &cube, &pb).unwrap().expect("overlap");
    let mut s = V3::zeros();
    for k in 0..3 {
        if c[k] != 0.0 {
            s[k] = c[k].signum() * v / side[k];
        }
    }
    let s_lab = frame.q * s;
    assert!(close(o.volume, v, 1e-14), "c = {c:?}: V {} vs {v}", o.volume);
    assert!(vclose(&o.dv_dr_a, &s_lab, 1e-13), "c = {c:?}: S {:?} vs {:?}", o.dv_dr_a, s_lab);
    // Torques about each centroid vanish by the box's mirror symmetry about the line of centres
    // ... only for the symmetric cases; in general τ_A = Σ A_f c_f × n_f with c_f on I's faces.
    // I's faces on A lie at A's face planes, with centroids offset by c/2 laterally:
    // τ_A = Σ_k s_k (c/2 - c_k e_k /2 + e_k sign(c_k)/2) × e_k = (c/2) × s (the e_k parts are ∥ e_k).
    let tau_a = frame.q * (0.5 * c).cross(&s);
    assert!(vclose(&o.dv_dtheta_a, &tau_a, 1e-13), "c = {c:?}: τ_A {:?} vs {tau_a:?}", o.dv_dtheta_a);
    let tau_b = frame.q * (-0.5 * c).cross(&(-s));
    assert!(vclose(&o.dv_dtheta_b, &tau_b, 1e-13), "c = {c:?}: τ_B {:?} vs {tau_b:?}", o.dv_dtheta_b);
}

#[test]
fn aligned_cubes_offset_along_a_face_normal() {
    let cube = Shape::new(ShapeKind::Cube).unwrap();
    for &z in &[1e-12, 1e-6, 0.1, 0.5, 0.9, 1.0 - 1e-9] {
        aligned_box_case(V3::new(0.0, 0.0, z), &at(0.0, 0.0, 0.0));
        // Which faces bound I: A's +z face and its four sides (coincident with B's sides, kept
        // on A by the tie rule); of B only its -z face.
        let o = overlap(&cube, &at(0.0, 0.0, 0.0), &cube, &at(0.0, 0.0, z)).unwrap().unwrap();
        let top = face_with_normal(&cube, V3::z());
        let bottom = face_with_normal(&cube, -V3::z());
        assert_eq!(o.faces_a, (0..6).filter(|&f| f != bottom).fold(0, |m, f| m | 1 << f), "z = {z}");
        assert_eq!(o.faces_b, 1 << bottom, "z = {z}");
        assert!(o.faces_a & (1 << top) != 0);
        assert!(close(o.depth(), 1.0 - z, 1e-14));
    }
    // Touching face to face and beyond: no overlap.
    assert!(overlap(&cube, &at(0.0, 0.0, 0.0), &cube, &at(0.0, 0.0, 1.0)).unwrap().is_none());
    assert!(overlap(&cube, &at(0.0, 0.0, 0.0), &cube, &at(0.0, 0.0, 1.0 + 1e-12)).unwrap().is_none());
}

#[test]
fn aligned_cubes_offset_along_the_body_diagonal() {
    for &x in &[1e-9, 0.01, 0.3, 0.5, 0.77, 0.999] {
        aligned_box_case(V3::new(x, x, x), &at(0.0, 0.0, 0.0));
        aligned_box_case(V3::new(-x, x, -x), &at(0.0, 0.0, 0.0));
    }
}

#[test]
fn aligned_cubes_in_a_rotated_and_shifted_frame() {
    let mut r = rng(0xA11);
    for _ in 0..200 {
        let frame = Pose::new(V3::new(r_(&mut r, 20.0), r_(&mut r, 20.0), r_(&mut r, 20.0)), random_rotation(&mut r));
        // Offsets with exact zeros (coincident faces) and generic components.
        let pick = |r: &mut rand_chacha::ChaCha8Rng| {
            if rand::RngExt::random::<f64>(r) < 0.3 {
                0.0
            } else {
                r_(r, 0.95)
            }
        };
        let c = V3::new(pick(&mut r), pick(&mut r), pick(&mut r));
        // Rounding of the rotated frame: coordinates ~ 20, so allow 1e-13.
        let cube = Shape::new(ShapeKind::Cube).unwrap();
        let pa = frame;
        let pb = Pose::new(frame.r + frame.q * c, frame.q);
        let o = overlap(&cube, &pa, &cube, &pb).unwrap().expect("overlap");
        let v = (1.0 - c.x.abs()) * (1.0 - c.y.abs()) * (1.0 - c.z.abs());
        assert!(close(o.volume, v, 1e-12), "c = {c:?}: V {} vs {v}", o.volume);
        let mut s = V3::zeros();
        for k in 0..3 {
            if c[k] != 0.0 {
                s[k] = c[k].signum() * v / (1.0 - c[k].abs());
            }
        }
        assert!(vclose(&o.dv_dr_a, &(frame.q * s), 1e-11), "c = {c:?}: S {:?} vs {:?}", o.dv_dr_a, frame.q * s);
    }
}

fn r_(r: &mut rand_chacha::ChaCha8Rng, a: f64) -> f64 {
    rand::RngExt::random_range(r, -a..a)
}

/// A vertex of cube B pushed a depth d into the top face of cube A, B's body diagonal along
/// -z. The cap cut from B's corner by the plane is the tetrahedron with three perpendicular
/// edges of length √3 d: V = (√3 d)³ / 6 = (√3/2) d³; its face on A is the equilateral
/// triangle of side √6 d, area (3√3/2) d² = dV/dd. So S = (3√3/2) d² e_z; the triangle's
/// centroid lies on the diagonal, at (p_x, p_y, 1/2), so τ_A = area (p_y, -p_x, 0), and B's cap
/// faces have τ_B = 0 (their net force passes through B's centroid on the same axis).
#[test]
fn vertex_of_a_cube_pushed_into_a_face() {
    let cube = Shape::new(ShapeKind::Cube).unwrap();
    let diag = V3::new(1.0, 1.0, 1.0).normalize();
    let half_diag = 0.75f64.sqrt();
    for (k, &d) in [1e-4, 1e-3, 0.01, 0.05, 0.1].iter().enumerate() {
        for &twist in &[0.0, 0.3, 1.1] {
            let (px, py) = (0.1 - 0.05 * k as f64, -0.07 + 0.02 * k as f64);
            // Body (1,1,1) -> lab +z, so the body vertex (-1,-1,-1)/2 points down (-z).
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), twist)
                * UnitQuaternion::rotation_between(&diag, &V3::z()).unwrap();
            let pb = Pose::new(V3::new(px, py, 0.5 + half_diag - d), q);
            let pa = at(0.0, 0.0, 0.0);
            let o = overlap(&cube, &pa, &cube, &pb).unwrap().expect("overlap");
            let v = 3f64.sqrt() / 2.0 * d * d * d;
            let area = 1.5 * 3f64.sqrt() * d * d;
            // The depth d is known to rounding of B's vertex position (~ε), so V and the area
            // carry a relative error ~ 3ε/d and 2ε/d.
            let rel = 1e-13 + 1e-14 / d;
            assert!(close(o.volume, v, rel * v), "d = {d}: V {} vs {v}", o.volume);
            assert!(vclose(&o.dv_dr_a, &(area * V3::z()), rel * area), "d = {d}: S {:?}", o.dv_dr_a);
            let tau_a = area * V3::new(py, -px, 0.0);
            assert!(vclose(&o.dv_dtheta_a, &tau_a, rel * area), "d = {d}: τ_A {:?} vs {tau_a:?}", o.dv_dtheta_a);
            assert!(o.dv_dtheta_b.norm() <= rel * area, "d = {d}: τ_B {:?}", o.dv_dtheta_b);
            assert_eq!(o.faces_a, 1 << face_with_normal(&cube, V3::z()));
            assert_eq!(o.faces_b.count_ones(), 3);
        }
    }
}

/// Lens of two spheres against an independent evaluation: the volume by Gauss–Legendre-free
/// slicing (Simpson on each cap, exact for the cap's quadratic cross-section), and dV/dr_A
/// from the intersection circle, radius² a² = r_1² - x², x = (d² + r_1² - r_2²) / (2d).
#[test]
fn sphere_lenses() {
    let mk = |radius| Shape { kind: ShapeKind::Sphere, body: Body::Sphere { radius } };
    for &(r1, r2) in &[(0.62035, 0.62035), (1.0, 0.5), (0.3, 0.8)] {
        let (a, b) = (mk(r1), mk(r2));
        for k in 1..40 {
            let d = (r1 + r2) * k as f64 / 40.0;
            let u = V3::new(0.3, -0.4, 1.2).normalize();
            let pa = at(1.0, 2.0, 3.0);
            let pb = Pose::new(pa.r + d * u, random_rotation(&mut rng(k)));
            let o = overlap(&a, &pa, &b, &pb).unwrap().expect("overlap");
            let (v, s) = if d <= (r1 - r2).abs() {
                (4.0 / 3.0 * PI * r1.min(r2).powi(3), 0.0)
            } else {
                // Caps: sphere 1 beyond x (height h1 = r1 - x), sphere 2 beyond d - x.
                let x = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
                let cap = |r: f64, h: f64| {
                    // Simpson on the quadratic cross-section π (r² - z²), z from r - h to r.
                    let f = |z: f64| PI * (r * r - z * z);
                    let (z0, z1) = (r - h, r);
                    (z1 - z0) / 6.0 * (f(z0) + 4.0 * f(0.5 * (z0 + z1)) + f(z1))
                };
                (cap(r1, r1 - x) + cap(r2, r2 - (d - x)), PI * (r1 * r1 - x * x))
            };
            assert!(close(o.volume, v, 1e-13), "r {r1},{r2} d {d}: {} vs {v}", o.volume);
            assert!(vclose(&o.dv_dr_a, &(s * u), 1e-12), "r {r1},{r2} d {d}: {:?} vs {:?}", o.dv_dr_a, s * u);
            assert_eq!(o.dv_dtheta_a, V3::zeros());
            assert_eq!(o.dv_dtheta_b, V3::zeros());
        }
        let far = Pose::new(V3::new(1.0, 2.0, 3.0 + (r1 + r2) * (1.0 + 1e-12)), UnitQuaternion::identity());
        assert!(overlap(&a, &at(1.0, 2.0, 3.0), &b, &far).unwrap().is_none());
    }
}

#[test]
fn sphere_with_polyhedron_is_unsupported() {
    let (s, c) = (sphere(), cube());
    let p = at(0.0, 0.0, 0.0);
    assert!(matches!(overlap(&s, &p, &c, &p), Err(geom::GeomError::UnsupportedPair(..))));
    assert!(matches!(overlap(&c, &p, &s, &p), Err(geom::GeomError::UnsupportedPair(..))));
}
