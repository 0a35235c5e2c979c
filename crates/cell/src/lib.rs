//! The periodic triclinic cell of jamflow and the periodic-image pair search.
//!
//! Conventions (docs/design.md §3.2): lengths in V_p^(1/3) (V_p = 1), the cell is described by its
//! metric g = h^T h (symmetric positive definite, 6 degrees of freedom), positions by
//! fractional coordinates s with r = h~ s, where h~ = g^(1/2) is the symmetric square root
//! (columns are lattice vectors) and V = sqrt(det g). Strain eps = 0.5 (h0^-T g h0^-1 - I),
//! eps_V = det(h~)/det(h0) - 1; stresses compression positive, in Y.
//!
//! - [`Cell`]: g, h~, h~^-1, V; Cartesian <-> fractional; perpendicular widths; strain; the
//!   Cartesian <-> contravariant stress transforms; the derivative of h~ = g^(1/2)
//!   ([`Cell::dh_dg`]) and its adjoint for chain rules ([`Cell::grad_g_from_grad_h`]).
//! - [`pairs_within`]: every periodic image pair within a cutoff by an O(N) cell list, equal
//!   to [`pairs_brute_force`]; correct in strongly sheared and thin cells and for cutoffs
//!   larger than the cell. [`pairs_within_radii`]: per-pair cutoffs r_i + r_j.
//! - [`NeighborList`]: Verlet list with a skin and a rebuild test that is provably safe while
//!   the cell shrinks and shears (proof in the [`neighbor`] module doc).
//!
//! ```
//! use cell::{Cell, pairs_within, pairs_brute_force};
//! use nalgebra::{Matrix3, Vector3};
//! // a cell tilted by 60 degrees: b = (tan 60°, 1, 0)
//! let h = Matrix3::new(1.0, 3f64.sqrt(), 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
//! let cell = Cell::from_lattice_vectors(h).unwrap();
//! let frac = vec![Vector3::new(0.1, 0.2, 0.3), Vector3::new(2.9, -0.4, 0.5)];
//! let pairs = pairs_within(&cell, &frac, 1.2);
//! assert_eq!(pairs, pairs_brute_force(&cell, &frac, 1.2));
//! for p in &pairs {
//!     assert!(p.separation(&cell, &frac).norm() < 1.2);
//! }
//! ```

// NaN must fail the input checks, so `!(x > 0.0)` is deliberate throughout.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench_support;
mod cell;
mod error;
mod linalg;
pub mod neighbor;
mod pairs;

pub use cell::{
    independent_gradient, matrix_from_sym6, sym6_from_matrix, Cell, CellTolerances, SYM6_INDEX,
};
pub use error::CellError;
pub use linalg::{min_singular_value, spectral_norm, sym_eigen, SymEigen};
pub use neighbor::{NeighborList, NeighborListConfig};
pub use pairs::{
    brute_force, check_images, is_lexicographically_positive, pairs_brute_force, pairs_brute_force_radii,
    pairs_within, pairs_within_radii, pairs_within_with, try_pairs_within, ImagePair, PairCutoff,
    PairSearchConfig, PairSearchStats,
};
