//! Result tables and figures of jamflow.
//!
//! This crate knows nothing of the physics: the binary hands it plain rows and series.
//!
//! * Tables ([`table`], [`result_tables`], [`release`]): each table is declared once with
//!   [`declare_table!`] (column name, type, unit, meaning); rows are written as CSV and Parquet
//!   through polars, deterministically, with a generated data dictionary
//!   (`reports/data/README.md`).
//! * Figures ([`chart`] (with its reference bands, [`chart::band`]), [`canvas`], [`scene`], [`figures`], [`minimization`], [`text`]):
//!   plotters, SVG backend only, text as SVG text, laid out with estimated text extents so that
//!   labels do not overlap and long titles wrap.
//! * Literature values the figures mark, with their sources: [`literature`], one table.
//! * The comparison with the paper ([`paper`]: its numbers in one table; [`compare`]: ours and
//!   a verdict; [`finite_size`]: large-N limits; [`report_md`]: `reports/REPORT.md`).
//!
//! Units everywhere: Y = 1, V_p = 1, lengths in V_p^(1/3), stresses in Y, compression positive.
//!
//! ```
//! use report::{result_tables::MethodRow, Table};
//! let rows = vec![MethodRow {
//!     study: "speed".into(), shape: "tetrahedron".into(), n: 100, seed: 1,
//!     cell: "variable".into(), minimizer: "lbfgs".into(), lbfgs_memory: Some(10), stop: "residuals".into(), settings: "tol=1e-8".into(),
//!     tolerance: 1e-8, ladder_len: 6, p_ext: 1e-6, iterations: 900, evaluations: 950, task_keys: "k1;k2".into(),
//!     converged: true, status: "converged".into(), phi_j: Some(0.62), phi_j_error: Some(1e-4),
//! }];
//! let dir = tempfile::tempdir().unwrap();
//! let written = report::release::write_release(dir.path(), &[Table::from_rows(&rows)]).unwrap();
//! assert_eq!(written.len(), 3); // methods.csv, methods.parquet, README.md
//! ```

pub mod canvas;
pub mod chart;
pub mod compare;
pub mod error;
pub mod fig2b_limit;
pub mod figures;
pub mod finite_size;
pub mod literature;
pub mod minimization;
pub mod paper;
pub mod phi_j_gap;
pub mod release;
pub mod report_md;
pub mod result_tables;
pub mod scene;
pub mod summary;
pub mod table;
pub mod text;

pub use error::{FigureError, TableError};
pub use release::{export, Format};
pub use table::{
    CellValue, ColumnData, ColumnSpec, CsvFormat, DType, Row, Table, TableSpec, Value,
};
