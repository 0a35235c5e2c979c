//! `reports/REPORT.md`: for each paper figure its file, the paper's numbers
//! ([`crate::paper::PAPER`]), ours from the same release rows (mean ± spread, n) and a one-line
//! verdict ([`crate::compare`]), then T's large-N limit and noise floor per N. A pure function
//! of its inputs, so the file's bytes depend on the data only.

use std::fmt::Write as _;

use crate::compare::{compare_all, fmt, join, Comparison, JammedPacking, Stats, Yield};
use crate::finite_size::large_n_limit;
use crate::paper::{number, Claim};

/// What the report is written from.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// Figure ids of the plan (paper figures start with `fig`).
    pub figures: &'a [String],
    /// Every realization's jammed packing ([`crate::compare::jammed_rows`]).
    pub rows: &'a [JammedPacking],
    /// Every shear history's yield.
    pub yields: &'a [Yield],
    /// The `methods` table (φ_J per protocol variant).
    pub methods: &'a crate::table::Table,
    /// The `ladder` table (φ and ⟨δ⟩ per rung).
    pub ladder: &'a crate::table::Table,
}

/// The Markdown of `REPORT.md`.
pub fn report_markdown(input: &ReportInput) -> String {
    let mut s = String::from("# jamflow against the paper\n\n");
    let comparisons = compare_all(input.rows, input.yields);
    s.push_str(&sizes_note(&comparisons));
    s.push_str(RULES);
    s.push_str("| figure | file | quantity | paper | ours: mean ± spread (n) | N | verdict |\n| --- | --- | --- | --- | --- | --- | --- |\n");
    for id in input.figures.iter().filter(|f| f.starts_with("fig")) {
        let file = format!("[`figures/{id}.svg`](figures/{id}.svg)");
        let here: Vec<&Comparison> =
            comparisons.iter().filter(|c| c.paper.figure == id.as_str()).collect();
        if here.is_empty() {
            let _ = writeln!(s, "| {id} | {file} | — | no number quoted | — | — | — |");
        }
        for c in here {
            let _ = writeln!(
                s,
                "| {id} | {file} | {} | {} | {} | {} | {} |",
                cell(c.paper.quantity),
                cell(c.paper.quoted),
                cell(&ours_cell(c)),
                join(&c.ours.sizes),
                cell(&c.verdict)
            );
        }
    }
    s.push_str(&t_section(input.rows));
    s.push_str(&crate::phi_j_gap::gap_section(&crate::phi_j_gap::GapInput {
        rows: input.rows,
        methods: input.methods,
        ladder: input.ladder,
    }));
    s.push_str("\nSources of the paper's numbers:\n\n");
    for c in &comparisons {
        let _ = writeln!(s, "- {} ({}): {}", c.paper.quoted, c.paper.figure, c.paper.source);
    }
    s
}

const RULES: &str =
    "Ours are the jammed packings (ladder's first pressure) of each realization, from the same \
tables the figures read. Spread = sample standard deviation over realizations; n = realizations \
(for a fit, its points and the fit's standard error). A mean agrees when |ours − paper| ≤ 2σ + \
the paper's rounding (half a unit of its last quoted digit), σ the standard error of the \
difference of two means with the paper's realizations as spread as ours; a yield also allows \
the schedule's step. S2 is the paper's 2 λ_max(Q) − 1.\n\n";

/// Whether the run has the paper's sizes: a quick profile's report says so first. Read off the
/// data (not the profile's name), so the same data give the same file.
fn sizes_note(comparisons: &[Comparison]) -> String {
    let off = comparisons.iter().filter(|c| c.ours.stats.is_some() && !c.ours.paper_sizes).count();
    if off == 0 {
        "Every number below is at the paper's sizes.\n\n".into()
    } else {
        format!(
            "This run's sizes and seeds are not the paper's (a reduced profile such as `quick`): {off} of the \
             comparisons below are at other sizes (column N), and their verdicts say so.\n\n"
        )
    }
}

/// A Markdown table cell: `|` escaped so that it does not end the cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

fn ours_cell(c: &Comparison) -> String {
    let mut v = match (c.ours.stats, c.ours.fit_err) {
        (None, _) => "—".to_string(),
        (Some(stats), Some(e)) => {
            format!("{} ± {} (fit, n = {})", fmt(stats.mean), fmt(e), stats.n)
        }
        (Some(stats), None) => match stats.sd {
            Some(sd) => format!("{} ± {} (n = {})", fmt(stats.mean), fmt(sd), stats.n),
            None => format!("{} (n = {})", fmt(stats.mean), stats.n),
        },
    };
    for note in &c.ours.notes {
        let _ = write!(v, "; {note}");
    }
    v
}

/// Fig. 2b's T per N with its random baseline, and the large-N fit.
fn t_section(rows: &[JammedPacking]) -> String {
    let r: Vec<&JammedPacking> = rows
        .iter()
        .filter(|x| x.study == "tetrahedra" && x.shape == "tetrahedron" && x.cell == "variable")
        .collect();
    let mut s = String::from("\n## Fig. 2b: T's large-N limit and its noise floor\n\n");
    if r.is_empty() {
        s.push_str("No variable-cell tetrahedra in this run.\n");
        return s;
    }
    let width = r.iter().find_map(|x| x.t_bin_width).unwrap_or(f64::NAN);
    let _ = writeln!(
        s,
        "T integrates |g − 1| over [R_min, 4 R_min] on bins of {width} R_min; g is normalised by N ρ ΔV (N pairs per grain). \
         The random baseline is T of an ideal gas at the same N, density and bins (Poisson pair counts, closed form): \
         the part of T that counting noise alone gives, ∝ N^(-1/2).\n"
    );
    s.push_str("| N | n | T: mean ± spread | random baseline | T − baseline |\n| --- | --- | --- | --- | --- |\n");
    let mut ns: Vec<u64> = r.iter().map(|x| x.n).collect();
    ns.sort_unstable();
    ns.dedup();
    for n in ns {
        let at: Vec<&&JammedPacking> = r.iter().filter(|x| x.n == n).collect();
        let t = Stats::of(&at.iter().filter_map(|x| x.t).collect::<Vec<_>>());
        let b = Stats::of(&at.iter().filter_map(|x| x.t_random).collect::<Vec<_>>());
        let (Some(t), Some(b)) = (t, b) else { continue };
        let sd = t.sd.map(|v| format!(" ± {}", fmt(v))).unwrap_or_default();
        let _ = writeln!(
            s,
            "| {n} | {} | {}{sd} | {} | {} |",
            t.n,
            fmt(t.mean),
            fmt(b.mean),
            fmt(t.mean - b.mean)
        );
    }
    match large_n_limit(&r.iter().filter_map(|x| Some((x.n, x.t?))).collect::<Vec<_>>()) {
        Some(f) => {
            let err = f.limit_err.map(|e| format!(" ± {}", fmt(e))).unwrap_or_default();
            let _ = writeln!(
                s,
                "\nFit T = T_∞ + a N^(-1/2) over {} realizations at N = {}: T_∞ = {}{err}, a = {} (the paper: {} at N = 1600, {} extrapolated).",
                f.points,
                join(&f.sizes),
                fmt(f.limit),
                fmt(f.slope),
                number(Claim::TetraT1600).quoted,
                number(Claim::TetraTInfinite).quoted
            );
        }
        None => s.push_str("\nOne size only: no large-N fit.\n"),
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra(n: u64, seed: u64, t: f64) -> JammedPacking {
        JammedPacking {
            study: "tetrahedra".into(),
            shape: "tetrahedron".into(),
            s: None,
            n,
            seed,
            cell: "variable".into(),
            phi_j: Some(0.64),
            t: Some(t),
            t_random: Some(0.76 / (n as f64).sqrt()),
            t_bin_width: Some(0.1),
            z_ff: 1.2,
            s2: None,
            s2_random: None,
        }
    }

    #[test]
    fn every_paper_figure_gets_a_row_and_the_quick_profile_says_its_sizes_differ() {
        let rows: Vec<JammedPacking> = [50u64, 100, 200]
            .iter()
            .flat_map(|&n| {
                (1..=3).map(move |k| tetra(n, k, 0.05 + 0.3 / (n as f64).sqrt() + 0.001 * k as f64))
            })
            .collect();
        let figures: Vec<String> =
            ["fig1c", "fig2b", "fig6", "spheres"].iter().map(|s| s.to_string()).collect();
        let no_methods = crate::table::Table::new(&crate::result_tables::MethodRow::SPEC);
        let no_ladder = crate::table::Table::new(&crate::result_tables::LadderRow::SPEC);
        let md = report_markdown(&ReportInput {
            figures: &figures,
            rows: &rows,
            yields: &[],
            methods: &no_methods,
            ladder: &no_ladder,
        });
        // φ_J, T at N = 1600, T_∞ and Z_ff (N ≥ 400) are measured at other sizes: 4 flagged.
        assert!(md.contains("This run's sizes and seeds are not the paper's (a reduced profile such as `quick`): 4 of the comparisons"), "{md}");
        assert!(md.contains(
            "| fig1c | [`figures/fig1c.svg`](figures/fig1c.svg) | — | no number quoted |"
        ));
        assert!(md.contains("| fig2b | [`figures/fig2b.svg`](figures/fig2b.svg) | mean T, tetrahedra, variable cell, N = 1600 | 0.064 |"));
        assert!(md.contains("| fig6 | [`figures/fig6.svg`](figures/fig6.svg) | yield τ_xy / p, 1600 cubes, ramp | ≈ 0.035 | — |  | no data in this run |"), "{md}");
        assert!(!md.contains("| spheres |"), "only the paper's figures");
        // Seven cells per row: a verdict's |Δ| is escaped, not a cell boundary.
        for l in md.lines().filter(|l| l.starts_with("| fig")) {
            let bars =
                l.char_indices().filter(|&(i, c)| c == '|' && !l[..i].ends_with('\\')).count();
            assert_eq!(bars, 8, "{l}");
        }
        assert_eq!(cell("agrees: |Δ| ≤ 1"), "agrees: \\|Δ\\| ≤ 1");
        // T per N with the baseline: N = 50 has T mean 0.05 + 0.3/√50 + 0.002 = 0.09443.
        assert!(md.contains("| 50 | 3 | 0.09443 ± 0.001000 | 0.1075 | -0.01305 |"), "{md}");
        // The fit recovers T_∞ = 0.052 (the seeds' offsets average to 0.002).
        assert!(md.contains("T_∞ = 0.05200 ± "), "{md}");
        assert_eq!(
            md,
            report_markdown(&ReportInput {
                figures: &figures,
                rows: &rows,
                yields: &[],
                methods: &no_methods,
                ladder: &no_ladder,
            })
        );
        let at_paper: Vec<JammedPacking> = [100u64, 400, 1600]
            .iter()
            .flat_map(|&n| (1..=4).map(move |k| tetra(n, k, 0.06 + 0.001 * k as f64)))
            .collect();
        let paper = report_markdown(&ReportInput {
            figures: &figures,
            rows: &at_paper,
            yields: &[],
            methods: &no_methods,
            ladder: &no_ladder,
        });
        assert!(paper.contains("Every number below is at the paper's sizes."), "{paper}");
    }
}
