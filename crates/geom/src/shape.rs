//! The grain shapes, each scaled to unit volume (docs/design.md §4).
//!
//! Every shape is built in its **body frame** with its centroid at the origin and volume
//! `V_p = 1`, so all lengths here are in `V_p^(1/3)`.
//!
//! * **Tetrahedron** (regular). Body orientation: before scaling, the vertices are the four
//!   even-parity corners of the cube `[-1, 1]^3`, `(1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1)`;
//!   the face opposite vertex `v` has outward normal `-v/√3`. Scaled by `(3/8)^(1/3)` to unit
//!   volume (edge `(6√2)^(1/3)`).
//! * **Cube**: `|x_i| <= 1/2`, faces normal to the body axes.
//! * **Octahedral family**, `s ∈ [0, 1]` (paper Sec. III.C): the cube `|x_i| <= a` cut by the
//!   octahedron `|x| + |y| + |z| <= (2s+1) a`, i.e. {100} planes at `d_100 = a`, {111} planes at
//!   `d_111 = (2s+1) a / √3`, so `s = (√3 d_111 / d_100 - 1) / 2`. With `a = 1` the vertices are
//!   the permutations of `(±1, ±2s, 0)` for `s <= 1/2` (24 of them; the {100} faces are
//!   squares, the {111} faces hexagons; `s = 1/4` is the Archimedean truncated octahedron) and of
//!   `(±1, ±1, ±(2s-1))` for `s >= 1/2` (24; {100} octagons, {111} triangles), merging to the
//!   12 vertices of the cuboctahedron at `s = 1/2`. `s = 0` is the octahedron (the {100} planes
//!   then touch only vertices and are omitted), `s = 1` the cube (the {111} planes are omitted).
//!   Before scaling (`a = 1`) the volume is `V(s) = 4/3 (2s+1)^3 - 32 s^3` for `s <= 1/2` and
//!   `V(s) = 8 - 32/3 (1-s)^3` for `s >= 1/2`; the shape is then scaled by `V(s)^(-1/3)`.
//! * **Sphere** of radius `(3/(4π))^(1/3)`.
//!
//! **Tiny faces.** Near `s = 0` the {100} faces are squares of diagonal `4 s a`, near `s = 1`
//! the {111} faces are triangles of side `2√2 (1-s) a`, and near `s = 1/2` the <100> edges have
//! length `2 |2s-1| a`. Features that small would be below the vertex-merging tolerance of
//! [`Polyhedron::from_planes`] and useless to the overlap kernel, so the geometry is built at
//! the *effective* parameter [`ShapeTolerances::effective_s`]: `s` is snapped to the nearest of
//! `0, 1/2, 1` when it lies within [`ShapeTolerances::s_snap`] of it. The shape change is then
//! bounded: every vertex of the (labelled) family moves with speed `|dx/ds| = 2 a`, and the
//! unit-volume scale `λ(s) = V(s)^(-1/3)` has `|dλ/ds| <= 4 (3/4)^(4/3) < 2.73` while
//! `λ <= (3/4)^(1/3)` and the unscaled circumradius is `<= √3`, so the Hausdorff distance
//! between the built and the exact unit-volume shape is `<= (2 λ + 2.73 √3) |Δs| < 7 s_snap`
//! (in `V_p^(1/3)`; `< 7e-7` with the default). [`ShapeKind`] keeps the requested `s`;
//! [`Shape::s`] returns it and [`Shape::effective_s`] the one built.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;

use crate::{GeomError, Plane, Polyhedron};

/// Which shape a grain has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShapeKind {
    /// Regular tetrahedron.
    Tetrahedron,
    /// Cube.
    Cube,
    /// Octahedral family: cube |x_i| <= a cut by |x|+|y|+|z| <= (2s+1) a, s in [0, 1]
    /// (s = 0 octahedron, 0.25 truncated octahedron, 0.5 cuboctahedron, 1 cube).
    Octahedral {
        /// Shape parameter s = 0.5 (sqrt(3) d_111 / d_100 - 1), dimensionless, in [0, 1].
        s: f64,
    },
    /// Sphere (validation scene; analytic lens overlap).
    Sphere,
}

/// Why a shape name could not be turned into a [`ShapeKind`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeParseError {
    /// The name is none of `tetrahedron`, `cube`, `octahedral`, `sphere`.
    #[error("unknown shape `{0}` (expected tetrahedron, cube, octahedral or sphere)")]
    UnknownName(String),
    /// `octahedral` was given without its parameter `s`.
    #[error("shape `octahedral` needs a shape parameter s in [0, 1] (0 octahedron, 0.5 cuboctahedron, 1 cube); none was given")]
    MissingS,
    /// A shape parameter was given for a shape that has none.
    #[error("shape `{0}` takes no shape parameter s (got s = {1})")]
    UnexpectedS(String, f64),
    /// The parameter text is not a number.
    #[error("shape parameter `{0}` is not a number")]
    BadNumber(String),
    /// `s` is outside [0, 1] or not finite.
    #[error(transparent)]
    Geom(#[from] GeomError),
}

impl ShapeKind {
    /// The kind named `name` (one of [`Shape::name`]'s values, case-insensitive, surrounding
    /// blanks ignored) with shape parameter `s` (dimensionless). `s` is required for
    /// `octahedral` and must lie in [0, 1]; it must be `None` for the other shapes (use
    /// `octahedral` with `s = 1` for the cube as a member of the family).
    ///
    /// `ShapeKind::parse("octahedral", Some(0.5))` is the cuboctahedron.
    pub fn parse(name: &str, s: Option<f64>) -> Result<ShapeKind, ShapeParseError> {
        let lname = name.trim().to_ascii_lowercase();
        let kind = match lname.as_str() {
            "tetrahedron" => ShapeKind::Tetrahedron,
            "cube" => ShapeKind::Cube,
            "sphere" => ShapeKind::Sphere,
            "octahedral" => {
                let s = s.ok_or(ShapeParseError::MissingS)?;
                check_s(s)?;
                return Ok(ShapeKind::Octahedral { s });
            }
            _ => return Err(ShapeParseError::UnknownName(name.to_string())),
        };
        match s {
            Some(s) => Err(ShapeParseError::UnexpectedS(lname, s)),
            None => Ok(kind),
        }
    }

    /// The kind's name: `"tetrahedron"`, `"cube"`, `"octahedral"` or `"sphere"`.
    pub fn name(&self) -> &'static str {
        match self {
            ShapeKind::Tetrahedron => "tetrahedron",
            ShapeKind::Cube => "cube",
            ShapeKind::Octahedral { .. } => "octahedral",
            ShapeKind::Sphere => "sphere",
        }
    }

    /// The shape parameter `s` (dimensionless) of the octahedral family, `None` otherwise.
    pub fn s(&self) -> Option<f64> {
        match self {
            ShapeKind::Octahedral { s } => Some(*s),
            _ => None,
        }
    }
}

/// Text form `name` or `octahedral:S` (e.g. `cube`, `octahedral:0.25`); `S` is printed with
/// Rust's shortest round-trip float formatting, so [`FromStr`] reads back the same `s` bit for
/// bit.
impl fmt::Display for ShapeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ShapeKind::Octahedral { s } => write!(f, "octahedral:{s}"),
            k => f.write_str(k.name()),
        }
    }
}

/// Parses the [`Display`](fmt::Display) form: `tetrahedron`, `cube`, `sphere`, or
/// `octahedral:S` with `S` in [0, 1]. Validation as in [`ShapeKind::parse`].
impl FromStr for ShapeKind {
    type Err = ShapeParseError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.split_once(':') {
            None => ShapeKind::parse(text, None),
            Some((name, s)) => {
                let st = s.trim();
                let v: f64 = st.parse().map_err(|_| ShapeParseError::BadNumber(st.to_string()))?;
                ShapeKind::parse(name, Some(v))
            }
        }
    }
}

fn check_s(s: f64) -> Result<(), GeomError> {
    if (0.0..=1.0).contains(&s) {
        Ok(())
    } else {
        Err(GeomError::ShapeParameter(s))
    }
}

/// Construction tolerances of the shapes (module doc, "Tiny faces").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeTolerances {
    /// Snap radius for the octahedral-family parameter (dimensionless, absolute in `s`): an `s`
    /// within `s_snap` of `0`, `1/2` or `1` is built as that value, which changes the
    /// unit-volume shape by a Hausdorff distance `< 7 s_snap` (in `V_p^(1/3)`). Default `1e-7`:
    /// the smallest face or edge then kept is `>= 2.8e-7` before scaling, far above the
    /// `~1.7e-9` vertex-merging distance of [`Polyhedron::from_planes`]; construction was
    /// measured sound down to `s_snap = 1e-9`. At `1e-10` it fails with
    /// [`GeomError::Degenerate`] near `s = 0, 1` (never a panic) and near `s = 1/2` merges the
    /// <100> edge's ends into one vertex, so keep `s_snap >= 1e-8`.
    pub s_snap: f64,
}

impl Default for ShapeTolerances {
    fn default() -> Self {
        ShapeTolerances { s_snap: 1e-7 }
    }
}

impl ShapeTolerances {
    /// The parameter the geometry is built at: `s` snapped to `0`, `1/2` or `1` when within
    /// `s_snap` of it, otherwise `s` itself.
    pub fn effective_s(&self, s: f64) -> f64 {
        for c in [0.0, 0.5, 1.0] {
            if (s - c).abs() < self.s_snap {
                return c;
            }
        }
        s
    }
}

/// The body of a shape, in its body frame, centroid at the origin, unit volume.
#[derive(Clone, Debug)]
pub enum Body {
    /// A convex polyhedron.
    Polyhedron(Polyhedron),
    /// A sphere of this radius (length unit V_p^(1/3)).
    Sphere {
        /// Radius.
        radius: f64,
    },
}

/// A grain shape of unit volume.
#[derive(Clone, Debug)]
pub struct Shape {
    /// Which shape.
    pub kind: ShapeKind,
    /// Its geometry (body frame).
    pub body: Body,
}

/// Planes of the octahedral family with `a = 1` at effective parameter `s`.
fn octahedral_planes(s: f64) -> Vec<Plane> {
    let mut planes = Vec::with_capacity(14);
    if s > 0.0 {
        for i in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut n = Vector3::zeros();
                n[i] = sign;
                planes.push(Plane { n, d: 1.0 });
            }
        }
    }
    if s < 1.0 {
        // |x|+|y|+|z| <= 2s+1 as eight half-spaces (±1,±1,±1)·x <= 2s+1 (normalised later).
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    planes.push(Plane { n: Vector3::new(sx, sy, sz), d: 2.0 * s + 1.0 });
                }
            }
        }
    }
    planes
}

fn tetrahedron_planes() -> Vec<Plane> {
    [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
        .iter()
        .map(|v| Plane { n: -Vector3::from(*v), d: 1.0 })
        .collect()
}

fn unit_volume(planes: &[Plane]) -> Result<Polyhedron, GeomError> {
    let p = Polyhedron::from_planes(planes)?;
    Ok(p.scaled(p.volume.cbrt().recip()))
}

impl Shape {
    /// Build the unit-volume shape of `kind`; `s` outside [0, 1] (or NaN) is
    /// [`GeomError::ShapeParameter`]. Uses [`ShapeTolerances::default`].
    pub fn new(kind: ShapeKind) -> Result<Shape, GeomError> {
        Shape::with_tolerances(kind, &ShapeTolerances::default())
    }

    /// [`Shape::new`] with explicit construction tolerances.
    pub fn with_tolerances(kind: ShapeKind, tol: &ShapeTolerances) -> Result<Shape, GeomError> {
        let body = match kind {
            ShapeKind::Tetrahedron => Body::Polyhedron(unit_volume(&tetrahedron_planes())?),
            ShapeKind::Cube => Body::Polyhedron(unit_volume(&octahedral_planes(1.0))?),
            ShapeKind::Octahedral { s } => {
                check_s(s)?;
                Body::Polyhedron(unit_volume(&octahedral_planes(tol.effective_s(s)))?)
            }
            ShapeKind::Sphere => {
                Body::Sphere { radius: (3.0 / (4.0 * std::f64::consts::PI)).cbrt() }
            }
        };
        Ok(Shape { kind, body })
    }

    /// `"tetrahedron"`, `"cube"`, `"octahedral"` or `"sphere"` (accepted by
    /// [`ShapeKind::parse`]).
    pub fn name(&self) -> &'static str {
        self.kind.name()
    }

    /// The requested octahedral-family parameter `s` (dimensionless); `None` for other kinds.
    pub fn s(&self) -> Option<f64> {
        self.kind.s()
    }

    /// The octahedral-family parameter the geometry was built at (the requested one snapped by
    /// [`ShapeTolerances::effective_s`], default tolerances); `None` for other kinds.
    pub fn effective_s(&self) -> Option<f64> {
        self.s().map(|s| ShapeTolerances::default().effective_s(s))
    }

    /// The polyhedron, `None` for the sphere.
    pub fn polyhedron(&self) -> Option<&Polyhedron> {
        match &self.body {
            Body::Polyhedron(p) => Some(p),
            Body::Sphere { .. } => None,
        }
    }

    /// Face planes `n · x <= d` (body frame, `n` outward unit normal, `d` in `V_p^(1/3)`);
    /// empty for the sphere.
    pub fn planes(&self) -> &[Plane] {
        self.polyhedron().map_or(&[], |p| &p.planes)
    }

    /// Vertices (body frame, `V_p^(1/3)`); empty for the sphere.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        self.polyhedron().map_or(&[], |p| &p.vertices)
    }

    /// Faces as ordered polygons: `faces()[f]` are the vertex indices of the face on
    /// `planes()[f]`, counter-clockwise seen from outside. Empty for the sphere.
    pub fn faces(&self) -> &[Vec<usize>] {
        self.polyhedron().map_or(&[], |p| &p.faces)
    }

    /// Edges `[lo, hi]` (vertex indices), each once; the adjacent faces are
    /// [`Polyhedron::faces_of_edge`]. Empty for the sphere.
    pub fn edges(&self) -> &[[usize; 2]] {
        self.polyhedron().map_or(&[], |p| &p.edges)
    }

    /// Volume (`V_p`; 1 up to rounding).
    pub fn volume(&self) -> f64 {
        match &self.body {
            Body::Polyhedron(p) => p.volume,
            Body::Sphere { radius } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        }
    }

    /// Inradius (length unit V_p^(1/3)).
    pub fn inradius(&self) -> f64 {
        match &self.body {
            Body::Polyhedron(p) => p.inradius,
            Body::Sphere { radius } => *radius,
        }
    }

    /// Circumradius (length unit V_p^(1/3)); bounding-sphere radius for pair rejection.
    pub fn circumradius(&self) -> f64 {
        match &self.body {
            Body::Polyhedron(p) => p.circumradius,
            Body::Sphere { radius } => *radius,
        }
    }

    /// The three {100} axes (body frame) of cubic-symmetry shapes (cube, octahedral family).
    /// They are the body axes `x, y, z`, which are the outward normals of the {100} faces
    /// (for `s = 0` the octahedron's vertex directions).
    pub fn axes_100(&self) -> Option<[Vector3<f64>; 3]> {
        match self.kind {
            ShapeKind::Cube | ShapeKind::Octahedral { .. } => {
                Some([Vector3::x(), Vector3::y(), Vector3::z()])
            }
            _ => None,
        }
    }

    /// Edge-to-face ratio `l_e / l_f` of the octahedral family (paper Fig. 8c), dimensionless.
    ///
    /// Our reading (docs/design.md §4): `l_e` is the length of the <100> edge shared by two {100}
    /// faces, `l_f` the width of a {100} face (its extent along a <100> direction in its
    /// plane). With `a = 1`, for `s >= 1/2` the <100> edge runs from `-(2s-1)` to `2s-1`
    /// (`l_e = 2(2s-1)`) and the face spans `[-1, 1]` (`l_f = 2`); for `s <= 1/2` no two {100}
    /// faces meet (`l_e = 0`). Hence `l_e / l_f = max(0, 2s - 1)`, evaluated at the effective
    /// (built) `s`. `None` except for [`ShapeKind::Octahedral`] (use `s = 1` for the cube).
    pub fn edge_face_ratio(&self) -> Option<f64> {
        self.effective_s().map(|s| (2.0 * s - 1.0).max(0.0))
    }

    /// Minimum centroid separation `R_min = 2 r_in` of two touching grains of this shape
    /// (`V_p^(1/3)`), `r_in` the [`inradius`](Shape::inradius).
    ///
    /// Proof: two touching convex bodies with disjoint interiors have a separating plane,
    /// which is a supporting plane of each; the in-ball of radius `r_in` about each centroid
    /// lies inside its body, hence on its side of that plane, so each centroid is at least
    /// `r_in` from the plane and the two are at least `2 r_in` apart. The bound is attained
    /// face to face on an inradius-defining face (for the sphere by any contact).
    pub fn min_contact_separation(&self) -> f64 {
        2.0 * self.inradius()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Unscaled (a = 1) volume of the octahedral family, from the module doc's closed form.
    fn family_volume_a1(s: f64) -> f64 {
        if s <= 0.5 {
            4.0 / 3.0 * (2.0 * s + 1.0).powi(3) - 32.0 * s.powi(3)
        } else {
            8.0 - 32.0 / 3.0 * (1.0 - s).powi(3)
        }
    }

    /// Volume by the divergence theorem from vertices and faces, independent of the builder's
    /// own sum (fan about the face's first vertex, apex at the origin).
    fn volume_of(p: &Polyhedron) -> f64 {
        p.faces
            .iter()
            .map(|f| {
                let v0 = p.vertices[f[0]];
                (1..f.len() - 1)
                    .map(|t| v0.dot(&p.vertices[f[t]].cross(&p.vertices[f[t + 1]])) / 6.0)
                    .sum::<f64>()
            })
            .sum()
    }

    #[test]
    fn closed_form_radii() {
        let t = Shape::new(ShapeKind::Tetrahedron).unwrap();
        let edge = (6.0 * 2f64.sqrt()).cbrt();
        assert!((t.inradius() - edge / 24f64.sqrt()).abs() < 1e-13);
        assert!((t.circumradius() - edge * 6f64.sqrt() / 4.0).abs() < 1e-13);
        let c = Shape::new(ShapeKind::Cube).unwrap();
        assert!((c.inradius() - 0.5).abs() < 1e-14);
        assert!((c.circumradius() - 0.75f64.sqrt()).abs() < 1e-14);
        let sp = Shape::new(ShapeKind::Sphere).unwrap();
        assert!((sp.inradius() - (3.0 / (4.0 * PI)).cbrt()).abs() < 1e-15);
        assert!((sp.volume() - 1.0).abs() < 1e-14);
        let o = Shape::new(ShapeKind::Octahedral { s: 0.0 }).unwrap();
        let edge = (3.0 / 2f64.sqrt()).cbrt();
        assert!((o.inradius() - edge / 6f64.sqrt()).abs() < 1e-13);
        assert!((o.circumradius() - edge / 2f64.sqrt()).abs() < 1e-13);
    }

    #[test]
    fn family_matches_closed_form_volume_and_radii() {
        for k in 0..=40 {
            let s = k as f64 / 40.0;
            let sh = Shape::new(ShapeKind::Octahedral { s }).unwrap();
            let p = sh.polyhedron().unwrap();
            assert!((volume_of(p) - 1.0).abs() < 1e-12, "s = {s}");
            let lam = family_volume_a1(s).cbrt().recip();
            let r_in = lam * (1.0f64).min((2.0 * s + 1.0) / 3f64.sqrt());
            let r_out = if s <= 0.5 {
                lam * (1.0 + 4.0 * s * s).sqrt()
            } else {
                lam * (2.0 + (2.0 * s - 1.0).powi(2)).sqrt()
            };
            assert!((sh.inradius() - r_in).abs() < 1e-12, "s = {s}");
            assert!((sh.circumradius() - r_out).abs() < 1e-12, "s = {s}");
            assert!((sh.min_contact_separation() - 2.0 * r_in).abs() < 1e-12);
        }
    }

    #[test]
    fn snapping() {
        let tol = ShapeTolerances::default();
        assert_eq!(tol.effective_s(0.5e-7), 0.0);
        assert_eq!(tol.effective_s(0.5 + 0.5e-7), 0.5);
        assert_eq!(tol.effective_s(1.0 - 0.5e-7), 1.0);
        assert_eq!(tol.effective_s(0.3), 0.3);
        let sh = Shape::new(ShapeKind::Octahedral { s: 1.0 - 0.5e-7 }).unwrap();
        assert_eq!(sh.s(), Some(1.0 - 0.5e-7));
        assert_eq!(sh.effective_s(), Some(1.0));
        assert_eq!(sh.faces().len(), 6);
    }

    #[test]
    fn parse_and_display() {
        assert_eq!(ShapeKind::parse("octahedral", Some(0.5)), Ok(ShapeKind::Octahedral { s: 0.5 }));
        assert_eq!(ShapeKind::parse(" Cube ", None), Ok(ShapeKind::Cube));
        assert_eq!(ShapeKind::parse("octahedral", None), Err(ShapeParseError::MissingS));
        // The hint names no syntax: callers give s in their own way (`--s 0.5`, `octahedral:0.5`).
        let msg = ShapeParseError::MissingS.to_string();
        assert!(msg.contains("s in [0, 1]") && !msg.contains("octahedral:"), "{msg}");
        assert!(matches!(ShapeKind::parse("cube", Some(1.0)), Err(ShapeParseError::UnexpectedS(..))));
        assert!(matches!(ShapeKind::parse("dodecahedron", None), Err(ShapeParseError::UnknownName(_))));
        assert!(matches!(
            ShapeKind::parse("octahedral", Some(1.5)),
            Err(ShapeParseError::Geom(GeomError::ShapeParameter(_)))
        ));
        for k in [
            ShapeKind::Tetrahedron,
            ShapeKind::Cube,
            ShapeKind::Sphere,
            ShapeKind::Octahedral { s: 0.1 + 0.2 },
            ShapeKind::Octahedral { s: 0.0 },
        ] {
            let text = k.to_string();
            assert_eq!(text.parse::<ShapeKind>(), Ok(k), "{text}");
            assert_eq!(Shape::new(k).unwrap().name(), text.split(':').next().unwrap());
        }
        assert!(matches!("octahedral:x".parse::<ShapeKind>(), Err(ShapeParseError::BadNumber(_))));
        assert!("octahedral:NaN".parse::<ShapeKind>().is_err());
    }

    #[test]
    fn bad_s_is_an_error() {
        for s in [-0.1, 1.1, f64::NAN, f64::INFINITY, -1e-300] {
            match Shape::new(ShapeKind::Octahedral { s }) {
                Err(GeomError::ShapeParameter(x)) => assert!(x.is_nan() && s.is_nan() || x == s),
                other => panic!("s = {s}: {other:?}"),
            }
        }
    }
}
