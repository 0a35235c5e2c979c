//! Per-configuration means over seeds: the numbers compared with the paper's (docs/design.md §7), e.g.
//! mean φ_J of tetrahedra in variable cells. Grouped in plain Rust (a few hundred rows at most),
//! so that polars needs no `lazy` feature; the result is a [`Table`] like every other.

use std::collections::BTreeMap;

use crate::error::TableError;
use crate::result_tables::PackingRow;
use crate::table::{ColumnData, Table, Value};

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
        phi_j_unreliable: u64 [""] "number of packings whose phi_J is marked unreliable (packings.phi_j_reliable false: fewer than 3 converged rungs in the fit); they are included in phi_j_mean",
        t_order_mean: Option<f64> ["1"] "mean translational order T",
        z_mean: Option<f64> ["1"] "mean contact number Z",
        z_ff_mean: Option<f64> ["1"] "mean face-face contact number Z_ff",
        s2_literal_mean: Option<f64> ["1"] "mean nematic order in the paper's convention, 2 lambda_max(Q) - 1 (packings.s2_literal)",
        tau_max_mean: Option<f64> ["Y"] "mean maximum shear stress tau_max",
        converged: u64 [""] "number of packings whose status is converged or settled",
    }
}

/// Mean of the non-null values (null when there are none; a NaN makes the mean NaN).
fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Sample standard deviation (divisor n − 1) of the non-null values; null for fewer than two.
fn sample_sd(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    (v.len() >= 2)
        .then(|| (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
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
    let col = |name: &str| {
        packings
            .column(name)
            .ok_or_else(|| TableError::UnknownTable(format!("packings has no column `{name}`")))
    };
    let str_at = |c: &ColumnData, i: usize| match c.get(i) {
        Value::Str(s) => s,
        _ => String::new(),
    };
    let f64_at = |c: &ColumnData, i: usize| match c.get(i) {
        Value::F64(x) => Some(x),
        _ => None,
    };
    let u64_at = |c: &ColumnData, i: usize| match c.get(i) {
        Value::U64(x) => x,
        _ => 0,
    };
    let (study, shape, s, cell, n, p_ext) =
        (col("study")?, col("shape")?, col("s")?, col("cell")?, col("n")?, col("p_ext")?);
    let observables = ["phi", "phi_j", "t_order", "z", "z_ff", "s2_literal", "tau_max"]
        .into_iter()
        .map(col)
        .collect::<Result<Vec<_>, _>>()?;
    let status = col("status")?;
    let reliable = col("phi_j_reliable")?;

    /// The non-null values of each observable over one group, and the converged count.
    #[derive(Default)]
    struct Group {
        rows: u64,
        values: [Vec<f64>; 7],
        converged: u64,
        unreliable: u64,
    }
    /// A configuration: study, shape, s, cell, N, p_ext (floats by their bit patterns).
    type Configuration = (String, String, Option<u64>, String, u64, u64);
    // Keyed by the configuration, floats by their bit patterns (exact grouping, as polars does).
    let mut groups: BTreeMap<Configuration, Group> = BTreeMap::new();
    for i in 0..packings.len() {
        let key = (
            str_at(study, i),
            str_at(shape, i),
            f64_at(s, i).map(f64::to_bits),
            str_at(cell, i),
            u64_at(n, i),
            f64_at(p_ext, i).map_or(0, f64::to_bits),
        );
        let g = groups.entry(key).or_default();
        g.rows += 1;
        g.unreliable += u64::from(reliable.get(i) == Value::Bool(false));
        for (k, c) in observables.iter().enumerate() {
            if let Some(x) = f64_at(c, i) {
                g.values[k].push(x);
            }
        }
        g.converged += matches!(str_at(status, i).as_str(), "converged" | "settled") as u64;
    }
    let rows: Vec<SummaryRow> = groups
        .into_iter()
        .map(|((study, shape, s, cell, n, p_ext), g)| SummaryRow {
            study,
            shape,
            s: s.map(f64::from_bits),
            cell,
            n,
            p_ext: f64::from_bits(p_ext),
            packings: g.rows,
            phi_mean: mean(&g.values[0]),
            phi_j_mean: mean(&g.values[1]),
            phi_j_sd: sample_sd(&g.values[1]),
            phi_j_unreliable: g.unreliable,
            t_order_mean: mean(&g.values[2]),
            z_mean: mean(&g.values[3]),
            z_ff_mean: mean(&g.values[4]),
            s2_literal_mean: mean(&g.values[5]),
            tau_max_mean: mean(&g.values[6]),
            converged: g.converged,
        })
        .collect();
    Ok(Table::from_rows(&rows).sorted())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::{ColumnData, Value};

    fn row(
        shape: &str,
        seed: u64,
        phi_j: Option<f64>,
        s2: Option<f64>,
        status: &str,
    ) -> PackingRow {
        PackingRow {
            shape: shape.into(),
            seed,
            phi_j,
            s2_literal: s2,
            z_ff: 1.0 + seed as f64,
            status: status.into(),
            ..crate::result_tables::tests::packing_row()
        }
    }

    #[test]
    fn means_over_seeds_match_hand_computation() {
        let rows = vec![
            row("tetrahedron", 1, Some(0.62), None, "converged"),
            PackingRow {
                phi_j_reliable: Some(false),
                ..row("tetrahedron", 2, Some(0.64), None, "max-iterations")
            },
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
        assert_eq!(s.column("s2_literal_mean").unwrap().get(1), Value::Null);
        assert_eq!(s.column("s2_literal_mean").unwrap().get(0), Value::F64(0.2));
        assert_eq!(s.column("phi_j_unreliable").unwrap(), &ColumnData::U64(vec![Some(0), Some(1)]));
        let Value::F64(z) = s.column("z_ff_mean").unwrap().get(1) else { panic!("z_ff_mean") };
        assert!((z - 3.0).abs() < 1e-12);
    }

    #[test]
    fn wrong_table_is_typed_error() {
        let t = Table::new(&crate::result_tables::LadderRow::SPEC);
        assert!(matches!(summarize_packings(&t), Err(TableError::UnknownTable(_))));
    }
}
