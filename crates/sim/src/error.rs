//! The crate's error type.

/// Errors of the engine: bad input to a protocol or objective, and failures of the layers
/// below (cell, pair search, overlap kernel). A minimizer that does not converge is *not* an
/// error: it returns a [`crate::minimize::Report`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An argument is out of its documented range.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The cell rejected a metric or a length.
    #[error("cell: {0}")]
    Cell(#[from] cell::CellError),
    /// The packing rejected its state or its evaluation failed (overlap kernel, pair search).
    #[error("packing: {0}")]
    Packing(#[from] packing::PackingError),
    /// A shape could not be built.
    #[error("shape: {0}")]
    Geom(#[from] geom::GeomError),
}
