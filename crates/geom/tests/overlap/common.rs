//! Shared helpers of the overlap tests: unit-volume test shapes built from planes, random
//! poses, and the finite-difference reference for the gradients.

use geom::{overlap, Body, Overlap, Plane, Polyhedron, Pose, Shape, ShapeKind};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

pub type V3 = Vector3<f64>;

/// A fixed-seed generator (each test names its own seed).
pub fn rng(seed: u64) -> ChaCha8Rng {
    rand::SeedableRng::seed_from_u64(seed)
}

/// The polyhedron bounded by `planes`, scaled to unit volume, wrapped as a shape.
pub fn poly_shape(kind: ShapeKind, planes: &[Plane]) -> Shape {
    let p = Polyhedron::from_planes(planes).expect("test planes bound a solid");
    let p = p.scaled(p.volume.powf(-1.0 / 3.0));
    Shape { kind, body: Body::Polyhedron(p) }
}

fn plane(n: [f64; 3], d: f64) -> Plane {
    Plane { n: V3::new(n[0], n[1], n[2]), d }
}

/// Regular tetrahedron, unit volume.
pub fn tetra() -> Shape {
    let pl: Vec<Plane> = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
        .iter()
        .map(|n| plane(*n, 1.0))
        .collect();
    poly_shape(ShapeKind::Tetrahedron, &pl)
}

/// Box with half-widths (hx, hy, hz), not rescaled (closed-form tests).
pub fn cuboid(hx: f64, hy: f64, hz: f64) -> Shape {
    let pl = vec![
        plane([1.0, 0.0, 0.0], hx),
        plane([-1.0, 0.0, 0.0], hx),
        plane([0.0, 1.0, 0.0], hy),
        plane([0.0, -1.0, 0.0], hy),
        plane([0.0, 0.0, 1.0], hz),
        plane([0.0, 0.0, -1.0], hz),
    ];
    let p = Polyhedron::from_planes(&pl).unwrap();
    Shape { kind: ShapeKind::Cube, body: Body::Polyhedron(p) }
}

/// Unit cube (edge 1, axis aligned in its body frame).
pub fn cube() -> Shape {
    cuboid(0.5, 0.5, 0.5)
}

/// Octahedral family: |x_i| <= a cut by |x|+|y|+|z| <= (2s+1) a, unit volume, s in [0, 1).
pub fn octa(s: f64) -> Shape {
    let mut pl = Vec::new();
    if s > 0.0 {
        for i in 0..3 {
            for sg in [-1.0, 1.0] {
                let mut n = [0.0; 3];
                n[i] = sg;
                pl.push(plane(n, 1.0));
            }
        }
    }
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                pl.push(plane([sx, sy, sz], 2.0 * s + 1.0));
            }
        }
    }
    poly_shape(ShapeKind::Octahedral { s }, &pl)
}

/// Sphere of unit volume.
pub fn sphere() -> Shape {
    let radius = (3.0 / (4.0 * std::f64::consts::PI)).powf(1.0 / 3.0);
    Shape { kind: ShapeKind::Sphere, body: Body::Sphere { radius } }
}

pub fn poly(s: &Shape) -> &Polyhedron {
    match &s.body {
        Body::Polyhedron(p) => p,
        Body::Sphere { .. } => panic!("not a polyhedron"),
    }
}

/// The polyhedral test shapes with their names.
pub fn all_polys() -> Vec<(&'static str, Shape)> {
    vec![
        ("tetra", tetra()),
        ("cube", cube()),
        ("oct0", octa(0.0)),
        ("oct0.25", octa(0.25)),
        ("oct0.5", octa(0.5)),
        ("oct0.75", octa(0.75)),
    ]
}

/// Every unordered pair of the polyhedral test shapes, mixed and like.
pub fn all_pairs() -> Vec<(String, Shape, Shape)> {
    let s = all_polys();
    let mut v = Vec::new();
    for i in 0..s.len() {
        for j in i..s.len() {
            v.push((format!("{}/{}", s[i].0, s[j].0), s[i].1.clone(), s[j].1.clone()));
        }
    }
    v
}

/// Uniform random rotation (Shoemake's method).
pub fn random_rotation(r: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (r.random(), r.random(), r.random());
    let tau = 2.0 * std::f64::consts::PI;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    ))
}

pub fn random_unit(r: &mut ChaCha8Rng) -> V3 {
    loop {
        let v = V3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// Random poses with A anywhere in a box of side 10 and B's centroid inside the bounding
/// sphere sum (the bounding spheres overlap).
pub fn random_pair(r: &mut ChaCha8Rng, a: &Shape, b: &Shape) -> (Pose, Pose) {
    let ra = V3::new(r.random_range(-5.0..5.0), r.random_range(-5.0..5.0), r.random_range(-5.0..5.0));
    let rho = r.random::<f64>() * (a.circumradius() + b.circumradius());
    let rb = ra + rho * random_unit(r);
    (Pose::new(ra, random_rotation(r)), Pose::new(rb, random_rotation(r)))
}

/// Random overlapping pair (V > 0), with its overlap.
pub fn random_overlapping(r: &mut ChaCha8Rng, a: &Shape, b: &Shape) -> (Pose, Pose, Overlap) {
    loop {
        let (pa, pb) = random_pair(r, a, b);
        if let Some(o) = overlap(a, &pa, b, &pb).unwrap() {
            return (pa, pb, o);
        }
    }
}

/// V_ab, 0 when disjoint.
pub fn vol(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose) -> f64 {
    overlap(a, pa, b, pb).unwrap().map_or(0.0, |o| o.volume)
}

/// `p` translated by h along lab axis k.
pub fn shifted(p: &Pose, k: usize, h: f64) -> Pose {
    let mut q = *p;
    q.r[k] += h;
    q
}

/// `p` rotated by angle h about lab axis k through its centroid: q -> exp(h e_k) q.
pub fn turned(p: &Pose, k: usize, h: f64) -> Pose {
    let mut w = V3::zeros();
    w[k] = h;
    Pose::new(p.r, UnitQuaternion::from_scaled_axis(w) * p.q)
}

/// Finite-difference gradients of V: (dV/dr_A, dV/dθ_A, dV/dr_B, dV/dθ_B), each component a
/// central difference Richardson-combined over steps h and h/2: D = (4 D(h/2) - D(h)) / 3,
/// truncation O(h⁴) (V is piecewise cubic in translations, so translations are exact up to
/// rounding inside one combinatorial cell).
pub fn fd_gradients(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose, h: f64) -> [V3; 4] {
    let central = |f: &dyn Fn(f64) -> f64, h: f64| (f(h) - f(-h)) / (2.0 * h);
    let rich = |f: &dyn Fn(f64) -> f64| (4.0 * central(f, 0.5 * h) - central(f, h)) / 3.0;
    // Component k of one gradient: the volume's derivative along coordinate k.
    let grad = |f: &dyn Fn(usize, f64) -> f64| V3::from_fn(|k, _| rich(&|s| f(k, s)));
    [
        grad(&|k, s| vol(a, &shifted(pa, k, s), b, pb)),
        grad(&|k, s| vol(a, &turned(pa, k, s), b, pb)),
        grad(&|k, s| vol(a, pa, b, &shifted(pb, k, s))),
        grad(&|k, s| vol(a, pa, b, &turned(pb, k, s))),
    ]
}

/// Smallest angle between a face of A and a face of B (either orientation) among the faces
/// bounding I, in rad: near-parallel faces make V's third derivative grow like 1/tilt², so the
/// finite-difference step must shrink with it.
pub fn min_face_tilt(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose, o: &Overlap) -> f64 {
    let (ha, hb) = (poly(a), poly(b));
    let mut t = std::f64::consts::FRAC_PI_2;
    for (i, p) in ha.planes.iter().enumerate() {
        if o.faces_a & (1 << i) == 0 {
            continue;
        }
        let ni = pa.q * p.n;
        for (j, q) in hb.planes.iter().enumerate() {
            if o.faces_b & (1 << j) == 0 {
                continue;
            }
            let nj = pb.q * q.n;
            let s = ni.cross(&nj).norm().min(1.0).asin();
            t = t.min(s);
        }
    }
    t
}

/// The analytic gradients in the order of [`fd_gradients`].
pub fn analytic(o: &Overlap) -> [V3; 4] {
    [o.dv_dr_a, o.dv_dtheta_a, -o.dv_dr_a, o.dv_dtheta_b]
}
