//! The crate's typed errors: one enum for tables, one for figures.

use std::path::PathBuf;

/// What went wrong while building, writing or reading a table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A column was given with a different number of values than the others.
    #[error("table `{table}`: column `{column}` has {got} values, expected {expected}")]
    LengthMismatch { table: &'static str, column: String, expected: usize, got: usize },
    /// A row was pushed with the wrong number of values.
    #[error("table `{table}`: row has {got} values, the table has {expected} columns")]
    RowWidth { table: &'static str, expected: usize, got: usize },
    /// A value or column does not have the declared type.
    #[error("table `{table}`: column `{column}` is declared {expected}, got {got}")]
    TypeMismatch { table: &'static str, column: String, expected: &'static str, got: String },
    /// A column named in the input is not declared in the table's dictionary.
    #[error("table `{table}`: unknown column `{column}`")]
    UnknownColumn { table: &'static str, column: String },
    /// A declared column was not given (or is absent from a file read back).
    #[error("table `{table}`: missing column `{column}`")]
    MissingColumn { table: &'static str, column: String },
    /// A non-nullable column holds a null.
    #[error("table `{table}`: column `{column}` is not nullable but row {row} is null")]
    NullInRequired { table: &'static str, column: String, row: usize },
    /// The file name's table is not one this crate declares.
    #[error("unknown table `{0}`")]
    UnknownTable(String),
    /// Filesystem error, with the path it concerns.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An error reported by polars (writing or reading CSV / Parquet), with the path.
    #[error("{path}: polars: {message}")]
    Polars { path: PathBuf, message: String },
}

/// What went wrong while drawing a figure. Empty or non-finite data is *not* an error: the panel
/// says "no data" instead.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// Parallel input arrays of one series differ in length.
    #[error("figure {figure}: `{what}` has {got} values, expected {expected}")]
    LengthMismatch { figure: String, what: String, expected: usize, got: usize },
    /// A face refers to a vertex that does not exist, or has fewer than 3 vertices.
    #[error("figure {figure}: bad polygon: {what}")]
    BadPolygon { figure: String, what: String },
    /// plotters reported a drawing error.
    #[error("figure {figure}: drawing: {message}")]
    Draw { figure: String, message: String },
    /// Filesystem error, with the path it concerns.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
