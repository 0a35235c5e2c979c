//! The crate's one error type.

/// Errors of the analysis: malformed input (mismatched lengths, bad indices, non-finite numbers,
/// a singular cell) or settings out of range. Context is carried as data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Two inputs that must have the same length do not.
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A contact names a grain that does not exist.
    #[error("contact {contact} names grain {grain}, but there are only {n} grains")]
    GrainIndex {
        /// Index of the contact in the contact list.
        contact: usize,
        /// The offending grain index.
        grain: usize,
        /// Number of grains.
        n: usize,
    },
    /// A contact's face mask names a face the shape does not have.
    #[error("contact {contact}: face mask {mask:#x} names faces beyond the shape's {n_faces}")]
    FaceMask {
        /// Index of the contact.
        contact: usize,
        /// The offending mask.
        mask: u64,
        /// Number of faces of the shape.
        n_faces: usize,
    },
    /// A number that must be finite is not.
    #[error("{what} (index {index}) is not finite")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Index of the offending entry (grain, sample, ...).
        index: usize,
    },
    /// The cell matrix is singular or left-handed (det h <= 0).
    #[error("cell matrix has det h = {0}; it must be positive")]
    BadCell(f64),
    /// A setting is out of its documented range.
    #[error("bad setting {name}: {reason}")]
    Setting {
        /// Field name.
        name: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// A fit or integral has too few samples.
    #[error("{what}: needs at least {needed} samples, got {got}")]
    TooFewSamples {
        /// Which computation.
        what: &'static str,
        /// Minimum.
        needed: usize,
        /// Given.
        got: usize,
    },
    /// Evaluating the packing's contacts failed. Its message is part of this one and not also
    /// the `source()`, so that a cause chain printed with `{:#}` names it once.
    #[error("evaluating the packing: {0}")]
    Packing(packing::PackingError),
}

impl From<packing::PackingError> for AnalysisError {
    fn from(e: packing::PackingError) -> Self {
        AnalysisError::Packing(e)
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;

/// Check that every entry is finite.
pub(crate) fn check_finite(what: &'static str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite { what, index }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error;

    #[test]
    fn a_wrapped_packing_error_is_printed_once() {
        let inner = packing::PackingError::NonFinite { grain: 3 };
        let e = AnalysisError::from(inner.clone());
        assert_eq!(e.to_string(), format!("evaluating the packing: {inner}"));
        assert!(e.source().is_none());
    }
}
