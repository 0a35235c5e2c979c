//! The crate's error type.

/// Errors of the engine: bad input to a protocol or objective, and failures of the layers
/// below (cell, pair search, overlap kernel). A minimizer that does not converge is *not* an
/// error: it returns a [`crate::minimize::Report`].
///
/// The message of a wrapped error is part of this error's message and is not also its
/// `source()`, so that a cause chain printed with `{:#}` names it once.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An argument is out of its documented range.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The cell rejected a metric or a length.
    #[error("cell: {0}")]
    Cell(cell::CellError),
    /// The packing rejected its state or its evaluation failed (overlap kernel, pair search).
    #[error("packing: {0}")]
    Packing(packing::PackingError),
    /// A shape could not be built.
    #[error("shape: {0}")]
    Geom(geom::GeomError),
}

impl From<cell::CellError> for SimError {
    fn from(e: cell::CellError) -> Self {
        SimError::Cell(e)
    }
}

impl From<packing::PackingError> for SimError {
    fn from(e: packing::PackingError) -> Self {
        SimError::Packing(e)
    }
}

impl From<geom::GeomError> for SimError {
    fn from(e: geom::GeomError) -> Self {
        SimError::Geom(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error;

    #[test]
    fn a_wrapped_error_is_printed_once() {
        let inner = packing::PackingError::Cell(cell::CellError::InvalidLength { what: "cube edge", value: -1.0, requirement: "> 0" });
        let e = SimError::from(inner.clone());
        assert_eq!(e.to_string(), format!("packing: {inner}"));
        assert!(e.source().is_none());
        let g = SimError::from(geom::GeomError::ShapeParameter(2.0));
        assert_eq!(g.to_string(), "shape: shape parameter s = 2 is outside [0, 1]");
        assert!(g.source().is_none() && SimError::from(cell::CellError::NotRightHanded { det: 0.0 }).source().is_none());
    }
}
