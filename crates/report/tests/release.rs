//! The whole data release: every declared table filled with synthetic rows of every column
//! type (nulls and NaN included), written as CSV + Parquet, read back bit-exact, twice with
//! identical bytes.

use report::release::all_specs;
use report::release::{read_release, write_release};
use report::{DType, Table, Value};

/// Row `i` of a table: a value per column derived from its type, null in nullable columns on
/// even rows, NaN in the first float column on row 1.
fn synthetic(spec: &'static report::TableSpec, rows: usize) -> Table {
    let mut t = Table::new(spec);
    for i in 0..rows {
        let vals = spec
            .columns
            .iter()
            .enumerate()
            .map(|(j, c)| {
                if c.nullable && i % 2 == 0 {
                    return Value::Null;
                }
                match c.dtype {
                    DType::F64
                        if i == 1
                            && j == spec
                                .columns
                                .iter()
                                .position(|c| c.dtype == DType::F64)
                                .unwrap() =>
                    {
                        Value::F64(f64::NAN)
                    }
                    DType::F64 => Value::F64((rows - i) as f64 * 1.0e-3 + j as f64 * 0.1 + 1e-17),
                    DType::I64 => Value::I64(i as i64 - 3),
                    DType::U64 => Value::U64((rows - i) as u64),
                    DType::Str => Value::Str(format!("{}-{}", c.name, i % 3)),
                    DType::Bool => Value::Bool(i % 3 == 0),
                }
            })
            .collect();
        t.push_row(vals).unwrap();
    }
    t
}

#[test]
fn every_table_round_trips_and_bytes_are_stable() {
    let tables: Vec<Table> = all_specs().into_iter().map(|s| synthetic(s, 7)).collect();
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let written = write_release(a.path(), &tables).unwrap();
    assert_eq!(written.len(), 2 * tables.len() + 1);
    write_release(b.path(), &tables).unwrap();
    for p in &written {
        let name = p.file_name().unwrap();
        assert_eq!(
            std::fs::read(p).unwrap(),
            std::fs::read(b.path().join(name)).unwrap(),
            "{name:?} differs between two runs"
        );
    }
    let back = read_release(a.path()).unwrap();
    assert_eq!(back.len(), tables.len());
    for (orig, back) in tables.iter().zip(&back) {
        let orig = orig.sorted();
        assert_eq!(orig.spec().name, back.spec().name);
        assert_eq!(orig.len(), back.len());
        for c in orig.spec().columns {
            let (x, y) = (orig.column(c.name).unwrap(), back.column(c.name).unwrap());
            for i in 0..orig.len() {
                match (x.get(i), y.get(i)) {
                    (Value::F64(u), Value::F64(v)) => assert_eq!(
                        u.to_bits(),
                        v.to_bits(),
                        "{}.{} row {i}",
                        orig.spec().name,
                        c.name
                    ),
                    (u, v) => assert_eq!(u, v, "{}.{} row {i}", orig.spec().name, c.name),
                }
            }
        }
    }
    let readme = std::fs::read_to_string(a.path().join("README.md")).unwrap();
    for s in all_specs() {
        assert!(readme.contains(&format!("## `{}`", s.name)));
    }
    // CSV: header is the declared column list.
    let csv = std::fs::read_to_string(a.path().join("packings.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let declared: Vec<&str> = all_specs()[0].columns.iter().map(|c| c.name).collect();
    assert_eq!(header, declared);
    assert_eq!(csv.lines().count(), 8);
}
