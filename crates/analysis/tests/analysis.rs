//! End-to-end checks of the analysis on real geometry (geom's overlap kernel through
//! packing::evaluate) and on the synthetic benchmark packing.

use analysis::{adapt, contacts::GrainGeometry, synthetic, Settings};
use nalgebra::{UnitQuaternion, Vector3};

fn packing_of(kind: geom::ShapeKind, l: f64, s: Vec<Vector3<f64>>, q: Vec<UnitQuaternion<f64>>) -> packing::Packing {
    let shape = geom::Shape::new(kind).unwrap();
    packing::Packing::new(shape, cell::Cell::cubic(l), s, q).unwrap()
}

mod real_geometry {
    use super::*;

    #[test]
    fn tilted_cubes_give_their_tilt_as_theta_ff() {
        // Two unit cubes overlapping face to face along x, B turned about z by α (and a
        // second case about y); the faces bounding I give θ_ff = α exactly.
        for (axis, alpha_deg) in [(Vector3::z_axis(), 0.4), (Vector3::z_axis(), 2.5), (Vector3::y_axis(), 7.0)] {
            let qb = UnitQuaternion::from_axis_angle(&axis, f64::to_radians(alpha_deg));
            let l = 6.0;
            let s = vec![Vector3::new(0.3, 0.5, 0.5), Vector3::new(0.3 + 0.97 / l, 0.5, 0.5)];
            let p = packing_of(geom::ShapeKind::Cube, l, s, vec![UnitQuaternion::identity(), qb]);
            let a = adapt::analyze_packing(&p, None, &Settings::default()).unwrap();
            assert_eq!(a.contacts.n_contacts, 1);
            let t = a.contacts.theta_ff_deg[0].unwrap();
            assert!((t - alpha_deg).abs() < 1e-9, "θ_ff = {t}, tilt {alpha_deg}");
            assert_eq!(a.contacts.n_face_face, usize::from(alpha_deg < 1.0));
            assert!(a.stress.as_ref().unwrap().pressure > 0.0, "compression positive");
        }
    }

    #[test]
    fn r_min_is_the_face_to_face_separation() {
        // Tetrahedra: R_min = 2 × inradius; two tetrahedra face to face just inside R_min
        // overlap, just outside they do not.
        let shape = geom::Shape::new(geom::ShapeKind::Tetrahedron).unwrap();
        let geo = GrainGeometry::from_shape(&shape);
        assert!((geo.r_min - 2.0 * shape.inradius()).abs() < 1e-15);
        assert_eq!(geo.face_normals.len(), 4);
        // A's face 0 has outward normal n0; B = A turned by π about an axis ⟂ n0 (so B's face 0
        // faces -n0) with its centroid at r_min (1 ∓ 1e-6) along n0: the two faces 0 lie in
        // one plane at f = 1, both centred on the n0 axis.
        let n0 = geo.face_normals[0];
        let perp = n0.cross(&Vector3::x()).try_normalize(1e-9).unwrap_or_else(|| n0.cross(&Vector3::y()).normalize());
        let flip = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(perp), std::f64::consts::PI);
        for (f, overlaps) in [(1.0 - 1e-6, true), (1.0 + 1e-6, false)] {
            let l = 8.0;
            let s = vec![Vector3::new(0.5, 0.5, 0.5), Vector3::new(0.5, 0.5, 0.5) + n0 * (geo.r_min * f / l)];
            let p = packing_of(geom::ShapeKind::Tetrahedron, l, s, vec![UnitQuaternion::identity(), flip]);
            let ev = packing::evaluate(&p).unwrap();
            assert_eq!(ev.n_contacts == 1, overlaps, "f = {f}");
        }
    }
}

mod synthetic_packing {
    use super::*;

    #[test]
    fn full_analysis_of_1600_cubes() {
        let (secs, a) = synthetic::bench_analysis(1600, 7);
        let a = a.unwrap();
        let base = a.nematic.as_ref().unwrap().baseline.as_ref().unwrap();
        eprintln!("full analysis of {} synthetic cubes: {:.3} s; random baseline {base:?}", a.n, secs);
        assert!(a.n >= 1600);
        assert!(a.contacts.z > 5.0 && a.contacts.z < 8.0, "Z = {}", a.contacts.z);
        assert!(a.contacts.z_ff > 0.5, "Z_ff = {}", a.contacts.z_ff);
        assert!(a.clusters.largest > 10);
        let nem = a.nematic.as_ref().unwrap();
        let base = nem.baseline.as_ref().unwrap();
        // half the grains aligned: well above the random baseline
        assert!(nem.order.s2 > base.s2_mean + 5.0 * base.s2_std);
        // a lattice: g has its first peak near r = 1.02 (spacing) / R_min = 1
        let k = a.rdf.g.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).unwrap().0;
        assert!((a.rdf.r[k] - 1.02).abs() < 0.1, "peak at {}", a.rdf.r[k]);
        assert!(a.translational_order.t > 0.3);
        assert!((a.strain.as_ref().unwrap().eps_v - (1.0 / 0.999f64.powi(3) - 1.0)).abs() < 1e-12);
    }

    #[test]
    fn analysis_is_deterministic_and_serialises() {
        let (g, snap) = synthetic::cube_snapshot(200, 3);
        let a = analysis::analyze(&g, &snap, &Settings::default()).unwrap();
        let b = analysis::analyze(&g, &snap, &Settings::default()).unwrap();
        assert_eq!(a, b);
        let text = serde_json::to_string(&a).unwrap();
        // serde_json's float parsing may differ in the last bit, so compare the integers
        let back: analysis::Analysis = serde_json::from_str(&text).unwrap();
        assert_eq!(back.contacts.n_face_face, a.contacts.n_face_face);
        assert_eq!(back.clusters.clusters, a.clusters.clusters);
        assert_eq!(back.rdf.counts, a.rdf.counts);
        for key in ["\"translational_order\"", "\"t_literal\"", "\"z_ff\"", "\"z_no_rattlers\"", "\"s2_prime\"", "\"winding_rank\""] {
            assert!(text.contains(key), "{key} missing");
        }
    }
}
