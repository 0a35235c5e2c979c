//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong when building a cell or searching for pairs.
/// Context travels as data (the offending value, index or bound).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CellError {
    /// A matrix entry is NaN or infinite.
    #[error("{what} has a non-finite entry at ({row}, {col}): {value}")]
    NonFiniteMatrix {
        /// Which matrix ("metric", "lattice vectors", ...).
        what: &'static str,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry.
        value: f64,
    },
    /// The metric is not symmetric within tolerance.
    #[error("metric is not symmetric: max |g_ij - g_ji| = {asymmetry:e} exceeds {tolerance:e} (relative to max |g_ij|)")]
    NotSymmetric {
        /// max |g_ij - g_ji| / max |g_ij|.
        asymmetry: f64,
        /// The allowed relative asymmetry.
        tolerance: f64,
    },
    /// The metric has a non-positive eigenvalue.
    #[error("metric is not positive definite: smallest eigenvalue {min_eigenvalue:e} (largest {max_eigenvalue:e})")]
    NotPositiveDefinite {
        /// Smallest eigenvalue of g, in V_p^(2/3).
        min_eigenvalue: f64,
        /// Largest eigenvalue of g, in V_p^(2/3).
        max_eigenvalue: f64,
    },
    /// The metric is so ill-conditioned that h~^-1 would be meaningless.
    #[error("metric is ill-conditioned: eigenvalue ratio {ratio:e} is below {tolerance:e}")]
    IllConditioned {
        /// Smallest / largest eigenvalue of g.
        ratio: f64,
        /// The smallest accepted ratio.
        tolerance: f64,
    },
    /// Lattice vectors are singular or left-handed (det h <= 0).
    #[error("lattice vectors must be right-handed and independent: det h = {det:e}")]
    NotRightHanded {
        /// det h, in V_p.
        det: f64,
    },
    /// A length (cube edge, cutoff, skin, radius) is negative, zero where that is not allowed, or not finite.
    #[error("invalid {what}: {value} (must be finite and {requirement})")]
    InvalidLength {
        /// Which length.
        what: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy ("> 0", ">= 0").
        requirement: &'static str,
    },
    /// A fractional coordinate is not finite or is too far from the cell for integer image shifts.
    #[error("fractional coordinate of grain {index} is invalid: {value} (must be finite with |s| <= {limit:e})")]
    InvalidCoordinate {
        /// Grain index.
        index: usize,
        /// The offending component.
        value: f64,
        /// The largest accepted |s_k|.
        limit: f64,
    },
    /// A per-grain array has the wrong length.
    #[error("{what} has {got} entries, expected {expected} (one per grain)")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of grains.
        expected: usize,
    },
    /// The cutoff reaches so many periodic images that the search would not terminate in reasonable time.
    #[error("cutoff {cutoff} reaches {images:e} periodic images per grain (limit {limit:e}): the cell is far too small for this cutoff")]
    TooManyImages {
        /// The (largest) pair cutoff, in V_p^(1/3).
        cutoff: f64,
        /// Image cells to visit per grain.
        images: f64,
        /// The accepted maximum.
        limit: f64,
    },
}
