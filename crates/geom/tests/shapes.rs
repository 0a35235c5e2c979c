//! Integration tests of the grain shapes (docs/design.md §4): every property is measured from the built
//! geometry (vertices, faces, planes) and compared with counts or closed forms known
//! independently.

use geom::shape::ShapeTolerances;
use geom::{GeomError, Polyhedron, Shape, ShapeKind};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random s in [0, 1], fixed seed.
fn random_s(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(0.0..=1.0)).collect()
}

fn family(s: f64) -> Shape {
    Shape::new(ShapeKind::Octahedral { s }).unwrap_or_else(|e| panic!("s = {s}: {e}"))
}

/// Volume from vertices and faces by the divergence theorem (not the builder's own sum):
/// V = Σ_faces Σ_fan-triangles (p0 · (p1 × p2)) / 6.
fn volume_of(p: &Polyhedron) -> f64 {
    let mut v = 0.0;
    for f in &p.faces {
        for t in 1..f.len() - 1 {
            v += p.vertices[f[0]].dot(&p.vertices[f[t]].cross(&p.vertices[f[t + 1]])) / 6.0;
        }
    }
    v
}

/// Centroid from vertices and faces (divergence theorem), length V_p^(1/3).
fn centroid_of(p: &Polyhedron) -> Vector3<f64> {
    let mut c = Vector3::zeros();
    let mut v = 0.0;
    for f in &p.faces {
        for t in 1..f.len() - 1 {
            let (a, b, d) = (p.vertices[f[0]], p.vertices[f[t]], p.vertices[f[t + 1]]);
            let w = a.dot(&b.cross(&d)) / 6.0;
            v += w;
            c += w * (a + b + d) / 4.0;
        }
    }
    c / v
}

fn is_100(n: &Vector3<f64>) -> bool {
    n.iter().filter(|c| c.abs() > 1.0 - 1e-12).count() == 1
}

fn is_111(n: &Vector3<f64>) -> bool {
    n.iter().all(|c| (c.abs() - 1.0 / 3f64.sqrt()).abs() < 1e-12)
}

/// Structural checks every polyhedral shape must pass: unit volume, centroid at the origin,
/// planar convex faces counter-clockwise about the outward normal, vertices inside all planes,
/// each edge shared by exactly the two faces containing both its ends, Euler V - E + F = 2.
fn check_structure(sh: &Shape, what: &str) {
    let p = sh.polyhedron().unwrap();
    let scale = sh.circumradius();
    assert!((volume_of(p) - 1.0).abs() < 1e-12, "{what}: volume {}", volume_of(p));
    assert!((sh.volume() - 1.0).abs() < 1e-12, "{what}");
    assert!(centroid_of(p).norm() < 1e-12, "{what}: centroid {:?}", centroid_of(p));
    assert_eq!(sh.planes().len(), sh.faces().len(), "{what}");
    for (f, face) in sh.faces().iter().enumerate() {
        let pl = sh.planes()[f];
        assert!((pl.n.norm() - 1.0).abs() < 1e-14);
        assert!(face.len() >= 3);
        for &v in face {
            assert!(pl.signed_distance(&sh.vertices()[v]).abs() < 1e-12 * scale, "{what}: face {f} not planar");
        }
        // Convex and counter-clockwise: every consecutive turn is positive about n.
        for t in 0..face.len() {
            let a = sh.vertices()[face[t]];
            let b = sh.vertices()[face[(t + 1) % face.len()]];
            let c = sh.vertices()[face[(t + 2) % face.len()]];
            assert!((b - a).cross(&(c - b)).dot(&pl.n) > 0.0, "{what}: face {f} not counter-clockwise");
        }
    }
    for (i, x) in sh.vertices().iter().enumerate() {
        for (f, pl) in sh.planes().iter().enumerate() {
            assert!(pl.signed_distance(x) <= 1e-12 * scale, "{what}: vertex {i} outside plane {f}");
        }
        assert!(x.norm() <= sh.circumradius() + 1e-15);
        let n_faces = sh.faces().iter().filter(|f| f.contains(&i)).count();
        assert!(n_faces >= 3, "{what}: vertex {i} in {n_faces} faces");
    }
    for (e, [a, b]) in sh.edges().iter().enumerate() {
        let [f0, f1] = p.faces_of_edge[e];
        assert_ne!(f0, f1);
        for f in [f0, f1] {
            assert!(sh.faces()[f].contains(a) && sh.faces()[f].contains(b), "{what}: edge {e}");
        }
        let sharing = sh.faces().iter().filter(|f| f.contains(a) && f.contains(b)).count();
        assert_eq!(sharing, 2, "{what}: edge {e}");
    }
    let (v, e, f) = (sh.vertices().len() as i64, sh.edges().len() as i64, sh.faces().len() as i64);
    assert_eq!(v - e + f, 2, "{what}: Euler V={v} E={e} F={f}");
    let r_in = sh.planes().iter().map(|p| p.d).fold(f64::INFINITY, f64::min);
    assert!((sh.inradius() - r_in).abs() < 1e-15);
    assert_eq!(sh.min_contact_separation(), 2.0 * sh.inradius());
}

#[test]
fn every_kind_has_unit_volume_and_sound_structure() {
    for kind in [ShapeKind::Tetrahedron, ShapeKind::Cube, ShapeKind::Octahedral { s: 0.0 }, ShapeKind::Octahedral { s: 1.0 }] {
        check_structure(&Shape::new(kind).unwrap(), &kind.to_string());
    }
    let sp = Shape::new(ShapeKind::Sphere).unwrap();
    assert!((sp.volume() - 1.0).abs() < 1e-12);
    assert!(sp.polyhedron().is_none() && sp.planes().is_empty() && sp.vertices().is_empty());
    assert!(sp.faces().is_empty() && sp.edges().is_empty() && sp.axes_100().is_none());
}

#[test]
fn random_s_unit_volume_and_euler() {
    for s in random_s(200, 7) {
        check_structure(&family(s), &format!("s = {s}"));
    }
}

#[test]
fn face_and_vertex_counts() {
    for (kind, nf, nv) in [
        (ShapeKind::Octahedral { s: 0.0 }, 8, 6),
        (ShapeKind::Octahedral { s: 0.25 }, 14, 24),
        (ShapeKind::Octahedral { s: 0.5 }, 14, 12),
        (ShapeKind::Octahedral { s: 0.75 }, 14, 24),
        (ShapeKind::Octahedral { s: 1.0 }, 6, 8),
        (ShapeKind::Tetrahedron, 4, 4),
        (ShapeKind::Cube, 6, 8),
    ] {
        let sh = Shape::new(kind).unwrap();
        assert_eq!((sh.faces().len(), sh.vertices().len()), (nf, nv), "{kind}");
    }
}

/// Counts just outside and just inside each snap window: the snapped shape has the topology of
/// the end member, the unsnapped one the generic 14 faces / 24 vertices, and both are sound.
#[test]
fn counts_near_the_snap_thresholds() {
    let snap = ShapeTolerances::default().s_snap;
    let cases = [
        (0.5 * snap, (8, 6)),
        (2.0 * snap, (14, 24)),
        (0.5 - 2.0 * snap, (14, 24)),
        (0.5 - 0.5 * snap, (14, 12)),
        (0.5 + 0.5 * snap, (14, 12)),
        (0.5 + 2.0 * snap, (14, 24)),
        (1.0 - 2.0 * snap, (14, 24)),
        (1.0 - 0.5 * snap, (6, 8)),
    ];
    for (s, counts) in cases {
        let sh = family(s);
        assert_eq!((sh.faces().len(), sh.vertices().len()), counts, "s = {s}");
        check_structure(&sh, &format!("s = {s}"));
    }
}

/// The snapped shape differs from the exact one by less than the documented bound 7 s_snap:
/// compare against exact vertices (permutations of λ(±1, ±2s, 0) or λ(±1, ±1, ±(2s-1)) with
/// λ the unit-volume scale from the closed-form volume).
#[test]
fn snapping_changes_the_shape_by_less_than_the_bound() {
    let snap = ShapeTolerances::default().s_snap;
    for s in [0.9 * snap, 0.5 - 0.9 * snap, 0.5 + 0.9 * snap, 1.0 - 0.9 * snap] {
        let v_a1 = if s <= 0.5 {
            4.0 / 3.0 * (2.0 * s + 1.0).powi(3) - 32.0 * s.powi(3)
        } else {
            8.0 - 32.0 / 3.0 * (1.0 - s).powi(3)
        };
        let lam = v_a1.cbrt().recip();
        let base = if s <= 0.5 { [1.0, 2.0 * s, 0.0] } else { [1.0, 1.0, 2.0 * s - 1.0] };
        let mut exact = Vec::new();
        for perm in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
            for signs in 0..8 {
                let mut x = Vector3::zeros();
                for i in 0..3 {
                    let sg = if signs >> i & 1 == 1 { -1.0 } else { 1.0 };
                    x[i] = sg * base[perm[i]] * lam;
                }
                exact.push(x);
            }
        }
        let built = family(s);
        // Both are convex hulls of their vertex sets, so the Hausdorff distance is the larger of
        // the two vertex-to-nearest-vertex maxima bounded above by this symmetric vertex match.
        let d1 = exact.iter().map(|x| built.vertices().iter().map(|y| (x - y).norm()).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max);
        let d2 = built.vertices().iter().map(|y| exact.iter().map(|x| (x - y).norm()).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max);
        let dist = d1.max(d2);
        assert!(dist < 7.0 * snap, "s = {s}: {dist}");
        assert!(dist > 0.1 * snap, "s = {s}: snapping should be visible, {dist}");
    }
}

#[test]
fn s_recovered_from_the_planes() {
    let mut ss = random_s(50, 11);
    ss.extend([0.25, 0.5, 0.75]);
    for s in ss {
        let sh = family(s);
        let d100: Vec<f64> = sh.planes().iter().filter(|p| is_100(&p.n)).map(|p| p.d).collect();
        let d111: Vec<f64> = sh.planes().iter().filter(|p| is_111(&p.n)).map(|p| p.d).collect();
        assert_eq!(d100.len() + d111.len(), sh.planes().len());
        if !(1e-6..=1.0 - 1e-6).contains(&s) {
            continue;
        }
        assert_eq!((d100.len(), d111.len()), (6, 8), "s = {s}");
        for (a, b) in d100.iter().zip(&d111) {
            let s_geo = 0.5 * (3f64.sqrt() * b / a - 1.0);
            assert!((s_geo - s).abs() < 1e-12, "s = {s}: recovered {s_geo}");
        }
    }
}

/// l_e / l_f measured on the polyhedron: the longest edge whose two faces are both {100}, over
/// the extent of a {100} face along a <100> direction in its plane.
#[test]
fn edge_face_ratio_from_geometry() {
    let mut ss = random_s(100, 13);
    ss.extend([0.5, 0.6, 0.75, 1.0]);
    for s in ss {
        let sh = family(s);
        let p = sh.polyhedron().unwrap();
        let l_e = p
            .edges
            .iter()
            .zip(&p.faces_of_edge)
            .filter(|(_, f)| is_100(&p.planes[f[0]].n) && is_100(&p.planes[f[1]].n))
            .map(|([a, b], _)| (p.vertices[*a] - p.vertices[*b]).norm())
            .fold(0.0, f64::max);
        let f = p.planes.iter().position(|pl| pl.n.x > 1.0 - 1e-12).expect("a +x face");
        let ys: Vec<f64> = p.faces[f].iter().map(|&v| p.vertices[v].y).collect();
        let l_f = ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
        let measured = l_e / l_f;
        let r = sh.edge_face_ratio().unwrap();
        assert!((measured - r).abs() < 1e-12, "s = {s}: measured {measured}, method {r}");
        assert!((r - (2.0 * s - 1.0).max(0.0)).abs() < 1e-12);
    }
    assert_eq!(Shape::new(ShapeKind::Cube).unwrap().edge_face_ratio(), None);
}

#[test]
fn axes_100_are_the_100_face_normals() {
    let mut shapes: Vec<Shape> = random_s(20, 17).into_iter().filter(|&s| s > 1e-6).map(family).collect();
    shapes.push(Shape::new(ShapeKind::Cube).unwrap());
    for sh in &shapes {
        let ax = sh.axes_100().unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((ax[i].dot(&ax[j]) - want).abs() < 1e-15);
            }
            for sign in [1.0, -1.0] {
                let n = sign * ax[i];
                assert!(sh.planes().iter().any(|p| (p.n - n).norm() < 1e-14), "{}: no face normal {n:?}", sh.kind);
            }
        }
        assert_eq!(sh.planes().iter().filter(|p| is_100(&p.n)).count(), 6);
    }
    // The octahedron has no {100} faces; its axes are its vertex directions.
    let o = family(0.0);
    for a in o.axes_100().unwrap() {
        assert!(o.vertices().iter().any(|v| (v.normalize() - a).norm() < 1e-14));
    }
    assert!(Shape::new(ShapeKind::Tetrahedron).unwrap().axes_100().is_none());
}

#[test]
fn tetrahedron_orientation_and_regularity() {
    let t = Shape::new(ShapeKind::Tetrahedron).unwrap();
    let edge = (6.0 * 2f64.sqrt()).cbrt();
    for [a, b] in t.edges() {
        assert!(((t.vertices()[*a] - t.vertices()[*b]).norm() - edge).abs() < 1e-13);
    }
    // Documented orientation: vertices along the even-parity cube diagonals.
    let r = t.circumradius();
    for d in [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]] {
        let u = Vector3::from(d).normalize() * r;
        assert!(t.vertices().iter().any(|v| (v - u).norm() < 1e-13), "no vertex at {u:?}");
    }
}

#[test]
fn s_outside_the_range_is_an_error() {
    for s in [-0.1, 1.1, f64::NAN] {
        let r = Shape::new(ShapeKind::Octahedral { s });
        assert!(matches!(r, Err(GeomError::ShapeParameter(_))), "s = {s}: {r:?}");
    }
}

