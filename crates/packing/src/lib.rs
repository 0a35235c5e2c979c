//! Packing state, its mechanical evaluation, and its file format.
//!
//! - [`Packing`]: N grains of one [`geom::Shape`] in a periodic [`cell::Cell`], at fractional
//!   coordinates s_i (lab centroid r_i = h~ s_i, h~ = g^(1/2)) with orientations q_i
//!   (body -> lab), plus [`Meta`] (p_ext, cell mode, seed, code version, extras).
//! - [`evaluate`]: every overlapping periodic image pair, the energy U = Σ 0.25 Y V_ab² / V_p,
//!   forces and torques, the internal stress σ_int = (1/V) Σ F_{a<-b} ⊗ (r_a - r_b)
//!   (compression positive), p_int, τ_max, Z and the mean contact depth ⟨δ⟩.
//! - [`xyz`]: the extended XYZ text format that ASE and OVITO read; strings only, no file I/O.
//!
//! Units (docs/design.md §3.1): Y = 1, V_p = 1, lengths in V_p^(1/3), energies in Y V_p, stresses in Y.
//! All vectors are in the lab (Cartesian) frame unless called fractional.
//!
//! ```
//! use nalgebra::{UnitQuaternion, Vector3};
//! let shape = geom::Shape::new(geom::ShapeKind::Sphere).unwrap();
//! let cell = cell::Cell::cubic(4.0);
//! // Two unit-volume spheres (radius 0.620) 1.1 apart along x: they overlap.
//! let s = vec![Vector3::new(0.1, 0.5, 0.5), Vector3::new(0.1 + 1.1 / 4.0, 0.5, 0.5)];
//! let q = vec![UnitQuaternion::identity(); 2];
//! let p = packing::Packing::new(shape, cell, s, q).unwrap();
//! let ev = packing::evaluate(&p).unwrap();
//! assert_eq!(ev.n_contacts, 1);
//! assert!(ev.p_int > 0.0); // compression positive
//! let text = packing::xyz::to_xyz(&p).unwrap();
//! let back = packing::xyz::from_xyz(&text).unwrap();
//! assert_eq!(packing::xyz::to_xyz(&back).unwrap(), text);
//! ```

mod evaluate;
mod state;
pub mod xyz;

pub use evaluate::{candidate_pairs, evaluate, evaluate_pairs, Contact, Evaluation};
pub use state::{CellMode, Meta, Packing};

/// The largest number of grains N a packing file may declare and a jam may be asked for
/// (`sim::protocol::initial_state`). Why a bound: N comes from user input and sizes
/// allocations before any grain is read; the studies use N <= 1600, and a jam of 10^6 grains
/// is already days of work.
pub const MAX_GRAINS: usize = 1_000_000;

/// Errors of packing construction and evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PackingError {
    /// `s` and `q` have different lengths.
    #[error("{positions} positions but {orientations} orientations")]
    LengthMismatch {
        /// Number of fractional coordinates.
        positions: usize,
        /// Number of orientations.
        orientations: usize,
    },
    /// A packing needs at least one grain.
    #[error("a packing needs at least one grain")]
    Empty,
    /// Y or V_p is not finite and positive.
    #[error("{name} = {value} must be finite and positive")]
    BadParameter {
        /// "Y" or "V_p".
        name: &'static str,
        /// The value.
        value: f64,
    },
    /// A coordinate or quaternion component of a grain is not finite.
    #[error("grain {grain} has a non-finite coordinate or orientation")]
    NonFinite {
        /// Grain index.
        grain: usize,
    },
    /// A pair of a given pair list names a grain that does not exist.
    #[error("pair ({i}, {j}) out of range for {n} grains")]
    PairIndex {
        /// First index.
        i: usize,
        /// Second index.
        j: usize,
        /// Number of grains.
        n: usize,
    },
    /// A pair of a given pair list is a grain with itself at zero lattice shift.
    #[error("pair ({i}, {i}) with zero shift: a grain does not overlap itself")]
    SelfPair {
        /// The grain.
        i: usize,
    },
    /// The pair search failed (e.g. a cell far too small for the cutoff).
    #[error("pair search: {0}")]
    Cell(cell::CellError),
    /// The overlap kernel failed on a pair. (The kernel's error is part of the message, not a
    /// `source()`: a cause chain printed with `{:#}` names it once.)
    #[error("overlap of grains {i} and {j} (image shift {shift:?}): {error}")]
    Kernel {
        /// Grain a.
        i: usize,
        /// Grain b.
        j: usize,
        /// Lattice shift of b's image.
        shift: [i32; 3],
        /// The kernel's error.
        error: geom::GeomError,
    },
}

#[cfg(test)]
mod testutil;

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error;

    #[test]
    fn a_kernel_error_is_printed_once() {
        let error = geom::GeomError::UnsupportedPair("Sphere".into(), "Cube".into());
        let e = PackingError::Kernel { i: 1, j: 2, shift: [0, 0, 1], error: error.clone() };
        assert_eq!(e.to_string(), format!("overlap of grains 1 and 2 (image shift [0, 0, 1]): {error}"));
        assert!(e.source().is_none());
    }
}
