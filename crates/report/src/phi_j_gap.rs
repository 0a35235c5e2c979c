//! REPORT.md's account of why our φ_J of tetrahedra differs from the paper's mean 0.627: our
//! φ_J per N beside the paper's, then, each measured on the same realizations (paired), how far
//! every choice of the protocol and of the extrapolation moves it — the rungs' stop rule and
//! the force tolerance (`protocols-tetrahedra` study), the L-BFGS memory (`speed` study), and
//! the fit (other rung counts and a quadratic, refitted from the `ladder` rows of the
//! `tetrahedra` study) — and a verdict naming the choices that move φ_J by as much as the gap.
//!
//! A pure function of the tables, like the rest of the report.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::compare::{fmt, fmt_signed, num, text, JammedPacking, Stats};
use crate::paper::{number, Claim};
use crate::table::{Table, Value};

/// The rows the section reads.
#[derive(Debug, Clone, Copy)]
pub struct GapInput<'a> {
    /// Every realization's jammed packing.
    pub rows: &'a [JammedPacking],
    /// The `methods` table (one row per φ_J estimate of a sweep).
    pub methods: &'a Table,
    /// The `ladder` table (one row per rung).
    pub ladder: &'a Table,
}

/// One paired effect: the change of φ_J per realization when one choice changes.
#[derive(Debug, Clone, PartialEq)]
pub struct Effect {
    /// What changes, against what.
    pub what: String,
    /// Where it was measured (study, sizes).
    pub from: String,
    /// φ_J(choice) − φ_J(reference), one per realization.
    pub deltas: Vec<f64>,
}

impl Effect {
    /// Mean change and its standard error (None below two realizations).
    pub fn mean(&self) -> Option<(f64, Option<f64>)> {
        Stats::of(&self.deltas).map(|s| (s.mean, s.sd.map(|sd| sd / (s.n as f64).sqrt())))
    }
}

/// A realization within one study: (n, seed, cell).
type Real = (u64, u64, String);

fn is_true(t: &Table, c: &str, i: usize) -> bool {
    matches!(t.column(c).map(|col| col.get(i)), Some(Value::Bool(true)))
}

/// φ_J of every converged `methods` row of `study` (tetrahedra) passing `pick`, by realization.
fn method_phi(m: &Table, study: &str, pick: impl Fn(usize) -> bool) -> BTreeMap<Real, f64> {
    let mut out = BTreeMap::new();
    for i in 0..m.len() {
        if text(m, "study", i) != study
            || text(m, "shape", i) != "tetrahedron"
            || !is_true(m, "converged", i)
            || !pick(i)
        {
            continue;
        }
        if let (Some(phi), Some(n), Some(seed)) =
            (num(m, "phi_j", i), num(m, "n", i), num(m, "seed", i))
        {
            out.insert((n as u64, seed as u64, text(m, "cell", i)), phi);
        }
    }
    out
}

fn paired(
    what: &str,
    from: &str,
    choice: &BTreeMap<Real, f64>,
    reference: &BTreeMap<Real, f64>,
) -> Effect {
    let deltas = choice.iter().filter_map(|(k, a)| reference.get(k).map(|b| a - b)).collect();
    Effect { what: what.into(), from: from.into(), deltas }
}

/// The tolerances of `study`'s tetrahedron rows passing `pick`, loosest first.
fn tolerances(m: &Table, study: &str, pick: impl Fn(usize) -> bool) -> Vec<f64> {
    let mut v: Vec<f64> = (0..m.len())
        .filter(|&i| {
            text(m, "study", i) == study && text(m, "shape", i) == "tetrahedron" && pick(i)
        })
        .filter_map(|i| num(m, "tolerance", i))
        .collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v.dedup();
    v
}

/// The protocol's effects: the stop rule at the loosest tolerance and the tightest against
/// the loosest tolerance under the residual rule (protocols study); the L-BFGS memory at the
/// speed study's tightest tolerance on each realization's longest ladder.
pub fn protocol_effects(m: &Table) -> Vec<Effect> {
    let tol = |i: usize, t: f64| num(m, "tolerance", i) == Some(t);
    let stop = |i: usize, s: &str| text(m, "stop", i) == s;
    let p = "protocols-tetrahedra";
    let mut out = Vec::new();
    let tols = tolerances(m, p, |_| true);
    if let (Some(&loose), Some(&tight)) = (tols.first(), tols.last()) {
        let settled = method_phi(m, p, |i| tol(i, loose) && stop(i, "settled"));
        let residual = method_phi(m, p, |i| tol(i, loose) && stop(i, "residuals"));
        out.push(paired(
            &format!("rungs stopped once settled, against on residuals (tolerance {loose:e})"),
            p,
            &settled,
            &residual,
        ));
        if tight < loose {
            let fine = method_phi(m, p, |i| tol(i, tight) && stop(i, "residuals"));
            out.push(paired(
                &format!("force tolerance {tight:e}, against {loose:e} (rungs on residuals)"),
                p,
                &fine,
                &residual,
            ));
        }
    }
    let lbfgs = |i: usize| text(m, "minimizer", i) == "lbfgs";
    if let Some(&t) = tolerances(m, "speed", lbfgs).last() {
        let longest = (0..m.len())
            .filter(|&i| text(m, "study", i) == "speed")
            .filter_map(|i| num(m, "ladder_len", i))
            .fold(0.0, f64::max);
        let memory = |k: f64| {
            method_phi(m, "speed", |i| {
                lbfgs(i)
                    && tol(i, t)
                    && num(m, "ladder_len", i) == Some(longest)
                    && num(m, "lbfgs_memory", i) == Some(k)
            })
        };
        let m120 = memory(120.0);
        for k in [10.0, 250.0] {
            out.push(paired(
                &format!("L-BFGS memory {k}, against 120 (tolerance {t:e})"),
                "speed",
                &memory(k),
                &m120,
            ));
        }
    }
    out
}

/// Least-squares polynomial of `degree` (1 or 2) through `pts` (x, y): its value at x = 0.
fn intercept(pts: &[(f64, f64)], degree: usize) -> Option<f64> {
    let k = degree + 1;
    if pts.len() < k {
        return None;
    }
    // Normal equations A c = b with A_ij = Σ x^(i+j), b_i = Σ x^i y, by Gaussian elimination.
    let mut a = vec![vec![0.0; k + 1]; k];
    for &(x, y) in pts {
        for (i, row) in a.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().take(k).enumerate() {
                *v += x.powi((i + j) as i32);
            }
            row[k] += x.powi(i as i32) * y;
        }
    }
    for col in 0..k {
        let piv = (col..k).max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs()))?;
        a.swap(col, piv);
        if a[col][col].abs() < 1e-300 {
            return None;
        }
        let pivot = a[col].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot[col];
                for (v, p) in row.iter_mut().zip(&pivot).skip(col) {
                    *v -= f * p;
                }
            }
        }
    }
    Some(a[0][k] / a[0][0]).filter(|v| v.is_finite())
}

/// The fit's effects, refitted from the `ladder` rows of the `tetrahedra` study (both cells):
/// φ = φ_J + b ⟨δ⟩ through the 3, 5 and all accepted rungs, and a quadratic in ⟨δ⟩ through all,
/// each against the release's line through the lowest 4.
pub fn fit_effects(ladder: &Table) -> Vec<Effect> {
    let mut rungs: BTreeMap<Real, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for i in 0..ladder.len() {
        if text(ladder, "study", i) != "tetrahedra" || text(ladder, "shape", i) != "tetrahedron" {
            continue;
        }
        if !matches!(text(ladder, "status", i).as_str(), "converged" | "settled") {
            continue;
        }
        if let (Some(n), Some(seed), Some(p), Some(phi), Some(d)) = (
            num(ladder, "n", i),
            num(ladder, "seed", i),
            num(ladder, "p_ext", i),
            num(ladder, "phi", i),
            num(ladder, "mean_depth", i),
        ) {
            rungs
                .entry((n as u64, seed as u64, text(ladder, "cell", i)))
                .or_default()
                .push((p, d, phi));
        }
    }
    let variants: [(&str, usize, usize); 4] = [
        ("line through the lowest 3 rungs, against 4", 3, 1),
        ("line through the lowest 5 rungs, against 4", 5, 1),
        ("line through every rung, against the lowest 4", usize::MAX, 1),
        (
            "quadratic in ⟨δ⟩ through every rung, against the line through the lowest 4",
            usize::MAX,
            2,
        ),
    ];
    let sizes: Vec<u64> = {
        let mut v: Vec<u64> = rungs.keys().map(|k| k.0).collect();
        v.dedup();
        v
    };
    let from = format!("tetrahedra, N = {}", crate::compare::join(&sizes));
    variants
        .iter()
        .map(|&(what, k, degree)| {
            let deltas = rungs
                .values()
                .filter_map(|r| {
                    let mut r = r.clone();
                    r.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let pts: Vec<(f64, f64)> = r.iter().map(|&(_, d, phi)| (d, phi)).collect();
                    let base = intercept(&pts[..pts.len().min(4)], 1).filter(|_| pts.len() >= 4)?;
                    let alt = intercept(&pts[..pts.len().min(k)], degree)
                        .filter(|_| k == usize::MAX || pts.len() >= k)?;
                    Some(alt - base)
                })
                .collect();
            Effect { what: what.into(), from: from.clone(), deltas }
        })
        .collect()
}

/// The section's Markdown.
pub fn gap_section(input: &GapInput) -> String {
    let paper = number(Claim::TetraPhiJ).value;
    let mut s = String::from("\n## Why φ_J differs from the paper's (tetrahedra)\n\n");
    let _ = writeln!(
        s,
        "The paper's mean φ_J over its variable cells is {}. Ours, per N, from the `tetrahedra` study (mean ± spread (n), and the difference):\n",
        fmt(paper)
    );
    s.push_str("| N | variable cell | − paper | fixed cell |\n| --- | --- | --- | --- |\n");
    let of = |cell: &str, n: u64| {
        let v: Vec<f64> = input
            .rows
            .iter()
            .filter(|r| r.study == "tetrahedra" && r.cell == cell && r.n == n)
            .filter_map(|r| r.phi_j)
            .collect();
        Stats::of(&v)
    };
    let mut sizes: Vec<u64> =
        input.rows.iter().filter(|r| r.study == "tetrahedra").map(|r| r.n).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let show = |st: &Option<Stats>| {
        st.as_ref()
            .map(|x| {
                format!(
                    "{} ± {} ({})",
                    fmt(x.mean),
                    x.sd.map(fmt).unwrap_or_else(|| "—".into()),
                    x.n
                )
            })
            .unwrap_or_else(|| "—".into())
    };
    let all: Vec<f64> = input
        .rows
        .iter()
        .filter(|r| r.study == "tetrahedra" && r.cell == "variable")
        .filter_map(|r| r.phi_j)
        .collect();
    for &n in &sizes {
        let v = of("variable", n);
        let d = v.as_ref().map(|x| fmt_signed(x.mean - paper)).unwrap_or_else(|| "—".into());
        let _ = writeln!(s, "| {n} | {} | {d} | {} |", show(&v), show(&of("fixed-shape", n)));
    }
    let pooled = Stats::of(&all);
    let _ = writeln!(
        s,
        "| all | {} | {} | |",
        show(&pooled),
        pooled.as_ref().map(|x| fmt_signed(x.mean - paper)).unwrap_or_else(|| "—".into())
    );
    s.push_str("\nHow far each choice moves φ_J, on the same realizations (φ_J with the choice − φ_J with the reference; mean ± standard error (n), range):\n\n");
    s.push_str(
        "| choice | measured on | mean change ± s.e. (n) | range |\n| --- | --- | --- | --- |\n",
    );
    let mut effects = protocol_effects(input.methods);
    effects.extend(fit_effects(input.ladder));
    for e in &effects {
        let m = e
            .mean()
            .map(|(m, se)| {
                format!(
                    "{} ± {} ({})",
                    fmt_signed(m),
                    se.map(fmt).unwrap_or_else(|| "—".into()),
                    e.deltas.len()
                )
            })
            .unwrap_or_else(|| "no pairs in this run".into());
        let lo = e.deltas.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = e.deltas.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let range = if e.deltas.is_empty() {
            "—".into()
        } else {
            format!("{} … {}", fmt_signed(lo), fmt_signed(hi))
        };
        let _ = writeln!(s, "| {} | {} | {m} | {range} |", e.what, e.from);
    }
    s.push_str(&verdict(pooled.as_ref(), paper, &effects));
    s
}

/// Which measured choices move the mean φ_J by at least half the gap between ours and the
/// paper's (the gap itself judged against its standard error).
fn verdict(pooled: Option<&Stats>, paper: f64, effects: &[Effect]) -> String {
    let Some(p) = pooled else {
        return "\nVerdict: no φ_J of variable-cell tetrahedra in this run.\n".into();
    };
    let gap = p.mean - paper;
    let se = p.sd.map(|sd| sd / (p.n as f64).sqrt());
    let gap_text = format!(
        "{} ± {} (s.e., n = {})",
        fmt_signed(gap),
        se.map(fmt).unwrap_or_else(|| "—".into()),
        p.n
    );
    if se.is_some_and(|e| gap.abs() <= 2.0 * e) {
        return format!("\nVerdict: our pooled mean differs from the paper's by {gap_text}, within twice its standard error: the seed-to-seed spread accounts for it.\n");
    }
    let big: Vec<String> = effects
        .iter()
        .filter_map(|e| e.mean().map(|(m, _)| (e, m)))
        .filter(|(_, m)| m.abs() >= 0.5 * gap.abs())
        .map(|(e, m)| format!("{} ({})", e.what, fmt_signed(m)))
        .collect();
    if big.is_empty() {
        format!("\nVerdict: our pooled mean differs from the paper's by {gap_text}; none of the choices measured here moves it by half as much, so the difference lies in what this reproduction cannot vary (the paper's minimizer settings and its extrapolation are not fully stated).\n")
    } else {
        format!("\nVerdict: our pooled mean differs from the paper's by {gap_text}; choices that move φ_J by at least half of that: {}.\n", big.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intercepts_of_exact_lines_and_parabolas() {
        let line: Vec<(f64, f64)> =
            (1..6).map(|i| (i as f64 * 0.01, 0.63 + 0.4 * i as f64 * 0.01)).collect();
        assert!((intercept(&line, 1).unwrap() - 0.63).abs() < 1e-14);
        let parab: Vec<(f64, f64)> = (1..6)
            .map(|i| {
                let x = i as f64 * 0.01;
                (x, 0.62 + 0.5 * x - 3.0 * x * x)
            })
            .collect();
        assert!((intercept(&parab, 2).unwrap() - 0.62).abs() < 1e-12);
        assert_eq!(intercept(&line[..1], 1), None);
        assert_eq!(intercept(&[(0.01, 0.6), (0.01, 0.61)], 1), None);
    }

    #[test]
    fn effects_pair_realizations_and_the_verdict_names_the_large_ones() {
        let a: BTreeMap<Real, f64> =
            [((400, 1, "variable".into()), 0.630), ((400, 2, "variable".into()), 0.640)].into();
        let b: BTreeMap<Real, f64> =
            [((400, 1, "variable".into()), 0.635), ((400, 3, "variable".into()), 0.6)].into();
        let e = paired("x", "s", &a, &b);
        assert_eq!(e.deltas.len(), 1);
        assert!((e.deltas[0] + 0.005).abs() < 1e-15);
        let pooled = Stats { mean: 0.637, sd: Some(0.002), n: 16 };
        let small =
            Effect { what: "small".into(), from: String::new(), deltas: vec![0.001, -0.001] };
        let large =
            Effect { what: "large".into(), from: String::new(), deltas: vec![-0.008, -0.006] };
        let v = verdict(Some(&pooled), 0.627, &[small.clone(), large]);
        assert!(v.contains("large (-0.007000)") && !v.contains("small"), "{v}");
        assert!(verdict(Some(&pooled), 0.627, &[small]).contains("none of the choices"));
        let noisy = Stats { mean: 0.630, sd: Some(0.02), n: 4 };
        assert!(verdict(Some(&noisy), 0.627, &[]).contains("spread accounts for it"));
    }
}
