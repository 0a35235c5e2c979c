//! The crate's error type and the located diagnostics of the schema stage.
//!
//! A [`Diagnostic`] names a file, a 1-based line and column, and a message that says what was
//! found and what was expected. Loading collects every problem it can find into
//! [`Diagnostics`] before failing, so a user fixes a study in one pass.

use std::fmt;
use std::path::PathBuf;

/// One located problem in an input file.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Diagnostic {
    /// The file as it was named (relative to the working directory or absolute).
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file.display(), self.line, self.column, self.message)
    }
}

/// Every problem found while loading, in file order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// Sort by file, line, column and drop exact duplicates (a value inherited by several
    /// studies is reported once).
    pub fn normalize(&mut self) {
        self.0.sort();
        self.0.dedup();
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            writeln!(f, "{d}")?;
        }
        let n = self.0.len();
        write!(f, "{n} problem{} found", if n == 1 { "" } else { "s" })
    }
}

/// A number for a message: as written for ordinary magnitudes, in exponent form outside
/// [1e-4, 1e9) (so 1e-300 is not three hundred digits).
pub fn show_f64(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Errors of the pipeline library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The pipeline or a study file is malformed; every problem found is listed.
    #[error("invalid pipeline input:\n{0}")]
    Invalid(Diagnostics),
    /// A file or directory could not be read or written. The I/O error is part of the
    /// message and deliberately not the error's `source()`, so a chain printed with `{:#}`
    /// shows it once.
    #[error("{path}: {error}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A `--target` names no figure, table, study or task of the plan.
    #[error("unknown target `{name}`; known targets: {known}")]
    UnknownTarget {
        /// The requested name.
        name: String,
        /// The valid target names, comma separated.
        known: String,
    },
    /// `cache gc` needs the cache idle but a run holds it.
    #[error("cache {0} is in use by a running pipeline; retry when it has finished")]
    CacheBusy(PathBuf),
    /// A cache file exists but does not parse (a damaged entry; `cache verify` reports it).
    #[error("cache file {path} is damaged: {message}")]
    CacheCorrupt {
        /// The damaged file.
        path: PathBuf,
        /// What did not parse.
        message: String,
    },
    /// An environment variable the pipeline reads holds an unusable value.
    #[error("environment variable {var}={value:?}: {expected}")]
    BadEnv {
        /// The variable.
        var: &'static str,
        /// Its value (lossily decoded).
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// The cache directory, named by an environment variable, cannot be used.
    #[error("{error} (the cache directory {dir} comes from {var})")]
    EnvCacheDir {
        /// The variable.
        var: &'static str,
        /// The directory it names.
        dir: PathBuf,
        /// What went wrong.
        error: Box<Error>,
    },
    /// A plan built by hand (not from YAML) is inconsistent: a cycle, a duplicate name, a
    /// dependency out of range.
    #[error("inconsistent task graph: {0}")]
    Graph(String),
}

impl Error {
    /// True when the error is the user's input (exit code 2 in the binary), false for
    /// environment failures (I/O, a busy cache).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::EnvCacheDir { error, .. } => error.is_bad_input(),
            e => {
                matches!(e, Error::Invalid(_) | Error::UnknownTarget { .. } | Error::BadEnv { .. })
            }
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io { path: path.into(), error: source }
    }
}

/// Convenience alias.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Whether an I/O error says the file system is full or the user's quota is exhausted.
pub fn io_storage_full(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded)
}

/// Whether `e` or a cause in its chain is a full file system (or an exhausted quota): an
/// [`std::io::Error`] of that kind, this crate's [`Error::Io`] holding one, or, for errors
/// that reached here as text, the C library's message for it (ENOSPC, EDQUOT).
pub fn is_storage_full(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(c) = cur {
        if let Some(io) = c.downcast_ref::<std::io::Error>() {
            if io_storage_full(io) {
                return true;
            }
        }
        if let Some(Error::Io { error, .. }) = c.downcast_ref::<Error>() {
            if io_storage_full(error) {
                return true;
            }
        }
        let text = c.to_string();
        if ["No space left on device", "Disk quota exceeded"].iter().any(|m| text.contains(m)) {
            return true;
        }
        cur = c.source();
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_file_system_is_recognised_through_the_chain() {
        let full = std::io::Error::from_raw_os_error(28);
        assert!(is_storage_full(&full));
        assert!(is_storage_full(&Error::io(
            "/x/cache/entries",
            std::io::Error::from_raw_os_error(28)
        )));
        assert!(is_storage_full(&Error::io("/x", std::io::Error::from_raw_os_error(122))));
        assert!(!is_storage_full(&Error::io("/x", std::io::Error::from_raw_os_error(20))));
        #[derive(Debug, thiserror::Error)]
        #[error("writing state.json")]
        struct Wrapped(#[source] std::io::Error);
        assert!(is_storage_full(&Wrapped(std::io::Error::from_raw_os_error(28))));
        let text: Box<dyn std::error::Error + Send + Sync> =
            "polars: No space left on device (os error 28)".into();
        assert!(is_storage_full(text.as_ref()));
    }

    #[test]
    fn an_io_error_prints_its_cause_once_in_a_full_chain() {
        let e = Error::io("/tmp/afile/cache", std::io::Error::from_raw_os_error(20));
        // What anyhow's `{:#}` prints: every message of the chain joined by ": ".
        let mut shown = e.to_string();
        let mut cur = std::error::Error::source(&e);
        while let Some(c) = cur {
            shown.push_str(&format!(": {c}"));
            cur = c.source();
        }
        assert!(shown.starts_with("/tmp/afile/cache: "), "{shown}");
        assert_eq!(shown.matches("os error 20").count(), 1, "{shown}");
    }
}
