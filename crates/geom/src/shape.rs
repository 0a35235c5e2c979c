//! The grain shapes, each scaled to unit volume (DESIGN §4).
//!
//! CONTRACT (types fixed; implementation in progress): see the helper prompt.

use nalgebra::Vector3;

use crate::{GeomError, Polyhedron};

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

impl Shape {
    /// Build the unit-volume shape of `kind`; `s` outside [0, 1] is an error.
    pub fn new(kind: ShapeKind) -> Result<Shape, GeomError> {
        let _ = kind;
        unimplemented!("shape construction in progress")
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
    pub fn axes_100(&self) -> Option<[Vector3<f64>; 3]> {
        match self.kind {
            ShapeKind::Cube | ShapeKind::Octahedral { .. } => {
                Some([Vector3::x(), Vector3::y(), Vector3::z()])
            }
            _ => None,
        }
    }
}
