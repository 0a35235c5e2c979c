//! Grain geometry: convex shapes of unit volume and the exact overlap-volume kernel.
//!
//! Units (the project's contract, ARCHITECTURE.md): elastic modulus `Y = 1`, grain volume
//! `V_p = 1`; lengths in `V_p^(1/3)`, energies in `Y V_p`. Everything here is in the lab
//! (Cartesian) frame unless a name says "body". Orientations are unit quaternions mapping body
//! to lab. This crate knows nothing of periodic cells, energies summed over packings, or files.

pub mod overlap;
pub mod polyhedron;
pub mod shape;

pub use overlap::{overlap, overlap_with, Overlap, OverlapTol};
pub use polyhedron::{Plane, PlaneOrbit, Polyhedron, Support};
pub use shape::{Body, Shape, ShapeKind, ShapeParseError, ShapeTolerances};

use nalgebra::{UnitQuaternion, Vector3};

/// Errors of shape construction and of the overlap kernel's dispatch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeomError {
    /// A set of planes does not bound a proper convex solid.
    #[error("degenerate polyhedron: {0}")]
    Degenerate(String),
    /// The octahedral-family shape parameter is outside [0, 1] or not finite.
    #[error("shape parameter s = {0} is outside [0, 1]")]
    ShapeParameter(f64),
    /// The kernel has no exact overlap volume for this pair of shapes.
    #[error("no overlap kernel for the pair {0} / {1}")]
    UnsupportedPair(String, String),
}

/// Pose of a grain in the lab frame: centroid position `r` (length unit `V_p^(1/3)`) and
/// orientation `q` (body -> lab).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Centroid, lab frame.
    pub r: Vector3<f64>,
    /// Rotation body -> lab.
    pub q: UnitQuaternion<f64>,
}

impl Pose {
    /// A pose from a centroid and an orientation.
    pub fn new(r: Vector3<f64>, q: UnitQuaternion<f64>) -> Self {
        Pose { r, q }
    }
}
