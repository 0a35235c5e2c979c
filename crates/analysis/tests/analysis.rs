//! End-to-end checks of the analysis on real geometry (geom's overlap kernel through
//! packing::evaluate) and on the synthetic benchmark packing.

use analysis::{adapt, contacts::GrainGeometry, synthetic, Settings};
use nalgebra::{UnitQuaternion, Vector3};

fn packing_of(
    kind: geom::ShapeKind,
    l: f64,
    s: Vec<Vector3<f64>>,
    q: Vec<UnitQuaternion<f64>>,
) -> packing::Packing {
    let shape = geom::Shape::new(kind).unwrap();
    packing::Packing::new(shape, cell::Cell::cubic(l), s, q).unwrap()
}

mod real_geometry {
    use super::*;

    #[test]
    fn tilted_cubes_give_their_tilt_as_theta_ff() {
        // Two unit cubes overlapping face to face along x, B turned about z by α (and a
        // second case about y); the faces bounding I give θ_ff = α exactly.
        for (axis, alpha_deg) in
            [(Vector3::z_axis(), 0.4), (Vector3::z_axis(), 2.5), (Vector3::y_axis(), 7.0)]
        {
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
        let perp = n0
            .cross(&Vector3::x())
            .try_normalize(1e-9)
            .unwrap_or_else(|| n0.cross(&Vector3::y()).normalize());
        let flip = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(perp),
            std::f64::consts::PI,
        );
        for (f, overlaps) in [(1.0 - 1e-6, true), (1.0 + 1e-6, false)] {
            let l = 8.0;
            let s = vec![
                Vector3::new(0.5, 0.5, 0.5),
                Vector3::new(0.5, 0.5, 0.5) + n0 * (geo.r_min * f / l),
            ];
            let p = packing_of(
                geom::ShapeKind::Tetrahedron,
                l,
                s,
                vec![UnitQuaternion::identity(), flip],
            );
            let ev = packing::evaluate(&p).unwrap();
            assert_eq!(ev.n_contacts == 1, overlaps, "f = {f}");
        }
    }

    /// Pins R_min across the switch of the inradius face in the octahedral family. With a = 1
    /// the {100} planes sit at d_100 = 1 and the {111} planes at d_111 = (2s + 1)/√3, scaled
    /// by V(s)^(-1/3) with V(s) = 4/3 (2s+1)³ - 32 s³ (s <= 1/2) or 8 - 32/3 (1-s)³ (the shape
    /// module's closed form): the {111} faces set the inradius below s = (√3 - 1)/2 ≈ 0.366,
    /// the {100} faces above. Two identically oriented grains (centrally symmetric, so B's
    /// face opposite to A's is parallel to it) placed along a face normal u touch face to face
    /// at 2 d_u: they overlap at 2 d_u (1 - 1e-6) and not at 2 d_u (1 + 1e-6), for u a {111}
    /// and a {100} normal; R_min equals the smaller, the {111} one at s = 0.25 and the {100}
    /// one at s = 0.75.
    #[test]
    fn r_min_of_the_octahedral_family_switches_faces() {
        for (s, inradius_is_111) in [(0.25f64, true), (0.75, false)] {
            let shape = geom::Shape::new(geom::ShapeKind::Octahedral { s }).unwrap();
            let geo = GrainGeometry::from_shape(&shape);
            let v = if s <= 0.5 {
                4.0 / 3.0 * (2.0 * s + 1.0).powi(3) - 32.0 * s.powi(3)
            } else {
                8.0 - 32.0 / 3.0 * (1.0 - s).powi(3)
            };
            let lambda = v.cbrt().recip();
            let (d100, d111) = (lambda, lambda * (2.0 * s + 1.0) / 3f64.sqrt());
            assert_eq!(d111 < d100, inradius_is_111, "s = {s}");
            assert!(
                (geo.r_min - 2.0 * d100.min(d111)).abs() < 1e-12,
                "s = {s}: R_min = {} vs {}",
                geo.r_min,
                2.0 * d100.min(d111)
            );
            let u111 = Vector3::new(1.0, 1.0, 1.0).normalize();
            for (u, d) in [(u111, d111), (Vector3::x(), d100)] {
                for (f, overlaps) in [(1.0 - 1e-6, true), (1.0 + 1e-6, false)] {
                    let l = 8.0;
                    let c = Vector3::new(0.5, 0.5, 0.5);
                    let p = packing_of(
                        geom::ShapeKind::Octahedral { s },
                        l,
                        vec![c, c + u * (2.0 * d * f / l)],
                        vec![UnitQuaternion::identity(); 2],
                    );
                    let ev = packing::evaluate(&p).unwrap();
                    assert_eq!(ev.n_contacts == 1, overlaps, "s = {s}, u = {u:?}, f = {f}");
                }
            }
        }
    }
}

mod clusters_from_kernel_contacts {
    use super::*;
    use nalgebra::{Matrix3, Rotation3};

    /// Unit cubes aligned with the axes of the lattice-vector matrix `h` (columns, any
    /// right-handed frame) at Cartesian offsets `r` (in that frame) from a common point: the
    /// packing uses h~ = R h, so positions keep s = h^-1 r and the cubes are turned by R.
    fn aligned_cubes(h: Matrix3<f64>, r: &[Vector3<f64>]) -> packing::Packing {
        let (cell, rot) = cell::Cell::from_lattice_vectors_with_rotation(h).unwrap();
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
        let h_inv = h.try_inverse().unwrap();
        let origin = Vector3::new(0.13, 0.29, 0.41);
        let s = r.iter().map(|x| origin + h_inv * x).collect();
        let shape = geom::Shape::new(geom::ShapeKind::Cube).unwrap();
        packing::Packing::new(shape, cell, s, vec![q; r.len()]).unwrap()
    }

    /// Analysis of `p` plus a check of the image convention the clusters rely on: every
    /// contact (i, j, n) of the snapshot joins grain i to grain j's image at s_j + n, so
    /// |h~ (s_j + n - s_i)| is one of the separations `expect` (the overlapping pairs' spacings).
    fn analyse(p: &packing::Packing, expect: &[f64]) -> analysis::Analysis {
        let ev = packing::evaluate(p).unwrap();
        let snap = adapt::snapshot(p, &ev, None);
        for c in &snap.contacts {
            let n = Vector3::new(c.shift[0] as f64, c.shift[1] as f64, c.shift[2] as f64);
            let d = (snap.h * (snap.s[c.j] + n - snap.s[c.i])).norm();
            assert!(expect.iter().any(|e| (d - e).abs() < 1e-9), "contact {c:?} at separation {d}");
        }
        analysis::analyze(&GrainGeometry::from_shape(&p.shape), &snap, &Settings::default())
            .unwrap()
    }

    /// Pins percolation from real overlaps (geom kernel via packing::evaluate and the adapter).
    /// Three aligned unit cubes 0.97 apart along x in a cell 2.91 long in x (4 in y, z): each
    /// overlaps its neighbours by 0.03 face to face (θ_ff = 0), the third touches the first's
    /// image one cell over, so the face-face cluster is a ring around a_0: basis (1,0,0). In a
    /// cell 3.2 long the last gap is 1.26, no ring: 2 contacts, rank 0.
    #[test]
    fn chain_of_cubes_winds_along_a0() {
        let r: Vec<_> = (0..3).map(|k| Vector3::new(0.97 * k as f64, 0.0, 0.0)).collect();
        let a = analyse(
            &aligned_cubes(Matrix3::from_diagonal(&Vector3::new(2.91, 4.0, 4.0)), &r),
            &[0.97],
        );
        assert_eq!((a.contacts.n_contacts, a.contacts.n_face_face), (3, 3));
        assert_eq!(a.clusters.clusters.len(), 1);
        let cl = &a.clusters.clusters[0];
        assert_eq!((cl.size, cl.n_edges, cl.winding_rank), (3, 3, 1));
        assert_eq!(cl.winding_basis, vec![[1, 0, 0]]);
        assert_eq!(cl.percolates_along, [true, false, false]);
        let a = analyse(
            &aligned_cubes(Matrix3::from_diagonal(&Vector3::new(3.2, 4.0, 4.0)), &r),
            &[0.97],
        );
        assert_eq!(
            (a.contacts.n_face_face, a.clusters.clusters[0].size, a.clusters.max_winding_rank),
            (2, 3, 0)
        );
    }

    /// Pins the lattice shift from packing to clusters in a sheared cell. Lattice vectors
    /// a_0 = (1.455, -3.2, 0), a_1 = (1.455, 3.2, 0), a_2 = (0, 0, 4): a_0 + a_1 = (2.91, 0, 0),
    /// and every other short lattice vector has |y| >= 3.2 or |z| >= 4, so the same chain
    /// along x has exactly the 3 contacts (|dx| < 1 needs the image shift n_0 = n_1) and winds
    /// along a_0 + a_1 only: basis (1,1,0), along a_0 and a_1. A shift counted in Cartesian
    /// cell lengths instead of lattice vectors would give (1,0,0). (A global sign flip of
    /// every shift maps the winding lattice onto itself, so the sign is pinned by the
    /// separation check in `analyse` instead.)
    #[test]
    fn chain_in_a_sheared_cell_winds_along_a0_plus_a1() {
        let h = Matrix3::new(1.455, 1.455, 0.0, -3.2, 3.2, 0.0, 0.0, 0.0, 4.0);
        assert!(h.determinant() > 0.0);
        let r: Vec<_> = (0..3).map(|k| Vector3::new(0.97 * k as f64, 0.0, 0.0)).collect();
        let a = analyse(&aligned_cubes(h, &r), &[0.97]);
        assert_eq!((a.contacts.n_contacts, a.contacts.n_face_face), (3, 3));
        let cl = &a.clusters.clusters[0];
        assert_eq!((cl.size, cl.n_edges, cl.winding_rank), (3, 3, 1));
        assert_eq!(cl.winding_basis, vec![[1, 1, 0]]);
        assert_eq!(cl.percolates_along, [true, true, false]);
    }

    /// Pins rank 2 from real overlaps: a 3 x 3 square sheet of aligned cubes at spacing 0.97 in
    /// a cell 2.91 x 2.91 x 4. Any two distinct cubes have exactly one image within |dx|, |dy|
    /// < 1 (offsets 0 or ±0.97 per axis), so all C(9, 2) = 36 pairs overlap: 18 face to face
    /// along x or y (0.03 x 1 x 1) and 18 diagonal (0.03 x 0.03 x 1), all bounded by parallel
    /// opposed faces (θ_ff = 0). One cluster of 9 with 36 edges, a layer: basis (1,0,0),
    /// (0,1,0).
    #[test]
    fn square_sheet_of_cubes_is_a_layer() {
        let mut r = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                r.push(Vector3::new(0.97 * i as f64, 0.97 * j as f64, 0.0));
            }
        }
        let a = analyse(
            &aligned_cubes(Matrix3::from_diagonal(&Vector3::new(2.91, 2.91, 4.0)), &r),
            &[0.97, 0.97 * 2f64.sqrt()],
        );
        assert_eq!((a.contacts.n_contacts, a.contacts.n_face_face), (36, 36));
        assert_eq!(a.clusters.clusters.len(), 1);
        let cl = &a.clusters.clusters[0];
        assert_eq!((cl.size, cl.n_edges, cl.winding_rank), (9, 36, 2));
        assert_eq!(cl.winding_basis, vec![[1, 0, 0], [0, 1, 0]]);
        assert_eq!(cl.percolates_along, [true, true, false]);
    }
}

mod synthetic_packing {
    use super::*;

    #[test]
    fn full_analysis_of_1600_cubes() {
        let (secs, a) = synthetic::bench_analysis(1600, 7);
        let a = a.unwrap();
        let base = a.nematic.as_ref().unwrap().baseline.as_ref().unwrap();
        eprintln!(
            "full analysis of {} synthetic cubes: {:.3} s; random baseline {base:?}",
            a.n, secs
        );
        assert!(a.n >= 1600);
        assert!(a.contacts.z > 5.0 && a.contacts.z < 8.0, "Z = {}", a.contacts.z);
        assert!(a.contacts.z_ff > 0.5, "Z_ff = {}", a.contacts.z_ff);
        assert!(a.clusters.largest > 10);
        let nematic = a.nematic.as_ref().unwrap();
        let base = nematic.baseline.as_ref().unwrap();
        // half the grains aligned: well above the random baseline
        assert!(nematic.order.s2 > base.s2_mean + 5.0 * base.s2_std);
        // a lattice: g has its first peak near r = 1.02 (spacing) / R_min = 1
        let k = a.rdf.g.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).unwrap().0;
        assert!((a.rdf.r[k] - 1.02).abs() < 0.1, "peak at {}", a.rdf.r[k]);
        assert!(a.translational_order.t > 0.3);
        assert!((a.strain.as_ref().unwrap().eps_v - (1.0 / 0.999f64.powi(3) - 1.0)).abs() < 1e-12);
    }

    /// Pins the exact contact numbers of the synthetic 1600-cube packing (deterministic: fixed
    /// seed) against a recount from the snapshot's positions and orientations alone, by the
    /// construction `synthetic` documents: a contact for every pair of centroids closer than
    /// 1.15 (brute force, minimum image: the cell edge 12 × 1.02 is over twice the cutoff, so a
    /// pair has at most one image in range and no grain reaches its own), the bounding face of
    /// each grain the one whose lab normal is closest to the branch vector toward the other,
    /// θ_ff the angle between one normal and minus the other (by acos here), face-face below 1°.
    /// Rattlers: the non-rattlers are the 4-core of the contact graph (unique whatever the
    /// removal order), found here by removing every grain with fewer than 4 remaining contacts
    /// at once, sweep after sweep, until none is left to remove.
    #[test]
    fn synthetic_contact_numbers_match_a_recount() {
        let (geo, snap) = synthetic::cube_snapshot(1600, 7);
        let n = snap.s.len();
        let l = 12.0 * 1.02;
        assert_eq!(n, 1600);
        assert!((snap.h - nalgebra::Matrix3::identity() * l).norm() < 1e-12);
        let mut pairs = Vec::new();
        let mut n_ff = 0;
        let mut closest_to_threshold = f64::INFINITY;
        for i in 0..n {
            for j in i + 1..n {
                let d = snap.s[j] - snap.s[i];
                let branch = (d - d.map(f64::round)) * l;
                if branch.norm() >= 1.15 {
                    continue;
                }
                pairs.push((i, j));
                let face = |q: &UnitQuaternion<f64>, dir: &Vector3<f64>| {
                    geo.face_normals
                        .iter()
                        .map(|nf| q * nf)
                        .max_by(|a, b| a.dot(dir).total_cmp(&b.dot(dir)))
                        .unwrap()
                };
                let (na, nb) = (face(&snap.q[i], &branch), face(&snap.q[j], &-branch));
                let theta = (-na.dot(&nb)).clamp(-1.0, 1.0).acos().to_degrees();
                closest_to_threshold = closest_to_threshold.min((theta - 1.0).abs());
                n_ff += usize::from(theta < 1.0);
            }
        }
        assert!(
            closest_to_threshold > 1e-9,
            "a θ_ff within {closest_to_threshold}° of 1°: the count would hang on rounding"
        );
        let mut kept = vec![true; n];
        loop {
            let mut deg = vec![0usize; n];
            for &(i, j) in &pairs {
                if kept[i] && kept[j] {
                    deg[i] += 1;
                    deg[j] += 1;
                }
            }
            let drop: Vec<usize> = (0..n).filter(|&i| kept[i] && deg[i] < 4).collect();
            if drop.is_empty() {
                break;
            }
            drop.iter().for_each(|&i| kept[i] = false);
        }
        let n_kept = kept.iter().filter(|&&k| k).count();
        let c_kept = pairs.iter().filter(|(i, j)| kept[*i] && kept[*j]).count();
        let set = Settings {
            nematic: analysis::nematic::NematicSettings { baseline_draws: 0, ..Default::default() },
            ..Default::default()
        };
        let a = analysis::analyze(&geo, &snap, &set).unwrap();
        let c = &a.contacts;
        eprintln!(
            "synthetic 1600: N_c = {}, N_ff = {n_ff}, rattlers = {}, N_c' = {c_kept}",
            pairs.len(),
            n - n_kept
        );
        assert_eq!(c.n_contacts, pairs.len());
        assert_eq!(c.z, 2.0 * pairs.len() as f64 / n as f64);
        assert_eq!(c.n_face_face, n_ff);
        assert_eq!(c.z_ff, 2.0 * n_ff as f64 / n as f64);
        assert_eq!(c.n_rattlers, n - n_kept);
        assert_eq!(c.rattler.iter().map(|r| !r).collect::<Vec<_>>(), kept);
        assert_eq!(c.z_no_rattlers, 2.0 * c_kept as f64 / n_kept as f64);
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
        for key in [
            "\"translational_order\"",
            "\"t_literal\"",
            "\"z_ff\"",
            "\"z_no_rattlers\"",
            "\"s2_prime\"",
            "\"winding_rank\"",
        ] {
            assert!(text.contains(key), "{key} missing");
        }
    }
}
