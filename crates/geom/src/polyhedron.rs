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

/// 1/√3 (the f64 nearest), the component of a {111} unit normal.
pub const INV_SQRT3: f64 = 0.577_350_269_189_625_8;

/// The face planes of a polyhedron with the cube's symmetry, as orbits of the 48 signed axis
/// permutations: the six {100} planes n = ±e_k at offset `d100` and/or the eight {111} planes
/// n = (±1, ±1, ±1)/√3 at offset `d111` (the cube, the octahedron and the octahedral family).
/// With these the overlap kernel finds the face plane farthest from a point, tests
/// containment and cuts a ray from the centroid in O(1) instead of a loop over the faces.
/// Chosen once by [`Polyhedron::from_planes`]; the planes meant are the ideal ones (exact
/// normals, one offset per class), whose deviation from the stored solid `slack` bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneOrbit {
    /// Offset of the {100} planes (length unit of the shape), `+∞` when the shape has none.
    pub d100: f64,
    /// Offset of the {111} planes (length unit of the shape), `+∞` when the shape has none.
    pub d111: f64,
    /// Every stored vertex v satisfies n·v <= d + `slack` for every ideal plane (n, d) of
    /// the orbits (length unit; includes a rounding allowance for the closed forms).
    pub slack: f64,
}

impl PlaneOrbit {
    /// The largest n·x - d over the ideal planes (positive: `x` outside that plane, body
    /// frame, length unit) and that plane's unit normal n. Exact up to a few ulps of |x|: the
    /// same products as n·x for the plane of x's signs, summed in axis order.
    #[inline(always)]
    pub fn farthest(&self, x: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (ax, ay, az) = (x.x.abs(), x.y.abs(), x.z.abs());
        let s111 = (INV_SQRT3 * ax + INV_SQRT3 * ay) + INV_SQRT3 * az - self.d111;
        let (k, m) = if ax >= ay && ax >= az {
            (0, ax)
        } else if ay >= az {
            (1, ay)
        } else {
            (2, az)
        };
        let s100 = m - self.d100;
        if s100 >= s111 {
            let mut n = Vector3::zeros();
            n[k] = 1.0f64.copysign(x[k]);
            (s100, n)
        } else {
            (s111, Vector3::new(INV_SQRT3.copysign(x.x), INV_SQRT3.copysign(x.y), INV_SQRT3.copysign(x.z)))
        }
    }

    /// Whether `x` (body frame) lies in the ideal solid: max |x_k| <= d100 and
    /// (|x| + |y| + |z|)/√3 <= d111.
    #[inline(always)]
    pub fn contains(&self, x: &Vector3<f64>) -> bool {
        let (ax, ay, az) = (x.x.abs(), x.y.abs(), x.z.abs());
        ax.max(ay).max(az) <= self.d100 && (ax + ay + az) * INV_SQRT3 <= self.d111
    }

    /// The fraction λ at which the ray λ x (λ >= 0) from the centroid leaves the ideal solid:
    /// min over the ideal planes with n·x > 0 of d / (n·x); `+∞` for x = 0.
    #[inline(always)]
    pub fn exit_fraction(&self, x: &Vector3<f64>) -> f64 {
        let (ax, ay, az) = (x.x.abs(), x.y.abs(), x.z.abs());
        (self.d100 / ax.max(ay).max(az)).min(self.d111 / ((ax + ay + az) * INV_SQRT3))
    }

    /// The ideal planes of the orbits present (for tests and the slack): (unit normal, offset).
    pub fn planes(&self) -> Vec<Plane> {
        let mut v = Vec::with_capacity(14);
        if self.d100.is_finite() {
            for k in 0..3 {
                for sign in [-1.0, 1.0] {
                    let mut n = Vector3::zeros();
                    n[k] = sign;
                    v.push(Plane { n, d: self.d100 });
                }
            }
        }
        if self.d111.is_finite() {
            for bits in 0..8u32 {
                let c = |b: u32| if bits & (1 << b) != 0 { -INV_SQRT3 } else { INV_SQRT3 };
                v.push(Plane { n: Vector3::new(c(0), c(1), c(2)), d: self.d111 });
            }
        }
        v
    }
}

/// [`PlaneOrbit`] when every plane is, to 1e-9, a {100} or {111} plane, each class present is
/// complete (6 or 8 planes of one offset, to 1e-9 `rmax`), and the vertices lie within
/// 1e-9 `rmax` of the ideal solid; else `None`.
fn detect_plane_orbit(planes: &[Plane], verts: &[Vector3<f64>], rmax: f64) -> Option<PlaneOrbit> {
    const TOL: f64 = 1e-9;
    let (mut n100, mut n111) = (0u32, 0u32); // bit masks of the signed axes / sign patterns seen
    let (mut d100, mut d111): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    for p in planes {
        let a = [p.n.x.abs(), p.n.y.abs(), p.n.z.abs()];
        let signs = (p.n.x < 0.0) as u32 | ((p.n.y < 0.0) as u32) << 1 | ((p.n.z < 0.0) as u32) << 2;
        if let Some(k) = (0..3).find(|&k| (a[k] - 1.0).abs() <= TOL) {
            if (0..3).any(|j| j != k && a[j] > TOL) {
                return None;
            }
            n100 |= 1 << (2 * k + (signs >> k & 1) as usize);
            d100.push(p.d);
        } else if a.iter().all(|&c| (c - INV_SQRT3).abs() <= TOL) {
            n111 |= 1 << signs;
            d111.push(p.d);
        } else {
            return None;
        }
    }
    let class = |mask: u32, full: u32, ds: &[f64], count: usize| -> Option<f64> {
        if ds.is_empty() {
            return Some(f64::INFINITY);
        }
        let hi = ds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lo = ds.iter().copied().fold(f64::INFINITY, f64::min);
        (mask == full && ds.len() == count && hi - lo <= TOL * rmax).then_some(hi)
    };
    let d100 = class(n100, 0b11_1111, &d100, 6)?;
    let d111 = class(n111, 0xFF, &d111, 8)?;
    let mut orbit = PlaneOrbit { d100, d111, slack: 0.0 };
    let mut dev = 0.0f64;
    for p in orbit.planes() {
        for v in verts {
            dev = dev.max(p.signed_distance(v));
        }
    }
    if dev > TOL * rmax {
        return None;
    }
    // Rounding of the closed forms (three-term sums of magnitude <= |x|) is covered by the
    // callers' margins; the slack adds the same allowance for the vertex test itself.
    orbit.slack = dev + 16.0 * f64::EPSILON * rmax;
    Some(orbit)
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
    /// The planes as orbits of the cubic group, when they are (see [`PlaneOrbit`]).
    pub plane_orbit: Option<PlaneOrbit>,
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
        let plane_orbit = detect_plane_orbit(&pl, &verts, circumradius);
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
            plane_orbit,
        })
    }

    /// Support function h(u) = max over the vertices of u·v (body frame, length × |u|), and a
    /// maximising point: a vertex for [`Support::Vertices`], the exact orbit point (within
    /// `slack` of a vertex) for [`Support::Orbit`]. See [`Polyhedron::support_slack`] for the
    /// bound on the difference from the exact maximum over the stored vertices.
    #[inline(always)]
    pub fn support_point(&self, u: &Vector3<f64>) -> (f64, Vector3<f64>) {
        // By reference: indexing a copy of `c` stored it to the stack on every call.
        match &self.support {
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
    /// The min/max are plain comparisons (one instruction each; `f64::min`'s NaN handling
    /// took three): the same values for every u without NaN, and NaN for some u with one.
    #[inline(always)]
    pub fn support_value(&self, u: &Vector3<f64>) -> f64 {
        match self.support {
            Support::Orbit { c, .. } => {
                let (ax, ay, az) = (u.x.abs(), u.y.abs(), u.z.abs());
                let (lo, hi) = (min_cmp(ax, ay), max_cmp(ax, ay));
                let (s1, s3) = (max_cmp(hi, az), min_cmp(lo, az));
                let s2 = max_cmp(lo, min_cmp(hi, az));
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
        p.plane_orbit = detect_plane_orbit(&p.planes, &p.vertices, p.circumradius);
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

/// min(a, b) by one comparison: `f64::min` for a, b not NaN (its NaN rule costs two more
/// instructions on x86).
#[inline(always)]
pub(crate) fn min_cmp(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// max(a, b) by one comparison: `f64::max` for a, b not NaN.
#[inline(always)]
pub(crate) fn max_cmp(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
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

    /// The plane orbits: found for the cube, the octahedron and the family (with the right
    /// classes), not for the tetrahedron or an off-axis solid; `farthest`, `contains` and
    /// `exit_fraction` against loops over the stored planes at random points.
    #[test]
    fn plane_orbits_match_the_stored_planes() {
        use crate::{Shape, ShapeKind};
        assert_eq!(INV_SQRT3, 1.0 / 3f64.sqrt());
        let tetra = Shape::new(ShapeKind::Tetrahedron).unwrap();
        assert!(tetra.polyhedron().unwrap().plane_orbit.is_none());
        // A box: {100} normals, but not one offset.
        let mut slab = cube_planes(0.5);
        slab[0].d = 0.6;
        slab[1].d = 0.6;
        assert!(Polyhedron::from_planes(&slab).unwrap().plane_orbit.is_none());
        assert!(Polyhedron::from_planes(&cube_planes(0.5)).unwrap().plane_orbit.is_some());
        let mut state = 5u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        for s in [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0] {
            let shape = Shape::new(ShapeKind::Octahedral { s }).unwrap();
            let p = shape.polyhedron().unwrap();
            let o = p.plane_orbit.unwrap_or_else(|| panic!("s = {s}: no plane orbit"));
            assert_eq!(o.d100.is_finite(), s > 0.0, "s = {s}");
            assert_eq!(o.d111.is_finite(), s < 1.0, "s = {s}");
            assert!(o.slack < 1e-14, "s = {s}: slack {}", o.slack);
            assert_eq!(o.planes().len(), p.planes.len());
            for _ in 0..2000 {
                let x = Vector3::new(next(), next(), next()) * 1.5 * p.circumradius;
                let (far, n) = o.farthest(&x);
                let brute = p.planes.iter().map(|q| q.signed_distance(&x)).fold(f64::NEG_INFINITY, f64::max);
                assert!((far - brute).abs() < 1e-14, "s = {s}: {far} vs {brute}");
                // The normal returned is a stored plane's, one at that distance.
                let q = p.planes.iter().find(|q| (q.n - n).norm() < 1e-9).expect("a stored normal");
                assert!((q.signed_distance(&x) - far).abs() < 1e-14, "s = {s}");
                let margin = 1e-12;
                if brute < -margin {
                    assert!(o.contains(&x));
                } else if brute > margin {
                    assert!(!o.contains(&x));
                }
                // Exit fraction: the ray λ x leaves the solid at λ*, where the farthest plane
                // of λ* x is at distance 0.
                let lam = o.exit_fraction(&x);
                let brute_lam = p
                    .planes
                    .iter()
                    .filter(|q| q.n.dot(&x) > 0.0)
                    .map(|q| q.d / q.n.dot(&x))
                    .fold(f64::INFINITY, f64::min);
                assert!((lam - brute_lam).abs() <= 1e-12 * brute_lam, "s = {s}: {lam} vs {brute_lam}");
            }
        }
    }
}
