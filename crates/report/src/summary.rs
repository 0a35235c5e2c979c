//! Per-configuration means over seeds (polars lazy `group_by`): the numbers compared with the
//! paper's (DESIGN §7), e.g. mean φ_J of tetrahedra in variable cells.

use std::path::PathBuf;

use polars::prelude::*;

use crate::error::TableError;
use crate::table::Table;
use crate::tables::PackingRow;

crate::declare_table! {
    /// Means over the seeds of one configuration.
    pub struct SummaryRow => "summary",
        "means over seeds of the packings of one configuration (study, shape, s, cell, N, p_ext)",
        sorted by ["study", "shape", "s", "cell", "n", "p_ext"] {
        study: String [""] "study name",
        shape: String [""] "grain shape",
        s: Option<f64> ["1"] "octahedral-family shape parameter; null for other shapes",
        cell: String [""] "cell mode",
        n: u64 [""] "number of grains N",
        p_ext: f64 ["Y"] "external pressure",
        packings: u64 [""] "number of packings (seeds) averaged",
        phi_mean: Option<f64> ["1"] "mean packing fraction at p_ext",
        phi_j_mean: Option<f64> ["1"] "mean phi_J over the packings that have one",
        phi_j_sd: Option<f64> ["1"] "sample standard deviation of phi_J over seeds (null for one seed)",
        t_order_mean: Option<f64> ["1"] "mean translational order T",
        z_mean: Option<f64> ["1"] "mean contact number Z",
        z_ff_mean: Option<f64> ["1"] "mean face-face contact number Z_ff",
        s2_mean: Option<f64> ["1"] "mean nematic order S2",
        tau_max_mean: Option<f64> ["Y"] "mean maximum shear stress tau_max",
        converged: u64 [""] "number of packings whose status is converged",
    }
}

/// Group the `packings` table by configuration and average over seeds. Nulls (e.g. S2 of
/// tetrahedra) are left out of the means; a NaN observable makes its mean NaN.
pub fn summarize_packings(packings: &Table) -> Result<Table, TableError> {
    if packings.spec().name != PackingRow::SPEC.name {
        return Err(TableError::UnknownTable(format!(
            "summarize_packings needs `packings`, got `{}`",
            packings.spec().name
        )));
    }
    let pe = |e: PolarsError| TableError::Polars {
        path: PathBuf::from("summary"),
        message: e.to_string(),
    };
    let df = packings.to_dataframe()?;
    let keys = [col("study"), col("shape"), col("s"), col("cell"), col("n"), col("p_ext")];
    let out = df
        .lazy()
        .group_by_stable(keys)
        .agg([
            len().cast(DataType::UInt64).alias("packings"),
            col("phi").mean().alias("phi_mean"),
            col("phi_j").mean().alias("phi_j_mean"),
            col("phi_j").std(1).alias("phi_j_sd"),
            col("t_order").mean().alias("t_order_mean"),
            col("z").mean().alias("z_mean"),
            col("z_ff").mean().alias("z_ff_mean"),
            col("s2").mean().alias("s2_mean"),
            col("tau_max").mean().alias("tau_max_mean"),
            col("status").eq(lit("converged")).cast(DataType::UInt64).sum().alias("converged"),
        ])
        .collect()
        .map_err(pe)?;
    static SPEC: crate::table::TableSpec = SummaryRow::SPEC;
    Ok(Table::from_dataframe(&SPEC, &out)?.sorted())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::{ColumnData, Value};

    fn row(shape: &str, seed: u64, phi_j: Option<f64>, s2: Option<f64>, status: &str) -> PackingRow {
        PackingRow {
            study: "st".into(), shape: shape.into(), s: None, n: 100, seed, cell: "variable".into(),
            p_ext: 1e-4, phi: 0.63, phi_j, phi_j_err: None, t_order: Some(0.06), t_order_literal: None,
            z: 6.0, z_no_rattlers: 6.2, z_ff: 1.0 + seed as f64, s2, s2_prime: None, s2_random: None,
            tau_max: 1e-7, p_ratio: 1.0, enthalpy: 0.0, iterations: 10, status: status.into(),
            cpu_s: 1.0, code_fingerprint: "f".into(), cache_key: "k".into(),
        }
    }

    #[test]
    fn means_over_seeds_match_hand_computation() {
        let rows = vec![
            row("tetrahedron", 1, Some(0.62), None, "converged"),
            row("tetrahedron", 2, Some(0.64), None, "max-iterations"),
            row("tetrahedron", 3, None, None, "converged"),
            row("cube", 1, Some(0.8), Some(0.2), "converged"),
        ];
        let s = summarize_packings(&Table::from_rows(&rows)).unwrap();
        assert_eq!(s.len(), 2);
        // Sorted by shape: cube first.
        assert_eq!(s.column("shape").unwrap().get(0), Value::Str("cube".into()));
        assert_eq!(s.column("packings").unwrap(), &ColumnData::U64(vec![Some(1), Some(3)]));
        assert_eq!(s.column("converged").unwrap(), &ColumnData::U64(vec![Some(1), Some(2)]));
        let Value::F64(m) = s.column("phi_j_mean").unwrap().get(1) else { panic!("phi_j_mean") };
        assert!((m - 0.63).abs() < 1e-12);
        let Value::F64(sd) = s.column("phi_j_sd").unwrap().get(1) else { panic!("phi_j_sd") };
        assert!((sd - 0.02 / 2f64.sqrt()).abs() < 1e-12, "{sd}");
        assert_eq!(s.column("phi_j_sd").unwrap().get(0), Value::Null, "one seed: no spread");
        assert_eq!(s.column("s2_mean").unwrap().get(1), Value::Null);
        let Value::F64(z) = s.column("z_ff_mean").unwrap().get(1) else { panic!("z_ff_mean") };
        assert!((z - 3.0).abs() < 1e-12);
    }

    #[test]
    fn wrong_table_is_typed_error() {
        let t = Table::new(crate::tables::all_specs()[1]);
        assert!(matches!(summarize_packings(&t), Err(TableError::UnknownTable(_))));
    }
}
