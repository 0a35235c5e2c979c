//! The exact overlap-volume kernel (docs/design.md §3.3).
//!
//! For two grains A and B at poses (r_A, q_A), (r_B, q_B) the kernel returns the volume of the
//! intersection polyhedron I = A ∩ B and its exact first derivatives. Writing the faces of I
//! that lie on A's boundary as f ∈ ∂A ∩ ∂I (area A_f, A's outward unit normal n_f, centroid c_f):
//!
//! ```text
//!   dV/dr_A   =  S_ab = Σ_{f on A} A_f n_f            dV/dr_B = -dV/dr_A
//!   dV/dθ_A   =  Σ_{f on A} A_f (c_f - r_A) × n_f     (rotation of A about its centroid)
//!   dV/dθ_B   =  Σ_{f on B} A_f (c_f - r_B) × n_f
//! ```
//!
//! all in the lab frame; θ is a lab-frame rotation vector applied as q → exp(θ) q.
//!
//! # Method (polyhedra)
//! Everything is done in A's body frame. Each face polygon of A is clipped by B's half-spaces
//! and each face polygon of B by A's half-spaces (Sutherland–Hodgman on convex polygons). The
//! surviving pieces are exactly the faces of I, each tagged by its owner, so the area vectors,
//! first moments and the volume (divergence theorem, V = (1/3) Σ_f A_f n_f·(x_f - o) about a
//! point o on I, which keeps the sum free of cancellation for thin overlaps) follow without
//! building I's topology. No heap allocation: fixed-size stack buffers (see the limits below).
//!
//! Early exits, cheapest first: bounding spheres (circumradii); then the face plane of A most
//! likely to separate (B's centroid farthest outside), before any of B's planes is
//! transformed; then the plane of B with A's centroid farthest outside (a plane with the other
//! centroid inside cannot separate). Both use the other grain's support function
//! h(u) = max_v u·v ([`crate::Polyhedron::support_point`]: O(1) closed form for the cubic
//! shapes, whose vertices are one orbit of the signed permutations of the axes). For shapes
//! with many vertices and faces (the octahedral family with 0 < s < 1) a GJK separating-axis
//! search on the Minkowski difference follows, started on the centre line; it rejects only
//! with a certificate (an axis with a gap above the support slack plus
//! [`OverlapTol::coplanar`] L), so it never rejects an overlapping pair, and it is skipped
//! when a point of one grain is found inside the other. For those shapes the centre-line axis
//! is tried first, on the lab-frame poses, and when both grains' planes are orbits of the
//! cubic group ([`crate::PlaneOrbit`]: the {100} and {111} planes) the two face-plane tests,
//! the inside-point hints and the search run in `orbit_screen` with O(1) plane tests (the
//! farthest plane from a point is max(max_k |x_k| - d_100, (|x|+|y|+|z|)/√3 - d_111)) instead
//! of loops over the 14 planes; their certificates add the orbit's slack to the margin, so
//! the pairs they reject are the same up to pairs within ~1e-14 L of touching, which the exact
//! stages then reject. Then every face plane of either grain, from bit masks of
//! which vertices of the other grain lie outside which plane (the masks then also drive the
//! clipping: a face with all vertices outside one plane is dropped, one with all vertices
//! inside is kept whole, and only planes that cut a face are clipped against). Only planes
//! that meet the other grain can carry a face of I, so the others are skipped. Grains
//! separated only by an edge-edge plane (about 1 rejected pair in 10 at random poses) are
//! caught, when no vertex of either lies in the other, by clipping every edge of each grain
//! as a parameter interval by the other's planes (every vertex of I lies on an edge of A or
//! B, so no edge meeting the other grain means I is empty); this test errs towards "meets"
//! under rounding (margins [`OverlapTol::coplanar`]), leaving those pairs to the clipping.
//! A Gauss-map edge-edge test was tried earlier and cost overlapping pairs more than it saved.
//!
//! # Nearly parallel and coincident faces
//! Where a face i of A and a face j of B are nearly parallel (|n_i ∓ n_j| below
//! [`OverlapTol::near_parallel`]), the line where they cross is ill-conditioned (its position
//! moves by ε L / tilt under rounding). Clipping face i by plane j and face j by plane i
//! independently would then split the two faces along two different lines and leave a strip
//! counted twice or not at all. Instead both faces are split by one shared plane
//! Q = {x : (n_j ∓ n_i)·x = d_j ∓ d_i}, which on either face's plane coincides with the other
//! face's plane, so the split is consistent to rounding.
//!
//! Tie rule for coincident planes (|n_i ∓ n_j| ≤ [`OverlapTol::coplanar`] and
//! |d_i ∓ d_j| ≤ coplanar · L, L the larger circumradius):
//! - same outward normal (the two grains share a face plane, on the same side): the common
//!   piece is kept exactly once, as a face of **A** (B's coincident face is dropped). V is
//!   exact; the gradient is the one-sided derivative for A moving inward (the derivative is
//!   discontinuous there, and either piece gives a valid one-sided value). Swapping A and B
//!   therefore moves that piece to the other grain: V is symmetric, the gradients at an exact
//!   coincidence are not.
//! - opposite normals (the grains touch face to face): I lies in a slab of width at most
//!   coplanar · L, its volume is reported as zero (no overlap).
//!
//! # Limits
//! A polyhedron may have at most [`MAX_FACES`] faces and [`MAX_VERTS`] vertices, and a face at
//! most `MAX_POLY - MAX_FACES` vertices; larger ones give [`GeomError::UnsupportedPair`]. All
//! shapes of [`crate::shape`] are far below (at most 14 faces, 24 vertices, 8 per face).

mod poly;
mod sphere;

pub mod bench_support;

use nalgebra::Vector3;

use crate::{Body, GeomError, Pose, Shape};

pub use poly::{MAX_FACES, MAX_POLY, MAX_VERTS};

/// The overlap of grains A and B, all vectors in the lab frame.
///
/// `dv_dr_a` = dV/dr_A = sum over the faces f of I = A ∩ B lying on A's boundary of A_f n_f
/// (n_f A's outward normal); dV/dr_B = -dv_dr_a. It is also the contact's area vector S_ab.
/// `dv_dtheta_a` = dV/dθ_A = sum_f A_f (c_f - r_A) x n_f for a rotation of A about its own
/// centroid (lab-frame rotation vector); `dv_dtheta_b` likewise for B with B's faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// Intersection volume V_ab (unit V_p).
    pub volume: f64,
    /// dV/dr_A (area unit V_p^(2/3)); equals the area vector S_ab; dV/dr_B = -this.
    pub dv_dr_a: Vector3<f64>,
    /// dV/dθ_A about A's centroid (unit V_p).
    pub dv_dtheta_a: Vector3<f64>,
    /// dV/dθ_B about B's centroid (unit V_p).
    pub dv_dtheta_b: Vector3<f64>,
    /// Bit f set when face f of A (index into A's `Polyhedron::faces`) bounds I with positive area.
    pub faces_a: u64,
    /// Bit f set when face f of B bounds I with positive area.
    pub faces_b: u64,
}

impl Overlap {
    /// Pair energy E_ab = 0.25 Y V_ab² / V_p (unit Y V_p), with `y` the elastic modulus Y and
    /// `vp` the grain volume V_p.
    #[inline]
    pub fn energy(&self, y: f64, vp: f64) -> f64 {
        0.25 * y * self.volume * self.volume / vp
    }

    /// dE/dV = 0.5 Y V / V_p, the factor turning volume gradients into force and torque.
    #[inline]
    fn de_dv(&self, y: f64, vp: f64) -> f64 {
        0.5 * y * self.volume / vp
    }

    /// Force on A, F_A = -dE/dr_A = -(0.5 Y V / V_p) dV/dr_A (lab frame, unit Y V_p^(2/3)).
    /// The force on B is `-force_on_a` (see [`Overlap::force_on_b`]).
    #[inline]
    pub fn force_on_a(&self, y: f64, vp: f64) -> Vector3<f64> {
        -self.de_dv(y, vp) * self.dv_dr_a
    }

    /// Force on B, F_B = -F_A.
    #[inline]
    pub fn force_on_b(&self, y: f64, vp: f64) -> Vector3<f64> {
        self.de_dv(y, vp) * self.dv_dr_a
    }

    /// Torque on A about A's centroid, τ_A = -dE/dθ_A = -(0.5 Y V / V_p) dV/dθ_A
    /// (lab frame, unit Y V_p).
    #[inline]
    pub fn torque_on_a(&self, y: f64, vp: f64) -> Vector3<f64> {
        -self.de_dv(y, vp) * self.dv_dtheta_a
    }

    /// Torque on B about B's centroid, τ_B = -(0.5 Y V / V_p) dV/dθ_B (lab frame, unit Y V_p).
    #[inline]
    pub fn torque_on_b(&self, y: f64, vp: f64) -> Vector3<f64> {
        -self.de_dv(y, vp) * self.dv_dtheta_b
    }

    /// Contact depth δ = V_ab / |S_ab| (length unit V_p^(1/3)), S_ab = `dv_dr_a`.
    /// `f64::INFINITY` when |S_ab| = 0 with V > 0 (one grain entirely inside the other).
    #[inline]
    pub fn depth(&self) -> f64 {
        let s = self.dv_dr_a.norm();
        if s > 0.0 {
            self.volume / s
        } else {
            f64::INFINITY
        }
    }
}

/// Tolerances of the polyhedral kernel. Distances are relative to the pair's length scale
/// L = max(R_A, R_B) (circumradii); normal differences are of unit vectors (≈ angles in rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlapTol {
    /// Two planes (one of each grain) are coincident when |n_i ∓ n_j| ≤ `coplanar` and
    /// |d_i ∓ d_j| ≤ `coplanar` · L (see the tie rule in the module doc). Default 64 ε ≈ 1.4e-14:
    /// a few times the rounding of transforming B's planes into A's frame.
    pub coplanar: f64,
    /// A face pair with |n_i ∓ n_j| < `near_parallel` (≈ tilt in rad) is split by the shared
    /// plane Q (module doc). Default 1e-2: above it independent clipping is already consistent
    /// to ε L / 1e-2, below it the crossing line grows ill-conditioned.
    pub near_parallel: f64,
    /// A face's bit is set in `faces_a` / `faces_b` when its piece of I has an area above
    /// `face_area` × (total surface area of I), relative. Default 1e-12: rounding slivers
    /// (area ~ ε L²) along coincident edges do not count as bounding faces.
    pub face_area: f64,
}

impl Default for OverlapTol {
    fn default() -> Self {
        OverlapTol { coplanar: 64.0 * f64::EPSILON, near_parallel: 1e-2, face_area: 1e-12 }
    }
}

/// Overlap of two grains, `Ok(None)` when they do not overlap (V_ab = 0).
///
/// Polyhedron pairs use the clipping kernel with [`OverlapTol::default`]; sphere pairs the
/// analytic lens. A sphere with a polyhedron is `Err(GeomError::UnsupportedPair)`.
#[inline]
pub fn overlap(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose) -> Result<Option<Overlap>, GeomError> {
    overlap_with(a, pa, b, pb, &OverlapTol::default())
}

/// [`overlap`] with explicit tolerances.
pub fn overlap_with(
    a: &Shape,
    pa: &Pose,
    b: &Shape,
    pb: &Pose,
    tol: &OverlapTol,
) -> Result<Option<Overlap>, GeomError> {
    match (&a.body, &b.body) {
        (Body::Polyhedron(ha), Body::Polyhedron(hb)) => poly::poly_poly(ha, pa, hb, pb, tol),
        _ => not_poly_poly(a, pa, b, pb),
    }
}

/// [`overlap_with`] for pairs that are not two polyhedra, out of line: the polyhedron path then
/// needs no stack frame of its own (its calls become tail calls).
#[inline(never)]
fn not_poly_poly(a: &Shape, pa: &Pose, b: &Shape, pb: &Pose) -> Result<Option<Overlap>, GeomError> {
    match (&a.body, &b.body) {
        (Body::Sphere { radius: ra }, Body::Sphere { radius: rb }) => {
            Ok(sphere::sphere_sphere(*ra, pa, *rb, pb))
        }
        _ => Err(GeomError::UnsupportedPair(format!("{:?}", a.kind), format!("{:?}", b.kind))),
    }
}
