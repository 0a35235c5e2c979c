//! Contacts: the face-face alignment angle θ_ff, face-face contacts, contact numbers and rattlers.
//!
//! A [`ContactGeometry`] is one overlapping pair (i, j, n): grain i at `s_i` and the image of
//! grain j at `s_j + n` (n the integer lattice shift), with the masks of the faces of each grain
//! that bound the intersection polyhedron I (docs/design.md §3.3, `geom::Overlap::faces_a/faces_b`).
//!
//! θ_ff = min over face pairs (f of A, f' of B, both bounding I) of the angle between the
//! outward normals n_f and -n_f' (lab frame), in degrees; 0 for perfectly opposed faces. It is
//! computed as atan2(|n_f x m|, n_f · m) with m = -n_f', accurate near 0 where acos is not.
//! A contact is face-face when θ_ff < [`ContactSettings::face_face_deg`] (default 1°, the
//! paper's). Z_ff = 2 N_ff / N over all grains.
//!
//! Rattlers. A frictionless grain held by repulsive contact forces needs those forces to span
//! space positively to balance any load, which takes at least d + 1 = 4 contacts in 3D; with
//! fewer it is either force-free or held only in a degenerate (coplanar, unstable) arrangement.
//! This holds for non-spherical grains too: an overlap-volume contact transmits one force (along
//! its area vector) and a torque, so torque balance adds conditions but cannot replace a missing
//! force direction. Rule: a grain is a rattler when it has fewer than
//! [`ContactSettings::rattler_min_contacts`] (default 4) contacts with non-rattlers; rattlers are
//! removed iteratively (removing one can make a neighbour a rattler) until none is left to
//! remove. A contact with the grain's own image counts twice for that grain (it touches two
//! images of itself). Z without rattlers = 2 N_c' / N' over the N' remaining grains and the N_c'
//! contacts among them.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// One overlapping pair, as produced by the packing's contact evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGeometry {
    /// Grain A.
    pub i: usize,
    /// Grain B (an image of it).
    pub j: usize,
    /// Lattice shift n: B is grain j at fractional position `s_j + n`.
    pub shift: [i32; 3],
    /// Bit f set when face f of A (index into the shape's faces) bounds the intersection.
    pub faces_a: u64,
    /// Bit f set when face f of B bounds the intersection.
    pub faces_b: u64,
    /// Overlap volume V_ab (unit V_p).
    pub volume: f64,
}

/// What the analysis needs to know about the (single) grain shape of a packing.
#[derive(Clone, Debug, PartialEq)]
pub struct GrainGeometry {
    /// Shape name, for reports.
    pub name: String,
    /// Outward unit normal of each face, body frame (index = face index of the contact masks);
    /// empty for spheres.
    pub face_normals: Vec<Vector3<f64>>,
    /// The three {100} axes, body frame, for cubic-symmetry shapes; `None` otherwise.
    pub axes_100: Option<[Vector3<f64>; 3]>,
    /// R_min: minimum centroid separation of two touching grains (length unit V_p^(1/3)). For a
    /// convex body it is at least h_A(u) + h_B(-u) >= 2 × inradius along the separating
    /// direction u, with equality face to face (tetrahedra, cubes, ...) or for spheres: so
    /// 2 × inradius for every shape here.
    pub r_min: f64,
}

impl GrainGeometry {
    /// The geometry of a `geom::Shape`: its face normals (face index as in the overlap's
    /// masks), {100} axes and R_min = `Shape::min_contact_separation` (2 × inradius).
    pub fn from_shape(shape: &geom::Shape) -> Self {
        GrainGeometry {
            name: shape_name(shape),
            face_normals: shape.planes().iter().map(|pl| pl.n.normalize()).collect(),
            axes_100: shape.axes_100(),
            r_min: shape.min_contact_separation(),
        }
    }
}

fn shape_name(shape: &geom::Shape) -> String {
    match shape.s() {
        Some(s) => format!("{}(s={s})", shape.name()),
        None => shape.name().to_string(),
    }
}

/// Contact classification settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactSettings {
    /// Face-face threshold: a contact is face-face when θ_ff < this (degrees). Default 1.
    pub face_face_deg: f64,
    /// A pair counts as a contact when V_ab > this (unit V_p, absolute). Default 0: every
    /// overlap the evaluation reports.
    pub min_volume: f64,
    /// A grain with fewer contacts than this (among non-rattlers) is a rattler. Default 4 = d+1.
    pub rattler_min_contacts: usize,
}

impl Default for ContactSettings {
    fn default() -> Self {
        ContactSettings { face_face_deg: 1.0, min_volume: 0.0, rattler_min_contacts: 4 }
    }
}

/// Contact numbers and face-face statistics of a packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    /// Number of grains N.
    pub n_grains: usize,
    /// Number of contacts N_c (pairs with V_ab above the threshold).
    pub n_contacts: usize,
    /// Mean contact number Z = 2 N_c / N.
    pub z: f64,
    /// Number of rattlers (iterative rule of the module doc).
    pub n_rattlers: usize,
    /// Z = 2 N_c' / N' without rattlers (0 when every grain is a rattler).
    pub z_no_rattlers: f64,
    /// Number of face-face contacts N_ff (θ_ff below the threshold).
    pub n_face_face: usize,
    /// Z_ff = 2 N_ff / N.
    pub z_ff: f64,
    /// The threshold used (degrees).
    pub face_face_deg: f64,
    /// θ_ff of every input contact in input order (degrees); `None` for contacts below the
    /// volume threshold or of shapes without faces.
    pub theta_ff_deg: Vec<Option<f64>>,
    /// Per grain: whether it is a rattler.
    pub rattler: Vec<bool>,
}

/// θ_ff (degrees) of a contact between A (orientation `qa`, body->lab) and B (`qb`): the
/// smallest angle between n_f and -n_f' over faces f of A in `faces_a` and f' of B in `faces_b`.
/// `None` when either mask is empty.
pub fn theta_ff(
    normals: &[Vector3<f64>],
    qa: &UnitQuaternion<f64>,
    qb: &UnitQuaternion<f64>,
    faces_a: u64,
    faces_b: u64,
) -> Option<f64> {
    let mut nb: [Vector3<f64>; 64] = [Vector3::zeros(); 64];
    let mut m = 0;
    for (f, n) in normals.iter().enumerate().take(64) {
        if faces_b >> f & 1 == 1 {
            nb[m] = -(qb * n);
            m += 1;
        }
    }
    let mut best = f64::INFINITY;
    for (f, n) in normals.iter().enumerate().take(64) {
        if faces_a >> f & 1 == 1 {
            let na = qa * n;
            for b in &nb[..m] {
                let ang = na.cross(b).norm().atan2(na.dot(b));
                best = best.min(ang);
            }
        }
    }
    best.is_finite().then(|| best.to_degrees())
}

/// Check a contact list against N grains and the shape's face count.
pub(crate) fn check_contacts(contacts: &[ContactGeometry], n: usize, n_faces: usize) -> Result<()> {
    let allowed = if n_faces >= 64 { u64::MAX } else { (1u64 << n_faces) - 1 };
    for (k, c) in contacts.iter().enumerate() {
        for g in [c.i, c.j] {
            if g >= n {
                return Err(AnalysisError::GrainIndex { contact: k, grain: g, n });
            }
        }
        for mask in [c.faces_a, c.faces_b] {
            if mask & !allowed != 0 {
                return Err(AnalysisError::FaceMask { contact: k, mask, n_faces });
            }
        }
        if !c.volume.is_finite() {
            return Err(AnalysisError::NonFinite { what: "contact volume", index: k });
        }
        if c.i == c.j && c.shift == [0, 0, 0] {
            return Err(AnalysisError::Setting {
                name: "contacts",
                reason: format!("contact {k} joins grain {} to itself without an image shift", c.i),
            });
        }
    }
    Ok(())
}

/// Iteratively remove grains with fewer than `min_contacts` contacts among the remaining ones;
/// returns the rattler flags. Contacts are (i, j) grain pairs; i = j (own image) counts twice.
pub fn rattlers(n: usize, pairs: &[(usize, usize)], min_contacts: usize) -> Vec<bool> {
    let mut deg = vec![0usize; n];
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in pairs {
        deg[i] += 1;
        deg[j] += 1;
        adj[i].push(j);
        if i != j {
            adj[j].push(i);
        } else {
            adj[i].push(i);
        }
    }
    let mut removed = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&i| deg[i] < min_contacts).collect();
    for &i in &stack {
        removed[i] = true;
    }
    while let Some(r) = stack.pop() {
        for &k in &adj[r] {
            if k == r {
                continue;
            }
            deg[k] -= 1;
            if !removed[k] && deg[k] < min_contacts {
                removed[k] = true;
                stack.push(k);
            }
        }
    }
    removed
}

/// θ_ff, face-face contacts, Z and Z without rattlers.
pub fn contact_stats(
    geometry: &GrainGeometry,
    q: &[UnitQuaternion<f64>],
    contacts: &[ContactGeometry],
    settings: &ContactSettings,
) -> Result<ContactStats> {
    if !(settings.face_face_deg.is_finite() && settings.face_face_deg >= 0.0) {
        return Err(AnalysisError::Setting {
            name: "contacts.face_face_deg",
            reason: "must be finite and >= 0".into(),
        });
    }
    let n = q.len();
    check_contacts(contacts, n, geometry.face_normals.len())?;
    let mut theta = Vec::with_capacity(contacts.len());
    let mut pairs = Vec::with_capacity(contacts.len());
    let mut n_ff = 0;
    for c in contacts {
        if c.volume <= settings.min_volume {
            theta.push(None);
            continue;
        }
        pairs.push((c.i, c.j));
        let t = theta_ff(&geometry.face_normals, &q[c.i], &q[c.j], c.faces_a, c.faces_b);
        if matches!(t, Some(t) if t < settings.face_face_deg) {
            n_ff += 1;
        }
        theta.push(t);
    }
    let rattler = rattlers(n, &pairs, settings.rattler_min_contacts);
    let n_rattlers = rattler.iter().filter(|&&r| r).count();
    let kept = pairs.iter().filter(|(i, j)| !rattler[*i] && !rattler[*j]).count();
    let per = |num: usize, den: usize| if den == 0 { 0.0 } else { 2.0 * num as f64 / den as f64 };
    Ok(ContactStats {
        n_grains: n,
        n_contacts: pairs.len(),
        z: per(pairs.len(), n),
        n_rattlers,
        z_no_rattlers: per(kept, n - n_rattlers),
        n_face_face: n_ff,
        z_ff: per(n_ff, n),
        face_face_deg: settings.face_face_deg,
        theta_ff_deg: theta,
        rattler,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::uniform_rotations;

    fn cube_normals() -> Vec<Vector3<f64>> {
        vec![Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y(), Vector3::z(), -Vector3::z()]
    }

    #[test]
    fn two_cubes_tilted_by_known_angles() {
        let n = cube_normals();
        // A's +x face against B's -x face; B tilted about z by α: θ_ff = α.
        for alpha_deg in [0.0, 0.3, 1.7, 12.0, 40.0] {
            let qa = UnitQuaternion::identity();
            let qb =
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), f64::to_radians(alpha_deg));
            let t = theta_ff(&n, &qa, &qb, 1 << 0, 1 << 1).unwrap();
            assert!((t - alpha_deg).abs() < 1e-10, "{t} vs {alpha_deg}");
        }
        // A compound tilt: B rotated by β about y then γ about z; the angle between +x and the
        // rotated -x normal's opposite is acos(cos β cos γ).
        let (b, g) = (f64::to_radians(3.0), f64::to_radians(4.0));
        let qb = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), g)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b);
        let t = theta_ff(&n, &UnitQuaternion::identity(), &qb, 1, 2).unwrap();
        assert!((t - (b.cos() * g.cos()).acos().to_degrees()).abs() < 1e-9);
        // More bounding faces: the minimum is taken. With A's +y and B's -y faces too, that
        // pair is off by γ = 4° only (the y-rotation leaves B's y axis alone), below the 5° of
        // the x faces.
        assert!(t > 4.9);
        let t2 = theta_ff(&n, &UnitQuaternion::identity(), &qb, 1 | 4, 2 | 8).unwrap();
        assert!((t2 - 4.0).abs() < 1e-12);
        // Tiny angles are resolved (atan2, not acos).
        let qb = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1e-9);
        let t = theta_ff(&n, &UnitQuaternion::identity(), &qb, 1, 2).unwrap();
        assert!((t - 1e-9f64.to_degrees()).abs() < 1e-18);
        assert_eq!(theta_ff(&n, &qb, &qb, 0, 2), None);
    }

    #[test]
    fn random_orientations_follow_the_small_angle_law() {
        // Two independent uniformly oriented cubes, every face bounding I. The 36 face pairs
        // make 9 axis pairs (u_a of A, v_b of B); an axis pair gives θ < t when u ∥ ±v within t,
        // probability exactly 1 - cos t (each sign (1 - cos t)/2). So E[#events] = 9 (1 - cos t).
        // Events coincide when one axis pair aligns and the in-plane rotation φ of the other
        // axes is within t of a multiple of 90° (probability c = 4t/π given the first): then 3
        // events hold at once, so P(θ_ff < t) = 9 (1 - cos t)(1 - 2c/3) to first order in t —
        // the small-angle law P ∝ t², density ∝ θ.
        let n = cube_normals();
        let draws = 100_000;
        let qs = uniform_rotations(2 * draws, 3);
        let th: Vec<f64> = (0..draws)
            .map(|k| theta_ff(&n, &qs[2 * k], &qs[2 * k + 1], 0b111111, 0b111111).unwrap())
            .collect();
        for t_deg in [1.0f64, 2.0, 3.0] {
            let t = t_deg.to_radians();
            let below = th.iter().filter(|&&x| x < t_deg).count() as f64;
            let c = 4.0 * t / std::f64::consts::PI;
            let expect = 9.0 * (1.0 - t.cos()) * (1.0 - 2.0 * c / 3.0) * draws as f64;
            assert!(
                (below - expect).abs() < 4.0 * expect.sqrt(),
                "t = {t_deg}°: {below} vs {expect}"
            );
        }
    }

    #[test]
    fn rattlers_are_removed_iteratively() {
        // A tetrahedral core 0..4 (each with 3 core contacts) plus grain 4 touching all four:
        // core grains have 4 contacts, grain 4 has 4. Grain 5 hangs on 4 by one contact and
        // grain 6 touches 5 and 0..2: 6 has 4 contacts but 5 is a rattler, so 6 becomes one.
        let mut pairs = vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        pairs.extend([(4, 0), (4, 1), (4, 2), (4, 3)]);
        pairs.extend([(5, 4), (6, 5), (6, 0), (6, 1), (6, 2)]);
        let r = rattlers(7, &pairs, 4);
        assert_eq!(r, vec![false, false, false, false, false, true, true]);
        // own-image contact counts twice
        let r = rattlers(1, &[(0, 0), (0, 0)], 4);
        assert_eq!(r, vec![false]);
    }

    /// Pins Z without rattlers where it is neither 0 nor Z, counted by hand. Seven cubes: a
    /// tetrahedral core 0..3 (6 contacts), grain 4 touching all four (4), grain 0 touching its
    /// own image once (1, counting twice for grain 0), grain 5 hanging on 4 (1), grain 6
    /// touching 5, 0, 1, 2 (4), and a zero-volume pair 6-3 that is no contact (if it counted,
    /// 6 would keep 4 contacts after 5 goes and stay). N_c = 16, Z = 32/7. Rattlers: 5 (two
    /// contacts, with 4 and 6), then 6 (three left), N' = 5; the contacts among the rest are
    /// the core's 6, grain 4's 4 and the own-image one, N_c' = 11, Z' = 22/5 (not
    /// 2 N_c'/N = 22/7 nor 2 N_c/N' = 32/5).
    #[test]
    fn z_without_rattlers_by_hand() {
        let geo = GrainGeometry {
            name: "cube".into(),
            face_normals: cube_normals(),
            axes_100: None,
            r_min: 1.0,
        };
        let q = vec![UnitQuaternion::identity(); 7];
        let c = |i, j, shift, v| ContactGeometry { i, j, shift, faces_a: 1, faces_b: 2, volume: v };
        let mut contacts = Vec::new();
        for (i, j) in [
            (0, 1),
            (0, 2),
            (0, 3),
            (1, 2),
            (1, 3),
            (2, 3),
            (4, 0),
            (4, 1),
            (4, 2),
            (4, 3),
            (5, 4),
            (6, 5),
            (6, 0),
            (6, 1),
            (6, 2),
        ] {
            contacts.push(c(i, j, [0, 0, 0], 1e-3));
        }
        contacts.push(c(0, 0, [1, 0, 0], 2e-3));
        contacts.push(c(6, 3, [0, 0, 0], 0.0));
        let stats = contact_stats(&geo, &q, &contacts, &ContactSettings::default()).unwrap();
        assert_eq!(stats.n_contacts, 16);
        assert!((stats.z - 32.0 / 7.0).abs() < 1e-15, "Z = {}", stats.z);
        assert_eq!(stats.rattler, vec![false, false, false, false, false, true, true]);
        assert_eq!(stats.n_rattlers, 2);
        assert!((stats.z_no_rattlers - 22.0 / 5.0).abs() < 1e-15, "Z' = {}", stats.z_no_rattlers);
        // A volume threshold of 1.5e-3 keeps only the own-image contact (2e-3): grain 0 then
        // has 2 < 4 contacts, so every grain is a rattler and Z' = 0.
        let high = ContactSettings { min_volume: 1.5e-3, ..Default::default() };
        let stats = contact_stats(&geo, &q, &contacts, &high).unwrap();
        assert_eq!((stats.n_contacts, stats.n_rattlers, stats.z_no_rattlers), (1, 7, 0.0));
        assert!((stats.z - 2.0 / 7.0).abs() < 1e-15);
        // With the threshold at 3 instead of 4, grain 6 keeps 0, 1, 2 after 5 goes (5 still has
        // only 1): N' = 6, N_c' = 11 + 3 = 14, Z' = 28/6.
        let three = ContactSettings { rattler_min_contacts: 3, ..Default::default() };
        let stats = contact_stats(&geo, &q, &contacts, &three).unwrap();
        assert_eq!(stats.n_rattlers, 1);
        assert!((stats.z_no_rattlers - 28.0 / 6.0).abs() < 1e-15, "Z' = {}", stats.z_no_rattlers);
    }

    #[test]
    fn stats_of_a_small_contact_list() {
        let geo = GrainGeometry {
            name: "cube".into(),
            face_normals: cube_normals(),
            axes_100: None,
            r_min: 1.0,
        };
        let q = [UnitQuaternion::identity(); 3];
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5f64.to_radians());
        let q = vec![q[0], tilt, UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3)];
        let c = |i, j, fa, fb, v| ContactGeometry {
            i,
            j,
            shift: [0, 0, 0],
            faces_a: fa,
            faces_b: fb,
            volume: v,
        };
        let contacts = vec![c(0, 1, 1, 2, 1e-3), c(1, 2, 1, 2, 1e-3), c(0, 2, 4, 8, 0.0)];
        let stats = contact_stats(&geo, &q, &contacts, &ContactSettings::default()).unwrap();
        assert_eq!(stats.n_contacts, 2);
        assert_eq!(stats.n_face_face, 1);
        assert!((stats.z_ff - 2.0 / 3.0).abs() < 1e-15 && (stats.z - 4.0 / 3.0).abs() < 1e-15);
        assert!((stats.theta_ff_deg[0].unwrap() - 0.5).abs() < 1e-10);
        assert_eq!(stats.theta_ff_deg[2], None);
        assert_eq!(stats.n_rattlers, 3);
        assert_eq!(stats.z_no_rattlers, 0.0);
        let bad = vec![c(0, 7, 1, 2, 1.0)];
        assert!(matches!(
            contact_stats(&geo, &q, &bad, &ContactSettings::default()),
            Err(AnalysisError::GrainIndex { .. })
        ));
        let bad = vec![c(0, 1, 1 << 6, 2, 1.0)];
        assert!(matches!(
            contact_stats(&geo, &q, &bad, &ContactSettings::default()),
            Err(AnalysisError::FaceMask { .. })
        ));
    }
}
