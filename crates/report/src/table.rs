//! Typed tables, the machinery: a column dictionary declared once ([`TableSpec`]), filled by
//! rows or columns ([`Table`]), written as CSV and Parquet through polars, read back from
//! Parquet. The project's own tables are declared with it in [`crate::result_tables`].
//!
//! Determinism: rows are sorted by the spec's key columns (a stable sort, nulls first, floats
//! by `f64::total_cmp`) before writing, so the file bytes depend only on the set of rows and on
//! the insertion order of rows with equal keys. CSV floats are written in scientific notation
//! with [`CsvFormat::float_digits`] digits after the point (`{:.Ne}`), `NaN` as `NaN`, nulls as
//! the empty field; Parquet keeps the exact `f64` bit patterns.

use std::fs;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::TableError;

/// The storage type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    /// 64-bit float (Parquet DOUBLE).
    F64,
    /// Signed 64-bit integer.
    I64,
    /// Unsigned 64-bit integer (counts, seeds, sizes).
    U64,
    /// UTF-8 string.
    Str,
    /// Boolean.
    Bool,
}

impl DType {
    /// The name used in the data dictionary and in error messages.
    pub fn name(self) -> &'static str {
        match self {
            DType::F64 => "f64",
            DType::I64 => "i64",
            DType::U64 => "u64",
            DType::Str => "string",
            DType::Bool => "bool",
        }
    }
}

/// One column of the data dictionary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnSpec {
    /// Column name as written in the files.
    pub name: &'static str,
    /// Storage type.
    pub dtype: DType,
    /// Whether the column may hold nulls (written as the empty CSV field).
    pub nullable: bool,
    /// Unit in the project's system (Y = 1, V_p = 1, lengths in V_p^(1/3)); "1" for
    /// dimensionless numbers, "" for labels and counts.
    pub unit: &'static str,
    /// What the column means, in one sentence.
    pub meaning: &'static str,
}

/// A table's name, description, columns and row order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TableSpec {
    /// File stem: the table is written as `<name>.csv` and `<name>.parquet`.
    pub name: &'static str,
    /// What one row is.
    pub description: &'static str,
    /// The columns, in file order.
    pub columns: &'static [ColumnSpec],
    /// Key columns the rows are sorted by before writing (lexicographic, stable).
    pub sort_by: &'static [&'static str],
}

impl TableSpec {
    /// Index of the column `name`, if declared.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }
}

/// One value of one cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    F64(f64),
    I64(i64),
    U64(u64),
    Str(String),
    Bool(bool),
    Null,
}

impl Value {
    fn type_name(&self) -> &'static str {
        match self {
            Value::F64(_) => "f64",
            Value::I64(_) => "i64",
            Value::U64(_) => "u64",
            Value::Str(_) => "string",
            Value::Bool(_) => "bool",
            Value::Null => "null",
        }
    }
}

/// A Rust type that can fill a column: its storage type and whether it is nullable.
pub trait CellValue {
    /// Storage type of the column this type fills.
    const DTYPE: DType;
    /// `true` for `Option<_>`.
    const NULLABLE: bool;
    /// The cell's value.
    fn to_value(&self) -> Value;
}

macro_rules! cell_value {
    ($t:ty, $dt:ident, $variant:ident, $conv:expr) => {
        impl CellValue for $t {
            const DTYPE: DType = DType::$dt;
            const NULLABLE: bool = false;
            fn to_value(&self) -> Value {
                Value::$variant($conv(self))
            }
        }
        impl CellValue for Option<$t> {
            const DTYPE: DType = DType::$dt;
            const NULLABLE: bool = true;
            fn to_value(&self) -> Value {
                match self {
                    Some(v) => Value::$variant($conv(v)),
                    None => Value::Null,
                }
            }
        }
    };
}
cell_value!(f64, F64, F64, |v: &f64| *v);
cell_value!(i64, I64, I64, |v: &i64| *v);
cell_value!(u64, U64, U64, |v: &u64| *v);
cell_value!(u32, U64, U64, |v: &u32| u64::from(*v));
cell_value!(usize, U64, U64, |v: &usize| *v as u64);
cell_value!(bool, Bool, Bool, |v: &bool| *v);
cell_value!(String, Str, Str, |v: &String| v.clone());

/// A typed row struct: declared with [`declare_table!`](crate::declare_table), which generates
/// the struct, its [`TableSpec`] and this impl from one list of fields.
pub trait Row {
    /// The table this row belongs to.
    fn spec() -> &'static TableSpec;
    /// The row's values in column order.
    fn values(&self) -> Vec<Value>;
}

/// Declare a table once: a row struct with one field per column, each with its unit and
/// meaning, plus its [`TableSpec`] (the data dictionary) and [`Row`] impl.
///
/// ```
/// report::declare_table! {
///     /// One point of a curve.
///     pub struct PointRow => "points", "one point of a curve", sorted by ["x"] {
///         x: f64 ["V_p^(1/3)"] "abscissa",
///         label: Option<String> [""] "curve name, if any",
///     }
/// }
/// let t = report::Table::from_rows(&[PointRow { x: 1.0, label: None }]);
/// assert_eq!(t.len(), 1);
/// assert_eq!(PointRow::SPEC.columns[0].unit, "V_p^(1/3)");
/// ```
///
/// A field list may start with `..realization,`: the six columns that name the realization a
/// row belongs to (`study`, `shape`, `s`, `n`, `seed`, `cell`), declared once here for every
/// table that has them.
///
/// ```
/// report::declare_table! {
///     /// One value per realization.
///     pub struct ValueRow => "values", "one value per realization", sorted by ["study", "seed"] {
///         ..realization,
///         value: f64 ["1"] "a dimensionless value",
///     }
/// }
/// let names: Vec<&str> = ValueRow::SPEC.columns.iter().map(|c| c.name).collect();
/// assert_eq!(names, ["study", "shape", "s", "n", "seed", "cell", "value"]);
/// ```
#[macro_export]
macro_rules! declare_table {
    (
        $(#[$meta:meta])*
        $vis:vis struct $row:ident => $name:literal, $descr:literal, sorted by [$($key:literal),* $(,)?] {
            ..realization,
            $( $field:ident : $ty:ty [$unit:literal] $meaning:literal ),* $(,)?
        }
    ) => {
        $crate::declare_table! {
            $(#[$meta])*
            $vis struct $row => $name, $descr, sorted by [$($key),*] {
                study: String [""] "study name (file in studies/)",
                shape: String [""] "grain shape: tetrahedron, cube, octahedral or sphere",
                s: Option<f64> ["1"] "octahedral-family shape parameter s (0 octahedron, 1 cube); null for other shapes",
                n: u64 [""] "number of grains N",
                seed: u64 [""] "seed of the random initial state (ChaCha)",
                cell: String [""] "cell mode the packing was jammed in: variable (all six g_ij) or fixed-shape (g = L^2 I)",
                $( $field : $ty [$unit] $meaning ),*
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis struct $row:ident => $name:literal, $descr:literal, sorted by [$($key:literal),* $(,)?] {
            $( $field:ident : $ty:ty [$unit:literal] $meaning:literal ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        $vis struct $row {
            $( #[doc = $meaning] #[doc = ""] #[doc = concat!("Unit: `", $unit, "`.")] pub $field: $ty, )*
        }
        impl $row {
            /// The table's data dictionary.
            pub const SPEC: $crate::TableSpec = $crate::TableSpec {
                name: $name,
                description: $descr,
                columns: &[ $( $crate::ColumnSpec {
                    name: stringify!($field),
                    dtype: <$ty as $crate::CellValue>::DTYPE,
                    nullable: <$ty as $crate::CellValue>::NULLABLE,
                    unit: $unit,
                    meaning: $meaning,
                } ),* ],
                sort_by: &[ $($key),* ],
            };
        }
        impl $crate::Row for $row {
            fn spec() -> &'static $crate::TableSpec {
                static SPEC: $crate::TableSpec = $row::SPEC;
                &SPEC
            }
            fn values(&self) -> Vec<$crate::Value> {
                vec![ $( $crate::CellValue::to_value(&self.$field) ),* ]
            }
        }
    };
}

/// The values of one column (every type nullable in storage; the spec says whether nulls are
/// allowed).
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
    U64(Vec<Option<u64>>),
    Str(Vec<Option<String>>),
    Bool(Vec<Option<bool>>),
}

impl ColumnData {
    fn empty(dtype: DType) -> Self {
        match dtype {
            DType::F64 => ColumnData::F64(Vec::new()),
            DType::I64 => ColumnData::I64(Vec::new()),
            DType::U64 => ColumnData::U64(Vec::new()),
            DType::Str => ColumnData::Str(Vec::new()),
            DType::Bool => ColumnData::Bool(Vec::new()),
        }
    }

    /// Storage type.
    pub fn dtype(&self) -> DType {
        match self {
            ColumnData::F64(_) => DType::F64,
            ColumnData::I64(_) => DType::I64,
            ColumnData::U64(_) => DType::U64,
            ColumnData::Str(_) => DType::Str,
            ColumnData::Bool(_) => DType::Bool,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::U64(v) => v.len(),
            ColumnData::Str(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
        }
    }

    /// `true` if there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn is_null(&self, i: usize) -> bool {
        match self {
            ColumnData::F64(v) => v[i].is_none(),
            ColumnData::I64(v) => v[i].is_none(),
            ColumnData::U64(v) => v[i].is_none(),
            ColumnData::Str(v) => v[i].is_none(),
            ColumnData::Bool(v) => v[i].is_none(),
        }
    }

    /// The value at row `i` (panics if out of range, like slice indexing).
    pub fn get(&self, i: usize) -> Value {
        match self {
            ColumnData::F64(v) => v[i].map_or(Value::Null, Value::F64),
            ColumnData::I64(v) => v[i].map_or(Value::Null, Value::I64),
            ColumnData::U64(v) => v[i].map_or(Value::Null, Value::U64),
            ColumnData::Str(v) => v[i].clone().map_or(Value::Null, Value::Str),
            ColumnData::Bool(v) => v[i].map_or(Value::Null, Value::Bool),
        }
    }

    /// Append a value; `Err(got type)` if it does not fit.
    fn push(&mut self, value: Value) -> Result<(), &'static str> {
        match (self, value) {
            (ColumnData::F64(v), Value::F64(x)) => v.push(Some(x)),
            (ColumnData::I64(v), Value::I64(x)) => v.push(Some(x)),
            (ColumnData::U64(v), Value::U64(x)) => v.push(Some(x)),
            (ColumnData::Str(v), Value::Str(x)) => v.push(Some(x)),
            (ColumnData::Bool(v), Value::Bool(x)) => v.push(Some(x)),
            (ColumnData::F64(v), Value::Null) => v.push(None),
            (ColumnData::I64(v), Value::Null) => v.push(None),
            (ColumnData::U64(v), Value::Null) => v.push(None),
            (ColumnData::Str(v), Value::Null) => v.push(None),
            (ColumnData::Bool(v), Value::Null) => v.push(None),
            (_, other) => return Err(other.type_name()),
        }
        Ok(())
    }

    fn permuted(&self, perm: &[usize]) -> ColumnData {
        fn p<T: Clone>(v: &[T], perm: &[usize]) -> Vec<T> {
            perm.iter().map(|&i| v[i].clone()).collect()
        }
        match self {
            ColumnData::F64(v) => ColumnData::F64(p(v, perm)),
            ColumnData::I64(v) => ColumnData::I64(p(v, perm)),
            ColumnData::U64(v) => ColumnData::U64(p(v, perm)),
            ColumnData::Str(v) => ColumnData::Str(p(v, perm)),
            ColumnData::Bool(v) => ColumnData::Bool(p(v, perm)),
        }
    }

    /// Order of rows `a` and `b` in this column: nulls first, floats by `total_cmp`.
    fn cmp_rows(&self, a: usize, b: usize) -> std::cmp::Ordering {
        fn o<T, F: Fn(&T, &T) -> std::cmp::Ordering>(
            x: &Option<T>,
            y: &Option<T>,
            f: F,
        ) -> std::cmp::Ordering {
            match (x, y) {
                (None, None) => std::cmp::Ordering::Equal,
                (None, Some(_)) => std::cmp::Ordering::Less,
                (Some(_), None) => std::cmp::Ordering::Greater,
                (Some(x), Some(y)) => f(x, y),
            }
        }
        match self {
            ColumnData::F64(v) => o(&v[a], &v[b], |x, y| x.total_cmp(y)),
            ColumnData::I64(v) => o(&v[a], &v[b], Ord::cmp),
            ColumnData::U64(v) => o(&v[a], &v[b], Ord::cmp),
            ColumnData::Str(v) => o(&v[a], &v[b], Ord::cmp),
            ColumnData::Bool(v) => o(&v[a], &v[b], Ord::cmp),
        }
    }

    fn to_column(&self, name: &str) -> Column {
        let name = PlSmallStr::from(name);
        match self {
            ColumnData::F64(v) => Column::new(name, v),
            ColumnData::I64(v) => Column::new(name, v),
            ColumnData::U64(v) => Column::new(name, v),
            ColumnData::Str(v) => Column::new(name, v),
            ColumnData::Bool(v) => Column::new(name, v),
        }
    }
}

/// CSV formatting options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CsvFormat {
    /// Digits after the decimal point of every float, written in scientific notation
    /// (`{:.Ne}`, so N + 1 significant digits). Default 9: 10 significant digits, far below
    /// the precision of any observable here; the Parquet file keeps the exact bits.
    pub float_digits: usize,
}

impl Default for CsvFormat {
    fn default() -> Self {
        CsvFormat { float_digits: 9 }
    }
}

/// A table: its spec and one [`ColumnData`] per declared column, all of one length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    spec: &'static TableSpec,
    columns: Vec<ColumnData>,
}

impl Table {
    /// An empty table of `spec`.
    pub fn new(spec: &'static TableSpec) -> Self {
        let columns = spec.columns.iter().map(|c| ColumnData::empty(c.dtype)).collect();
        Table { spec, columns }
    }

    /// A table from typed rows (cannot fail: the row type is the spec).
    pub fn from_rows<R: Row>(rows: &[R]) -> Self {
        let mut t = Table::new(R::spec());
        for r in rows {
            for (col, v) in t.columns.iter_mut().zip(r.values()) {
                // The macro generated both the spec and the values from one field list.
                col.push(v).expect("declare_table! keeps values and spec in step");
            }
        }
        t
    }

    /// A table from named columns. Every declared column must be given exactly once, with the
    /// declared type and the same length; nulls only where the spec allows them.
    pub fn from_columns(
        spec: &'static TableSpec,
        columns: Vec<(&str, ColumnData)>,
    ) -> Result<Self, TableError> {
        let mut slots: Vec<Option<ColumnData>> = vec![None; spec.columns.len()];
        for (name, data) in columns {
            let i = spec.index_of(name).ok_or_else(|| TableError::UnknownColumn {
                table: spec.name,
                column: name.to_string(),
            })?;
            let want = spec.columns[i].dtype;
            if data.dtype() != want {
                return Err(TableError::TypeMismatch {
                    table: spec.name,
                    column: name.to_string(),
                    expected: want.name(),
                    got: data.dtype().name().to_string(),
                });
            }
            slots[i] = Some(data);
        }
        let mut cols = Vec::with_capacity(slots.len());
        let mut expected: Option<usize> = None;
        for (spec_col, slot) in spec.columns.iter().zip(slots) {
            let data = slot.ok_or_else(|| TableError::MissingColumn {
                table: spec.name,
                column: spec_col.name.to_string(),
            })?;
            match expected {
                None => expected = Some(data.len()),
                Some(n) if n != data.len() => {
                    return Err(TableError::LengthMismatch {
                        table: spec.name,
                        column: spec_col.name.to_string(),
                        expected: n,
                        got: data.len(),
                    })
                }
                Some(_) => {}
            }
            cols.push(data);
        }
        let t = Table { spec, columns: cols };
        t.check_nulls()?;
        Ok(t)
    }

    /// Append one row of values in column order.
    pub fn push_row(&mut self, values: Vec<Value>) -> Result<(), TableError> {
        if values.len() != self.columns.len() {
            return Err(TableError::RowWidth {
                table: self.spec.name,
                expected: self.columns.len(),
                got: values.len(),
            });
        }
        // Check every value before pushing any, so a bad row leaves the table unchanged.
        for (c, v) in self.spec.columns.iter().zip(&values) {
            let fits = match (c.dtype, v) {
                (_, Value::Null) => c.nullable,
                (DType::F64, Value::F64(_))
                | (DType::I64, Value::I64(_))
                | (DType::U64, Value::U64(_))
                | (DType::Str, Value::Str(_))
                | (DType::Bool, Value::Bool(_)) => true,
                _ => false,
            };
            if !fits {
                return Err(TableError::TypeMismatch {
                    table: self.spec.name,
                    column: c.name.to_string(),
                    expected: if matches!(v, Value::Null) { "non-null" } else { c.dtype.name() },
                    got: v.type_name().to_string(),
                });
            }
        }
        for (col, v) in self.columns.iter_mut().zip(values) {
            col.push(v).expect("checked above");
        }
        Ok(())
    }

    fn check_nulls(&self) -> Result<(), TableError> {
        for (c, data) in self.spec.columns.iter().zip(&self.columns) {
            if c.nullable {
                continue;
            }
            if let Some(row) = (0..data.len()).find(|&i| data.is_null(i)) {
                return Err(TableError::NullInRequired {
                    table: self.spec.name,
                    column: c.name.to_string(),
                    row,
                });
            }
        }
        Ok(())
    }

    /// The table's spec.
    pub fn spec(&self) -> &'static TableSpec {
        self.spec
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, ColumnData::len)
    }

    /// `true` if there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column `name`, if declared.
    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.spec.index_of(name).map(|i| &self.columns[i])
    }

    /// The rows reordered by the spec's sort keys (stable).
    pub fn sorted(&self) -> Table {
        let keys: Vec<usize> =
            self.spec.sort_by.iter().filter_map(|k| self.spec.index_of(k)).collect();
        let mut perm: Vec<usize> = (0..self.len()).collect();
        perm.sort_by(|&a, &b| {
            keys.iter()
                .map(|&k| self.columns[k].cmp_rows(a, b))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        Table { spec: self.spec, columns: self.columns.iter().map(|c| c.permuted(&perm)).collect() }
    }

    /// The rows (sorted) as a polars `DataFrame`.
    pub fn to_dataframe(&self) -> Result<DataFrame, TableError> {
        let s = self.sorted();
        let cols =
            self.spec.columns.iter().zip(&s.columns).map(|(c, d)| d.to_column(c.name)).collect();
        DataFrame::new(self.len(), cols).map_err(|e| TableError::Polars {
            path: PathBuf::from(self.spec.name),
            message: e.to_string(),
        })
    }

    /// The CSV bytes (header, sorted rows, `\n` line ends).
    pub fn to_csv_bytes(&self, format: CsvFormat) -> Result<Vec<u8>, TableError> {
        let mut df = self.to_dataframe()?;
        let mut buf = Vec::new();
        CsvWriter::new(&mut buf)
            .include_header(true)
            .with_float_scientific(Some(true))
            .with_float_precision(Some(format.float_digits))
            .with_line_terminator("\n".into())
            .with_null_value("".into())
            .finish(&mut df)
            .map_err(|e| TableError::Polars {
                path: PathBuf::from(format!("{}.csv", self.spec.name)),
                message: e.to_string(),
            })?;
        Ok(buf)
    }

    /// The Parquet bytes (zstd-compressed, sorted rows).
    pub fn to_parquet_bytes(&self) -> Result<Vec<u8>, TableError> {
        let mut df = self.to_dataframe()?;
        let mut buf = Vec::new();
        ParquetWriter::new(&mut buf)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(&mut df)
            .map_err(|e| TableError::Polars {
                path: PathBuf::from(format!("{}.parquet", self.spec.name)),
                message: e.to_string(),
            })?;
        Ok(buf)
    }

    /// Write `<dir>/<name>.csv` atomically; returns its path.
    pub fn write_csv(&self, dir: &Path, format: CsvFormat) -> Result<PathBuf, TableError> {
        let path = dir.join(format!("{}.csv", self.spec.name));
        write_atomic(&path, &self.to_csv_bytes(format)?)?;
        Ok(path)
    }

    /// Write `<dir>/<name>.parquet` atomically; returns its path.
    pub fn write_parquet(&self, dir: &Path) -> Result<PathBuf, TableError> {
        let path = dir.join(format!("{}.parquet", self.spec.name));
        write_atomic(&path, &self.to_parquet_bytes()?)?;
        Ok(path)
    }

    /// Read a Parquet file written by [`Table::write_parquet`] back, checking it against `spec`
    /// (every declared column present with its type; extra columns are an error).
    pub fn read_parquet(spec: &'static TableSpec, path: &Path) -> Result<Table, TableError> {
        let file = fs::File::open(path)
            .map_err(|source| TableError::Io { path: path.to_path_buf(), source })?;
        let pe = |e: PolarsError| TableError::Polars {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let df = ParquetReader::new(file).finish().map_err(pe)?;
        Table::from_dataframe(spec, &df)
    }

    /// A table from a polars `DataFrame` whose columns are exactly the spec's (any order),
    /// with the declared types.
    pub fn from_dataframe(spec: &'static TableSpec, df: &DataFrame) -> Result<Table, TableError> {
        for name in df.get_column_names() {
            if spec.index_of(name.as_str()).is_none() {
                return Err(TableError::UnknownColumn {
                    table: spec.name,
                    column: name.to_string(),
                });
            }
        }
        let mut cols = Vec::with_capacity(spec.columns.len());
        for c in spec.columns {
            let col = df.column(c.name).map_err(|_| TableError::MissingColumn {
                table: spec.name,
                column: c.name.to_string(),
            })?;
            let mismatch = || TableError::TypeMismatch {
                table: spec.name,
                column: c.name.to_string(),
                expected: c.dtype.name(),
                got: col.dtype().to_string(),
            };
            let data = match c.dtype {
                DType::F64 => ColumnData::F64(col.f64().map_err(|_| mismatch())?.iter().collect()),
                DType::I64 => ColumnData::I64(col.i64().map_err(|_| mismatch())?.iter().collect()),
                DType::U64 => ColumnData::U64(col.u64().map_err(|_| mismatch())?.iter().collect()),
                DType::Bool => {
                    ColumnData::Bool(col.bool().map_err(|_| mismatch())?.iter().collect())
                }
                DType::Str => ColumnData::Str(
                    col.str()
                        .map_err(|_| mismatch())?
                        .iter()
                        .map(|s| s.map(str::to_string))
                        .collect(),
                ),
            };
            cols.push((c.name, data));
        }
        Table::from_columns(spec, cols)
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader never sees a half-written file. Creates the directory if needed.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TableError> {
    let io = |source| TableError::Io { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io)?;
    }
    let file_name = path.file_name().map(|s| s.to_string_lossy()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{file_name}.tmp{}", std::process::id()));
    fs::write(&tmp, bytes).map_err(io)?;
    fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::declare_table! {
        /// Test table.
        pub struct T => "t", "test rows", sorted by ["k", "x"] {
            k: String [""] "key",
            x: f64 ["Y"] "a stress",
            n: u64 [""] "a count",
            o: Option<f64> ["1"] "optional",
            b: bool [""] "flag",
        }
    }

    fn rows() -> Vec<T> {
        vec![
            T { k: "b".into(), x: 2.5, n: 3, o: None, b: true },
            T { k: "a".into(), x: f64::NAN, n: 1, o: Some(1e-4), b: false },
            T { k: "a".into(), x: -1.0, n: 2, o: Some(0.5), b: true },
        ]
    }

    #[test]
    fn rows_sorted_by_keys_nan_last() {
        let t = Table::from_rows(&rows()).sorted();
        assert_eq!(t.column("n"), Some(&ColumnData::U64(vec![Some(2), Some(1), Some(3)])));
    }

    #[test]
    fn csv_format_fixed() {
        let csv = String::from_utf8(
            Table::from_rows(&rows()).to_csv_bytes(CsvFormat::default()).unwrap(),
        )
        .unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "k,x,n,o,b");
        assert_eq!(lines[1], "a,-1.000000000e0,2,5.000000000e-1,true");
        assert_eq!(lines[2], "a,NaN,1,1.000000000e-4,false");
        assert_eq!(lines[3], "b,2.500000000e0,3,,true");
    }

    #[test]
    fn length_mismatch_is_typed() {
        let e = Table::from_columns(
            &T::SPEC,
            vec![
                ("k", ColumnData::Str(vec![Some("a".into())])),
                ("x", ColumnData::F64(vec![Some(1.0), Some(2.0)])),
                ("n", ColumnData::U64(vec![Some(1)])),
                ("o", ColumnData::F64(vec![None])),
                ("b", ColumnData::Bool(vec![Some(true)])),
            ],
        )
        .unwrap_err();
        assert!(
            matches!(e, TableError::LengthMismatch { ref column, expected: 1, got: 2, .. } if column == "x"),
            "{e}"
        );
    }

    #[test]
    fn bad_rows_and_columns_are_typed() {
        static SPEC: TableSpec = T::SPEC;
        let mut t = Table::new(&SPEC);
        let e = t.push_row(vec![Value::Str("a".into())]).unwrap_err();
        assert!(matches!(e, TableError::RowWidth { expected: 5, got: 1, .. }));
        let e = t
            .push_row(vec![
                Value::Str("a".into()),
                Value::U64(1),
                Value::U64(1),
                Value::Null,
                Value::Bool(true),
            ])
            .unwrap_err();
        assert!(matches!(e, TableError::TypeMismatch { ref column, .. } if column == "x"));
        let e = t
            .push_row(vec![
                Value::Null,
                Value::F64(1.0),
                Value::U64(1),
                Value::Null,
                Value::Bool(true),
            ])
            .unwrap_err();
        assert!(matches!(e, TableError::TypeMismatch { ref column, .. } if column == "k"));
        assert!(t.is_empty(), "a rejected row leaves the table unchanged");
        t.push_row(vec![
            Value::Str("a".into()),
            Value::F64(1.0),
            Value::U64(1),
            Value::Null,
            Value::Bool(true),
        ])
        .unwrap();
        assert_eq!(t.len(), 1);
        let e = Table::from_columns(&SPEC, vec![("zz", ColumnData::F64(vec![]))]).unwrap_err();
        assert!(matches!(e, TableError::UnknownColumn { .. }));
        let e = Table::from_columns(&SPEC, vec![("k", ColumnData::F64(vec![]))]).unwrap_err();
        assert!(matches!(e, TableError::TypeMismatch { .. }));
        let e = Table::from_columns(&SPEC, vec![("k", ColumnData::Str(vec![]))]).unwrap_err();
        assert!(matches!(e, TableError::MissingColumn { ref column, .. } if column == "x"));
    }

    #[test]
    fn parquet_round_trip_exact() {
        let dir = tempfile::tempdir().unwrap();
        let t = Table::from_rows(&rows());
        let p = t.write_parquet(dir.path()).unwrap();
        let back = Table::read_parquet(&T::SPEC, &p).unwrap();
        let sorted = t.sorted();
        assert_eq!(back.len(), 3);
        for c in T::SPEC.columns {
            let (a, b) = (sorted.column(c.name).unwrap(), back.column(c.name).unwrap());
            for i in 0..3 {
                match (a.get(i), b.get(i)) {
                    (Value::F64(x), Value::F64(y)) => assert_eq!(x.to_bits(), y.to_bits()),
                    (x, y) => assert_eq!(x, y),
                }
            }
        }
    }
}
