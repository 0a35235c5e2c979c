//! Convex polyhedra in their body frame, built from half-spaces.
//!
//! A [`Polyhedron`] is the intersection of half-spaces `n_f · x <= d_f` (one [`Plane`] per
//! face, `n_f` the outward unit normal, `d_f > 0` the distance of the face from the body
//! origin). The body origin is the centroid: constructors translate the shape so that it is.
//! Lengths are in whatever unit the planes were given in; the shapes of [`crate::shape`] are
//! scaled to unit volume, so their lengths are in `V_p^(1/3)`.

use nalgebra::{Matrix3, Vector3};

use crate::GeomError;

/// Relative tolerance, in units of the polyhedron's largest plane offset, used when the
/// vertices of a polyhedron are enumerated from its planes (a point is "on" a plane when its
/// signed distance is below `PLANE_TOL * d_max`). Construction happens once per shape, so this
/// is not a kernel tolerance.
pub const PLANE_TOL: f64 = 1e-10;

/// A half-space `n · x <= d` with `n` the outward unit normal (body frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Outward unit normal.
    pub n: Vector3<f64>,
    /// Signed distance of the plane from the origin along `n` (length unit of the shape).
    pub d: f64,
}

impl Plane {
    /// Signed distance of `x` from the plane: negative inside, positive outside.
    #[inline]
    pub fn signed_distance(&self, x: &Vector3<f64>) -> f64 {
        self.n.dot(x) - self.d
    }
}

/// How the support function h(u) = max_v u·v (over the vertices v, body frame) of a
/// [`Polyhedron`] is evaluated; chosen once by [`Polyhedron::from_planes`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Support {
    /// The vertex set is one orbit of the 48 signed permutations of the body axes (cube, the
    /// octahedral family): every vertex is (up to rounding) a vertex `(±c_σ(1), ±c_σ(2), ±c_σ(3))`
    /// and every such point is a vertex. By the rearrangement inequality
    /// h(u) = Σ_k |u|_(k) c_k, with |u|_(1) >= |u|_(2) >= |u|_(3) the sorted absolute components
    /// of u and `c` = c_1 >= c_2 >= c_3 >= 0; the maximising vertex puts c_k, with the sign of
    /// u, on the axis of |u|_(k). O(1) instead of a loop over all vertices.
    Orbit {
        /// Sorted absolute vertex coordinates c_1 >= c_2 >= c_3 (length unit of the shape).
        c: [f64; 3],
        /// Bound on |v - v_ideal| over the vertices (their distance from the exact orbit point),
        /// plus the rounding of the closed form: the true h(u) <= closed form + |u| slack.
        slack: f64,
    },
    /// Any other shape: h(u) is the maximum of u·v over the vertex list (exact; slack 0).
    Vertices,
}

/// A convex polyhedron in its body frame with its centroid at the origin.
///
/// Invariants (established by [`Polyhedron::from_planes`]): `faces[f]` lies on `planes[f]`;
/// each face lists its vertex indices counter-clockwise seen from outside (so the right-hand
/// rule gives the outward normal); `edges` lists each edge once with the lower index first;
/// `faces_of_edge[e]` are the two faces sharing `edges[e]`.
#[derive(Clone, Debug)]
pub struct Polyhedron {
    /// One plane per face, outward normals, body frame.
    pub planes: Vec<Plane>,
    /// Vertex positions, body frame.
    pub vertices: Vec<Vector3<f64>>,
    /// Vertex indices of each face, counter-clockwise seen from outside.
    pub faces: Vec<Vec<usize>>,
    /// Each edge once, `[lo, hi]` vertex indices.
    pub edges: Vec<[usize; 2]>,
    /// The two faces adjacent to each edge, same order as `edges`.
    pub faces_of_edge: Vec<[usize; 2]>,
    /// Volume (cube of the length unit).
    pub volume: f64,
    /// Radius of the largest sphere about the centroid inside the shape (= min plane offset).
    pub inradius: f64,
    /// Radius of the smallest sphere about the centroid containing the shape (= max vertex norm).
    pub circumradius: f64,
    /// How the support function is evaluated (see [`Support`]).
    pub support: Support,
    /// The vertex count of every face when all faces have the same one (3 for the
    /// tetrahedron, 4 for the cube), else 0; lets the overlap kernel pick its exact-count
    /// instantiation without scanning the faces.
    pub uniform_face_len: usize,
}

impl Polyhedron {
    /// Build the polyhedron bounded by `planes` (normals need not be unit; they are
    /// normalised). Every plane must contribute a face of positive area; the intersection must
    /// be bounded and contain the origin strictly. The result is re-centred on its centroid
    /// (plane offsets adjusted accordingly).
    pub fn from_planes(planes: &[Plane]) -> Result<Self, GeomError> {
        if planes.len() < 4 {
            return Err(GeomError::Degenerate(format!(
                "a polyhedron needs at least 4 planes, got {}",
                planes.len()
            )));
        }
        let mut pl: Vec<Plane> = Vec::with_capacity(planes.len());
        for (i, p) in planes.iter().enumerate() {
            let norm = p.n.norm();
            if !(norm.is_finite() && norm > 0.0 && p.d.is_finite()) {
                return Err(GeomError::Degenerate(format!("plane {i} has a zero or non-finite normal")));
            }
            if p.d <= 0.0 {
                return Err(GeomError::Degenerate(format!(
                    "plane {i} does not contain the origin strictly (offset {})",
                    p.d / norm
                )));
            }
            pl.push(Plane { n: p.n / norm, d: p.d / norm });
        }
        let dmax = pl.iter().map(|p| p.d).fold(0.0, f64::max);
        let tol = PLANE_TOL * dmax;

        // Vertices: intersections of plane triples that satisfy every half-space.
        let mut verts: Vec<Vector3<f64>> = Vec::new();
        let m = pl.len();
        for i in 0..m {
            for j in (i + 1)..m {
                for k in (j + 1)..m {
                    let a = Matrix3::from_rows(&[
                        pl[i].n.transpose(),
                        pl[j].n.transpose(),
                        pl[k].n.transpose(),
                    ]);
                    if a.determinant().abs() < 1e-12 {
                        continue;
                    }
                    let Some(x) = a.lu().solve(&Vector3::new(pl[i].d, pl[j].d, pl[k].d)) else {
                        continue;
                    };
                    if pl.iter().all(|p| p.signed_distance(&x) <= tol)
                        && !verts.iter().any(|v| (v - x).norm() <= 10.0 * tol)
                    {
                        verts.push(x);
                    }
                }
            }
        }
        if verts.len() < 4 {
            return Err(GeomError::Degenerate("the planes do not bound a solid".into()));
        }
        let rmax = verts.iter().map(|v| v.norm()).fold(0.0, f64::max);
        if rmax > 1e6 * dmax {
            return Err(GeomError::Degenerate("the planes do not bound a finite solid".into()));
        }

        // Faces: vertices on each plane, ordered counter-clockwise about the outward normal.
        let mut faces = Vec::with_capacity(m);
        for (f, p) in pl.iter().enumerate() {
            let mut on: Vec<usize> =
                (0..verts.len()).filter(|&v| p.signed_distance(&verts[v]).abs() <= 10.0 * tol).collect();
            if on.len() < 3 {
                return Err(GeomError::Degenerate(format!("plane {f} touches the solid in fewer than 3 vertices")));
            }
            let c: Vector3<f64> = on.iter().map(|&v| verts[v]).sum::<Vector3<f64>>() / on.len() as f64;
            let u = (verts[on[0]] - c).normalize();
            let w = p.n.cross(&u);
            on.sort_by(|&a, &b| {
                let ta = (verts[a] - c).dot(&w).atan2((verts[a] - c).dot(&u));
                let tb = (verts[b] - c).dot(&w).atan2((verts[b] - c).dot(&u));
                ta.total_cmp(&tb)
            });
            faces.push(on);
        }

        // Volume and centroid by the divergence theorem (fan of tetrahedra from the origin).
        let mut vol = 0.0;
        let mut cen = Vector3::zeros();
        for face in &faces {
            let p0 = verts[face[0]];
            for t in 1..face.len() - 1 {
                let (p1, p2) = (verts[face[t]], verts[face[t + 1]]);
                let v6 = p0.dot(&p1.cross(&p2));
                vol += v6 / 6.0;
                cen += v6 / 24.0 * (p0 + p1 + p2);
            }
        }
        if !(vol > 0.0) {
            return Err(GeomError::Degenerate("the solid has no volume".into()));
        }
        cen /= vol;
        for v in &mut verts {
            *v -= cen;
        }
        for p in &mut pl {
            p.d -= p.n.dot(&cen);
            if p.d <= 0.0 {
                return Err(GeomError::Degenerate("the centroid lies on a face".into()));
            }
        }

        // Edges from consecutive face vertices; each appears in exactly two faces.
        let mut edges: Vec<[usize; 2]> = Vec::new();
        let mut faces_of_edge: Vec<[usize; 2]> = Vec::new();
        for (f, face) in faces.iter().enumerate() {
            for t in 0..face.len() {
                let (a, b) = (face[t], face[(t + 1) % face.len()]);
                let e = [a.min(b), a.max(b)];
                match edges.iter().position(|x| *x == e) {
                    Some(i) => faces_of_edge[i][1] = f,
                    None => {
                        edges.push(e);
                        faces_of_edge.push([f, usize::MAX]);
                    }
                }
            }
        }
        if faces_of_edge.iter().any(|fe| fe[1] == usize::MAX) {
            return Err(GeomError::Degenerate("an edge borders only one face".into()));
        }

        let inradius = pl.iter().map(|p| p.d).fold(f64::INFINITY, f64::min);
        let circumradius = verts.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let support = detect_orbit(&verts, circumradius);
        let fl = faces[0].len();
        let uniform_face_len = if faces.iter().all(|f| f.len() == fl) { fl } else { 0 };
        Ok(Polyhedron {
            planes: pl,
            vertices: verts,
            faces,
            edges,
            faces_of_edge,
            volume: vol,
            inradius,
            circumradius,
            support,
            uniform_face_len,
        })
    }

    /// Support function h(u) = max over the vertices of u·v (body frame, length × |u|), and a
    /// maximising point: a vertex for [`Support::Vertices`], the exact orbit point (within
    /// `slack` of a vertex) for [`Support::Orbit`]. See [`Polyhedron::support_slack`] for the
    /// bound on the difference from the exact maximum over the stored vertices.
    #[inline(always)]
    pub fn support_point(&self, u: &Vector3<f64>) -> (f64, Vector3<f64>) {
        match self.support {
            Support::Orbit { c, .. } => {
                let (ax, ay, az) = (u.x.abs(), u.y.abs(), u.z.abs());
                // Rank of each axis by |u_i| (descending, ties broken by index).
                let rx = (ay > ax) as usize + (az > ax) as usize;
                let ry = (ax >= ay) as usize + (az > ay) as usize;
                let rz = (ax >= az) as usize + (ay >= az) as usize;
                let p = Vector3::new(c[rx].copysign(u.x), c[ry].copysign(u.y), c[rz].copysign(u.z));
                (u.dot(&p), p)
            }
            Support::Vertices => {
                let mut best = f64::NEG_INFINITY;
                let mut arg = 0;
                for (k, v) in self.vertices.iter().enumerate() {
                    let h = u.dot(v);
                    if h > best {
                        best = h;
                        arg = k;
                    }
                }
                (best, self.vertices[arg])
            }
        }
    }

    /// The support value h(u) alone (body frame, length × |u|), with the same bound
    /// [`Polyhedron::support_slack`] on its difference from the exact maximum over the stored
    /// vertices. For [`Support::Orbit`] the sorted absolute components come from min/max
    /// (no ranking, no point), so the sum runs in descending order of |u_k| rather than in
    /// axis order: it may differ from `support_point(u).0` by rounding (within the slack).
    #[inline(always)]
    pub fn support_value(&self, u: &Vector3<f64>) -> f64 {
        match self.support {
            Support::Orbit { c, .. } => {
                let (ax, ay, az) = (u.x.abs(), u.y.abs(), u.z.abs());
                let (lo, hi) = (ax.min(ay), ax.max(ay));
                let (s1, s3) = (hi.max(az), lo.min(az));
                let s2 = lo.max(hi.min(az));
                s1 * c[0] + s2 * c[1] + s3 * c[2]
            }
            Support::Vertices => self.support_point(u).0,
        }
    }

    /// Upper bound (per unit |u|) on `true h(u) - support_point(u).0`, the true h being the
    /// maximum of u·v over the stored vertices: the orbit slack, 0 for [`Support::Vertices`].
    #[inline(always)]
    pub fn support_slack(&self) -> f64 {
        match self.support {
            Support::Orbit { slack, .. } => slack,
            Support::Vertices => 0.0,
        }
    }

    /// The same polyhedron with every length multiplied by `factor > 0`.
    pub fn scaled(&self, factor: f64) -> Self {
        let mut p = self.clone();
        for v in &mut p.vertices {
            *v *= factor;
        }
        for pl in &mut p.planes {
            pl.d *= factor;
        }
        p.volume *= factor.powi(3);
        p.inradius *= factor;
        p.circumradius *= factor;
        // Re-detect rather than scale, so that the slack covers the rounding of the scaling.
        p.support = detect_orbit(&p.vertices, p.circumradius);
        p
    }

    /// Number of faces.
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }

    /// Whether `x` (body frame) lies inside or on the boundary.
    pub fn contains(&self, x: &Vector3<f64>) -> bool {
        self.planes.iter().all(|p| p.signed_distance(x) <= 0.0)
    }
}

/// [`Support::Orbit`] when `verts` are one orbit of the signed permutations of the axes (to a
/// relative 1e-9 of `rmax`), else [`Support::Vertices`].
fn detect_orbit(verts: &[Vector3<f64>], rmax: f64) -> Support {
    let sorted_abs = |v: &Vector3<f64>| {
        let mut a = [v.x.abs(), v.y.abs(), v.z.abs()];
        a.sort_by(|x, y| y.total_cmp(x));
        a
    };
    let c = sorted_abs(&verts[0]);
    let tol = 1e-9 * rmax;
    // Every vertex in the orbit of c; the slack is its distance from its exact orbit point.
    let mut slack = 0.0f64;
    for v in verts {
        let a = sorted_abs(v);
        let dev = ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2) + (a[2] - c[2]).powi(2)).sqrt();
        if dev > tol {
            return Support::Vertices;
        }
        slack = slack.max(dev);
    }
    // Every orbit point a vertex: the orbit has 48 / |stabiliser| distinct points, so with all
    // vertices in the orbit and pairwise distinct it suffices that each signed permutation of
    // c is near some vertex.
    const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    for p in PERMS {
        for signs in 0..8u32 {
            let sg = |k: u32| if signs & (1 << k) != 0 { -1.0 } else { 1.0 };
            let x = Vector3::new(sg(0) * c[p[0]], sg(1) * c[p[1]], sg(2) * c[p[2]]);
            if !verts.iter().any(|v| (v - x).norm() <= tol) {
                return Support::Vertices;
            }
        }
    }
    // Rounding of the closed form (a three-term dot product summed in another order than u·v)
    // is below 8 ε |u| |c|; covered generously.
    Support::Orbit { c, slack: slack + 16.0 * f64::EPSILON * rmax }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_planes(a: f64) -> Vec<Plane> {
        let mut v = Vec::new();
        for i in 0..3 {
            for s in [-1.0, 1.0] {
                let mut n = Vector3::zeros();
                n[i] = s;
                v.push(Plane { n, d: a });
            }
        }
        v
    }

    #[test]
    fn cube_from_planes() {
        let p = Polyhedron::from_planes(&cube_planes(0.5)).unwrap();
        assert_eq!(p.vertices.len(), 8);
        assert_eq!(p.faces.len(), 6);
        assert_eq!(p.edges.len(), 12);
        assert!((p.volume - 1.0).abs() < 1e-12);
        assert!((p.inradius - 0.5).abs() < 1e-12);
        assert!((p.circumradius - 0.75f64.sqrt()).abs() < 1e-12);
        // Counter-clockwise about the outward normal.
        for (f, face) in p.faces.iter().enumerate() {
            let (a, b, c) = (p.vertices[face[0]], p.vertices[face[1]], p.vertices[face[2]]);
            assert!((b - a).cross(&(c - a)).dot(&p.planes[f].n) > 0.0);
        }
    }

    #[test]
    fn off_centre_planes_are_recentred() {
        let mut pl = cube_planes(0.5);
        for p in &mut pl {
            p.d += p.n.dot(&Vector3::new(0.1, -0.05, 0.2));
        }
        let p = Polyhedron::from_planes(&pl).unwrap();
        let c: Vector3<f64> = p.vertices.iter().sum::<Vector3<f64>>() / 8.0;
        assert!(c.norm() < 1e-12);
        assert!(p.planes.iter().all(|q| (q.d - 0.5).abs() < 1e-12));
    }

    #[test]
    fn unbounded_or_bad_planes_are_errors() {
        let mut pl = cube_planes(0.5);
        pl.truncate(5);
        assert!(Polyhedron::from_planes(&pl).is_err());
        let mut pl = cube_planes(0.5);
        pl[0].d = -1.0;
        assert!(Polyhedron::from_planes(&pl).is_err());
        let mut pl = cube_planes(0.5);
        pl[0].n = Vector3::zeros();
        assert!(Polyhedron::from_planes(&pl).is_err());
    }
}
