//! Our value of each of the paper's numbers ([`crate::paper::PAPER`]) from the release's rows,
//! with a verdict: agrees within the spread, or differs and by how much.
//!
//! Rows: a realization's jammed packing (the analysed row at its highest p_ext), as the
//! figures use them. Spread = sample standard deviation over realizations, n = realizations.
//!
//! Verdict rule for a mean: the paper's value was itself a mean over its own realizations,
//! so the difference is judged against the combined standard error, with the paper's
//! realizations assumed as spread as ours: σ = (sd/√n) √(1 + n/n_paper). It agrees when
//! |ours − paper| ≤ 2σ + the paper's rounding. One realization gives no spread: then only the
//! rounding (and, for a yield, the schedule's step) counts.

use crate::finite_size::{large_n_limit, LargeNLimit};
use crate::paper::{Claim, PaperNumber, Sizes};
use crate::table::{Table, Value};

/// One realization's jammed packing.
#[derive(Debug, Clone, PartialEq)]
pub struct JammedPacking {
    pub study: String,
    pub shape: String,
    pub s: Option<f64>,
    pub n: u64,
    pub seed: u64,
    pub cell: String,
    pub phi_j: Option<f64>,
    pub t: Option<f64>,
    pub t_random: Option<f64>,
    pub t_bin_width: Option<f64>,
    pub z_ff: f64,
    /// λ_max(Q) (the tables' `s2_lambda_q`).
    pub s2: Option<f64>,
    /// λ_max(Q) of random orientations at the same N (`s2_lambda_q_random`).
    pub s2_random: Option<f64>,
}

/// A yield read off one shear history (the aggregate's `shear.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct Yield {
    pub study: String,
    pub n: u64,
    pub seed: u64,
    /// How the start was jammed: `variable` or `fixed-shape`.
    pub cell: String,
    /// `oscillatory` or `ramp`.
    pub protocol: String,
    /// Δτ_xy / p at yield; `None` when the schedule never yielded.
    pub over_p: Option<f64>,
    /// The schedule's largest |Δτ_xy| / p.
    pub amplitude_over_p: f64,
    /// The schedule's step in Δτ_xy / p: how finely it locates a yield.
    pub step_over_p: f64,
}

/// A numeric cell (u64 as f64); `None` when null or absent.
pub(crate) fn num(t: &Table, c: &str, i: usize) -> Option<f64> {
    match t.column(c).map(|col| col.get(i)) {
        Some(Value::F64(v)) => Some(v),
        Some(Value::U64(v)) => Some(v as f64),
        _ => None,
    }
}

/// A string cell; empty when null or absent.
pub(crate) fn text(t: &Table, c: &str, i: usize) -> String {
    match t.column(c).map(|col| col.get(i)) {
        Some(Value::Str(s)) => s,
        _ => String::new(),
    }
}

/// The jammed packing of every analysed realization of a `packings` table (its row with a T
/// at the highest p_ext), in row order.
pub fn jammed_rows(p: &Table) -> Vec<JammedPacking> {
    let key = |i: usize| {
        (
            text(p, "study", i),
            text(p, "shape", i),
            num(p, "s", i).map(f64::to_bits),
            num(p, "n", i).map(f64::to_bits),
            num(p, "seed", i).map(f64::to_bits),
            text(p, "cell", i),
        )
    };
    let mut best: Vec<(usize, f64)> = Vec::new();
    for i in (0..p.len()).filter(|&i| num(p, "t_order", i).is_some()) {
        let pe = num(p, "p_ext", i).unwrap_or(f64::NEG_INFINITY);
        match best.iter_mut().find(|(j, _)| key(*j) == key(i)) {
            Some(b) if pe > b.1 => *b = (i, pe),
            Some(_) => {}
            None => best.push((i, pe)),
        }
    }
    best.iter()
        .map(|&(i, _)| JammedPacking {
            study: text(p, "study", i),
            shape: text(p, "shape", i),
            s: num(p, "s", i),
            n: num(p, "n", i).unwrap_or(0.0) as u64,
            seed: num(p, "seed", i).unwrap_or(0.0) as u64,
            cell: text(p, "cell", i),
            phi_j: num(p, "phi_j", i),
            t: num(p, "t_order", i),
            t_random: num(p, "t_order_random", i),
            t_bin_width: num(p, "t_bin_width", i),
            z_ff: num(p, "z_ff", i).unwrap_or(f64::NAN),
            s2: num(p, "s2_lambda_q", i),
            s2_random: num(p, "s2_lambda_q_random", i),
        })
        .collect()
}

/// Mean, sample standard deviation (None below two values) and count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub mean: f64,
    pub sd: Option<f64>,
    pub n: usize,
}

impl Stats {
    /// The statistics of the finite values of `v`; `None` when there are none.
    pub fn of(v: &[f64]) -> Option<Stats> {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (n >= 2)
            .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        Some(Stats { mean, sd, n })
    }
}

/// Our side of one comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Ours {
    /// The value: a mean over realizations, a fit, or (for the trend) the s it rises at.
    pub stats: Option<Stats>,
    /// Standard error of `stats.mean` when it is a fit rather than a mean.
    pub fit_err: Option<f64>,
    /// The sizes our value is at.
    pub sizes: Vec<u64>,
    /// Whether those are the paper's.
    pub paper_sizes: bool,
    /// Facts beside the value (a random baseline, a count, per-s means).
    pub notes: Vec<String>,
    /// Tolerance beyond the rounding (a yield's schedule step).
    pub resolution: f64,
}

/// A comparison and its verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub paper: PaperNumber,
    pub ours: Ours,
    pub agrees: Option<bool>,
    pub verdict: String,
}

/// The sizes to compare at among `available` (increasing), and whether they are the paper's.
fn pick_sizes(sizes: Sizes, available: &[u64]) -> (Vec<u64>, bool) {
    let largest = available.last().map(|&n| vec![n]).unwrap_or_default();
    match sizes {
        Sizes::All(paper) => (available.to_vec(), available == paper),
        Sizes::Exactly(n) if available.contains(&n) => (vec![n], true),
        Sizes::Exactly(_) => (largest, false),
        Sizes::AtLeast(n) => {
            let v: Vec<u64> = available.iter().copied().filter(|&m| m >= n).collect();
            if v.is_empty() {
                (largest, false)
            } else {
                (v, true)
            }
        }
    }
}

fn sizes_of<'a>(rows: impl Iterator<Item = &'a JammedPacking>) -> Vec<u64> {
    let mut v: Vec<u64> = rows.map(|r| r.n).collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Rows of `study`, `shape` and cell (`None`: both) at the claim's sizes.
fn select<'a>(
    rows: &'a [JammedPacking],
    paper: &PaperNumber,
    study: &str,
    shape: &str,
    cell: Option<&str>,
) -> (Vec<&'a JammedPacking>, Vec<u64>, bool) {
    let base: Vec<&JammedPacking> = rows
        .iter()
        .filter(|r| r.study == study && r.shape == shape && cell.is_none_or(|c| r.cell == c))
        .collect();
    let (sizes, same) = pick_sizes(paper.sizes, &sizes_of(base.iter().copied()));
    (base.into_iter().filter(|r| sizes.contains(&r.n)).collect(), sizes, same)
}

fn ours(values: Vec<f64>, sizes: Vec<u64>, paper_sizes: bool) -> Ours {
    Ours {
        stats: Stats::of(&values),
        fit_err: None,
        sizes,
        paper_sizes,
        notes: Vec::new(),
        resolution: 0.0,
    }
}

/// Our value of `paper`'s number from the jammed rows and the yields.
pub fn measure(paper: &PaperNumber, rows: &[JammedPacking], yields: &[Yield]) -> Ours {
    let tetra_variable = || select(rows, paper, "tetrahedra", "tetrahedron", Some("variable"));
    match paper.claim {
        Claim::TetraPhiJ => {
            let (r, sizes, same) = tetra_variable();
            ours(r.iter().filter_map(|x| x.phi_j).collect(), sizes, same)
        }
        Claim::TetraT1600 => {
            let (r, sizes, same) = tetra_variable();
            let mut o = ours(r.iter().filter_map(|x| x.t).collect(), sizes, same);
            o.notes.extend(t_floor_note(&r));
            o
        }
        Claim::TetraTInfinite => {
            let (r, sizes, same) = tetra_variable();
            t_limit(&r, sizes, same)
        }
        Claim::TetraZff => {
            let (r, sizes, same) = select(rows, paper, "tetrahedra", "tetrahedron", None);
            ours(r.iter().map(|x| x.z_ff).collect(), sizes, same)
        }
        Claim::TetraFixedYield => {
            yield_of(paper, yields, "tetrahedra-shear", "fixed-shape", "oscillatory")
        }
        Claim::CubeS2 => cube_s2(paper, rows),
        Claim::CubeZff => {
            let (r, sizes, same) = select(rows, paper, "cubes", "cube", Some("variable"));
            ours(r.iter().map(|x| x.z_ff).collect(), sizes, same)
        }
        Claim::CubeYield => yield_of(paper, yields, "cubes-shear", "variable", "ramp"),
        Claim::FamilyZffLow => {
            let (r, sizes, same) =
                select(rows, paper, "octahedral", "octahedral", Some("variable"));
            ours(
                r.iter().filter(|x| x.s.is_some_and(|s| s <= 0.5 + 1e-9)).map(|x| x.z_ff).collect(),
                sizes,
                same,
            )
        }
        Claim::FamilyZffHigh => {
            let (r, sizes, same) =
                select(rows, paper, "octahedral", "octahedral", Some("variable"));
            let top = r.iter().filter_map(|x| x.s).fold(f64::NEG_INFINITY, f64::max);
            let mut o =
                ours(r.iter().filter(|x| x.s == Some(top)).map(|x| x.z_ff).collect(), sizes, same);
            if top.is_finite() {
                o.notes.push(format!("at s = {top}"));
            }
            o
        }
        Claim::FamilyPhiJRise => phi_j_rise(paper, rows),
    }
}

/// The mean random baseline of T and the bin width, beside T.
fn t_floor_note(r: &[&JammedPacking]) -> Option<String> {
    let floor = Stats::of(&r.iter().filter_map(|x| x.t_random).collect::<Vec<_>>())?;
    let width = r.iter().find_map(|x| x.t_bin_width).unwrap_or(f64::NAN);
    Some(format!(
        "random baseline (ideal gas, same N and bins of {width} R_min): {}",
        fmt(floor.mean)
    ))
}

/// T's large-N limit (fit over realizations), with the fitted limit of the baseline.
fn t_limit(r: &[&JammedPacking], sizes: Vec<u64>, same: bool) -> Ours {
    let fit = |f: &dyn Fn(&JammedPacking) -> Option<f64>| {
        large_n_limit(&r.iter().filter_map(|x| Some((x.n, f(x)?))).collect::<Vec<_>>())
    };
    let mut o = ours(Vec::new(), sizes, same);
    if let Some(LargeNLimit { limit, limit_err, points, .. }) = fit(&|x| x.t) {
        o.stats = Some(Stats { mean: limit, sd: None, n: points });
        o.fit_err = limit_err;
        o.notes.push("fit T = T_∞ + a N^(-1/2) over every realization".into());
    }
    if let Some(b) = fit(&|x| x.t_random) {
        o.notes.push(format!("the random baseline's own fit extrapolates to {:.4}", b.limit));
    }
    o
}

/// S2 in the paper's convention 2 λ_max(Q) − 1, with its random baseline and the count near
/// 0.2 (within the quotation's rounding).
fn cube_s2(paper: &PaperNumber, rows: &[JammedPacking]) -> Ours {
    let (r, sizes, same) = select(rows, paper, "cubes", "cube", Some("variable"));
    let lit: Vec<f64> = r.iter().filter_map(|x| x.s2).map(|s| 2.0 * s - 1.0).collect();
    let near = lit.iter().filter(|s| (**s - paper.value).abs() <= paper.rounding).count();
    let mut o = ours(lit.clone(), sizes, same);
    o.notes.push(format!("{near} of {} within {} ± {}", lit.len(), paper.value, paper.rounding));
    if let Some(b) =
        Stats::of(&r.iter().filter_map(|x| x.s2_random).map(|s| 2.0 * s - 1.0).collect::<Vec<_>>())
    {
        o.notes.push(format!("random orientations give {:.3}", b.mean));
    }
    o
}

/// Yields of the matching shear histories (Δτ_xy / p), the schedule's step as resolution.
fn yield_of(
    paper: &PaperNumber,
    yields: &[Yield],
    study: &str,
    cell: &str,
    protocol: &str,
) -> Ours {
    let base: Vec<&Yield> = yields
        .iter()
        .filter(|y| y.study == study && y.cell == cell && y.protocol == protocol)
        .collect();
    let mut ns: Vec<u64> = base.iter().map(|y| y.n).collect();
    ns.sort_unstable();
    ns.dedup();
    let (sizes, same) = pick_sizes(paper.sizes, &ns);
    let ys: Vec<&Yield> = base.into_iter().filter(|y| sizes.contains(&y.n)).collect();
    let mut o = ours(ys.iter().filter_map(|y| y.over_p).collect(), sizes, same);
    o.resolution = ys.iter().map(|y| y.step_over_p).fold(0.0, f64::max);
    let none = ys.iter().filter(|y| y.over_p.is_none()).count();
    if none > 0 {
        let amp = ys.iter().map(|y| y.amplitude_over_p).fold(0.0, f64::max);
        o.notes.push(format!(
            "{none} of {} histories did not yield up to |Δτ_xy|/p = {amp}",
            ys.len()
        ));
    }
    o
}

/// Mean φ_J per s, and the s interval over which it rises most steeply (its midpoint is the
/// value compared with the paper's s ≈ 0.5).
fn phi_j_rise(paper: &PaperNumber, rows: &[JammedPacking]) -> Ours {
    let (r, sizes, same) = select(rows, paper, "octahedral", "octahedral", Some("variable"));
    let mut by_s: Vec<(f64, Vec<f64>)> = Vec::new();
    for x in &r {
        let (Some(s), Some(p)) = (x.s, x.phi_j) else {
            continue;
        };
        match by_s.iter_mut().find(|(t, _)| *t == s) {
            Some(e) => e.1.push(p),
            None => by_s.push((s, vec![p])),
        }
    }
    by_s.sort_by(|a, b| a.0.total_cmp(&b.0));
    let means: Vec<(f64, f64)> =
        by_s.iter().filter_map(|(s, v)| Some((*s, Stats::of(v)?.mean))).collect();
    let mut o = ours(Vec::new(), sizes, same);
    o.notes
        .push(means.iter().map(|(s, m)| format!("s = {s}: {m:.4}")).collect::<Vec<_>>().join(", "));
    let steepest = means.windows(2).max_by(|a, b| {
        ((a[1].1 - a[0].1) / (a[1].0 - a[0].0)).total_cmp(&((b[1].1 - b[0].1) / (b[1].0 - b[0].0)))
    });
    if let Some(w) = steepest {
        o.stats = Some(Stats { mean: 0.5 * (w[0].0 + w[1].0), sd: None, n: r.len() });
        o.notes.push(format!("steepest rise between s = {} and {}", w[0].0, w[1].0));
        o.resolution = 0.5 * (w[1].0 - w[0].0);
    }
    o
}

/// Judge `ours` against `paper` by the rule of the module doc.
pub fn judge(paper: &PaperNumber, ours: Ours) -> Comparison {
    let Some(stats) = ours.stats else {
        let verdict = if ours.notes.is_empty() {
            "no data in this run"
        } else {
            "nothing to compare: see ours"
        }
        .to_string();
        return Comparison { paper: *paper, ours, agrees: None, verdict };
    };
    let se = ours.fit_err.or(stats.sd.map(|sd| sd / (stats.n as f64).sqrt()));
    let sigma = se.map(|e| e * (1.0 + stats.n as f64 / paper.realizations as f64).sqrt());
    let tol = 2.0 * sigma.unwrap_or(0.0) + paper.rounding + ours.resolution;
    let diff = stats.mean - paper.value;
    let agrees = diff.abs() <= tol;
    let mut why = Vec::new();
    if !ours.paper_sizes {
        why.push(format!("at N = {} (not the paper's sizes)", join(&ours.sizes)));
    }
    if sigma.is_none() {
        why.push("no spread (one realization or a two-point fit)".to_string());
    }
    let head = if agrees {
        format!("agrees: |Δ| = {} ≤ {}", fmt(diff.abs()), fmt(tol))
    } else {
        let k = sigma
            .filter(|s| *s > 0.0)
            .map(|s| format!(", {:.1} σ", diff.abs() / s))
            .unwrap_or_default();
        format!("differs by {}{k} (tolerance {})", fmt_signed(diff), fmt(tol))
    };
    let verdict = if why.is_empty() { head } else { format!("{head}; {}", why.join("; ")) };
    Comparison { paper: *paper, ours, agrees: Some(agrees), verdict }
}

/// Every number of the paper, measured and judged.
pub fn compare_all(rows: &[JammedPacking], yields: &[Yield]) -> Vec<Comparison> {
    crate::paper::PAPER.iter().map(|p| judge(p, measure(p, rows, yields))).collect()
}

/// Sizes as "100, 400, 1600".
pub fn join(sizes: &[u64]) -> String {
    sizes.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
}

/// Four significant digits, plain or scientific as the magnitude needs.
pub fn fmt(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if (1e-3..1e4).contains(&v.abs()) {
        let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// [`fmt`] with an explicit sign.
pub fn fmt_signed(v: f64) -> String {
    if v >= 0.0 {
        format!("+{}", fmt(v))
    } else {
        fmt(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::number;

    fn row(study: &str, shape: &str, n: u64, seed: u64, cell: &str) -> JammedPacking {
        JammedPacking {
            study: study.into(),
            shape: shape.into(),
            s: None,
            n,
            seed,
            cell: cell.into(),
            phi_j: None,
            t: None,
            t_random: None,
            t_bin_width: Some(0.1),
            z_ff: f64::NAN,
            s2: None,
            s2_random: None,
        }
    }

    /// φ_J of 12 realizations, mean 0.645, sd 0.003 (hand computed below): the standard error
    /// of the difference is (0.003/√12) √(1 + 12/12) = 0.0012247, the tolerance
    /// 2 × 0.0012247 + 0.0005 = 0.0029495 (printed 0.002949), and +0.018 is 14.7 σ.
    #[test]
    fn a_mean_is_judged_against_the_combined_standard_error() {
        // ±0.003 · √(11/12) about 0.645, six each way: sample sd exactly 0.003.
        let d = 0.003 * (11.0f64 / 12.0).sqrt();
        let rows: Vec<JammedPacking> = (0..12)
            .map(|k| JammedPacking {
                phi_j: Some(0.645 + if k % 2 == 0 { d } else { -d }),
                ..row("tetrahedra", "tetrahedron", [100, 400, 1600][k % 3], k as u64, "variable")
            })
            .collect();
        let c = judge(number(Claim::TetraPhiJ), measure(number(Claim::TetraPhiJ), &rows, &[]));
        let stats = c.ours.stats.unwrap();
        assert!(
            (stats.mean - 0.645).abs() < 1e-12
                && (stats.sd.unwrap() - 0.003).abs() < 1e-12
                && stats.n == 12
        );
        assert_eq!(c.agrees, Some(false));
        assert_eq!(c.verdict, "differs by +0.01800, 14.7 σ (tolerance 0.002949)");
        // The same spread about 0.628 agrees.
        let near: Vec<JammedPacking> = rows
            .iter()
            .map(|r| JammedPacking { phi_j: r.phi_j.map(|p| p - 0.017), ..r.clone() })
            .collect();
        let c = judge(number(Claim::TetraPhiJ), measure(number(Claim::TetraPhiJ), &near, &[]));
        assert_eq!(c.agrees, Some(true), "{}", c.verdict);
    }

    #[test]
    fn missing_sizes_fall_back_to_the_largest_and_say_so() {
        assert_eq!(pick_sizes(Sizes::Exactly(1600), &[50, 100, 200]), (vec![200], false));
        assert_eq!(pick_sizes(Sizes::Exactly(1600), &[100, 1600]), (vec![1600], true));
        assert_eq!(pick_sizes(Sizes::AtLeast(400), &[100, 400, 1600]), (vec![400, 1600], true));
        assert_eq!(pick_sizes(Sizes::AtLeast(400), &[50, 100]), (vec![100], false));
        assert_eq!(pick_sizes(Sizes::All(&[100, 400]), &[100, 400]), (vec![100, 400], true));
        let rows = vec![JammedPacking {
            t: Some(0.07),
            t_random: Some(0.02),
            ..row("tetrahedra", "tetrahedron", 200, 1, "variable")
        }];
        let c = judge(number(Claim::TetraT1600), measure(number(Claim::TetraT1600), &rows, &[]));
        assert!(
            c.verdict.contains("at N = 200 (not the paper's sizes)")
                && c.verdict.contains("no spread"),
            "{}",
            c.verdict
        );
        assert_eq!(
            c.ours.notes,
            vec!["random baseline (ideal gas, same N and bins of 0.1 R_min): 0.02000"]
        );
    }

    #[test]
    fn s2_is_read_in_the_papers_convention_with_its_count() {
        // λ_max(Q) = 0.6, 0.62, 0.9 -> 2 λ − 1 = 0.2, 0.24, 0.8; two of three within 0.2 ± 0.05.
        let rows: Vec<JammedPacking> = [0.6, 0.62, 0.9]
            .iter()
            .enumerate()
            .map(|(k, &s2)| JammedPacking {
                s2: Some(s2),
                s2_random: Some(0.56),
                ..row("cubes", "cube", 1600, k as u64, "variable")
            })
            .collect();
        let o = measure(number(Claim::CubeS2), &rows, &[]);
        assert!((o.stats.unwrap().mean - 1.24 / 3.0).abs() < 1e-12);
        assert_eq!(o.notes[0], "2 of 3 within 0.2 ± 0.05");
        assert_eq!(o.notes[1], "random orientations give 0.120");
    }

    #[test]
    fn the_phi_j_rise_is_located_between_two_shapes() {
        let mut rows = Vec::new();
        for (s, p) in [(0.0, 0.60), (0.25, 0.605), (0.5, 0.61), (0.625, 0.66), (1.0, 0.70)] {
            rows.push(JammedPacking {
                s: Some(s),
                phi_j: Some(p),
                ..row("octahedral", "octahedral", 1600, 1, "variable")
            });
        }
        let c = judge(
            number(Claim::FamilyPhiJRise),
            measure(number(Claim::FamilyPhiJRise), &rows, &[]),
        );
        assert_eq!(c.ours.notes[1], "steepest rise between s = 0.5 and 0.625");
        assert_eq!(c.agrees, Some(true), "{}", c.verdict);
        rows[3].phi_j = Some(0.615); // now steepest between 0.625 and 1
        let c = judge(
            number(Claim::FamilyPhiJRise),
            measure(number(Claim::FamilyPhiJRise), &rows, &[]),
        );
        assert_eq!(c.agrees, Some(false), "{}", c.verdict);
    }

    #[test]
    fn a_yield_allows_the_schedules_step_and_reports_histories_that_never_yield() {
        let y = |seed, over_p| Yield {
            study: "cubes-shear".into(),
            n: 1600,
            seed,
            cell: "variable".into(),
            protocol: "ramp".into(),
            over_p,
            amplitude_over_p: 0.05,
            step_over_p: 0.001,
        };
        let c = judge(
            number(Claim::CubeYield),
            measure(number(Claim::CubeYield), &[], &[y(1, Some(0.036))]),
        );
        assert_eq!(
            c.agrees,
            Some(true),
            "0.001 off, within the step 0.001 + rounding: {}",
            c.verdict
        );
        let o = measure(number(Claim::CubeYield), &[], &[y(1, None)]);
        assert!(o.stats.is_none());
        assert_eq!(o.notes, vec!["1 of 1 histories did not yield up to |Δτ_xy|/p = 0.05"]);
    }

    #[test]
    fn jammed_rows_take_the_analysed_row_at_the_highest_pressure() {
        use crate::result_tables::PackingRow;
        let p = |p_ext: f64, t: Option<f64>| PackingRow {
            p_ext,
            phi: 0.6,
            phi_j: Some(0.62),
            t_order: t,
            t_order_random: Some(0.07),
            t_bin_width: Some(0.1),
            z: 6.0,
            z_no_rattlers: 6.1,
            z_ff: 1.1,
            tau_max: 0.0,
            enthalpy: 0.0,
            iterations: 1,
            ..crate::result_tables::tests::packing_row()
        };
        let t = Table::from_rows(&[p(1e-5, Some(0.2)), p(1e-4, Some(0.1)), p(1e-3, None)]);
        let j = jammed_rows(&t);
        assert_eq!(j.len(), 1);
        assert_eq!((j[0].t, j[0].t_random, j[0].phi_j), (Some(0.1), Some(0.07), Some(0.62)));
    }

    #[test]
    fn numbers_print_with_four_significant_digits() {
        assert_eq!(fmt(0.0642), "0.06420");
        assert_eq!(fmt(1.2), "1.200");
        assert_eq!(fmt(5e-4), "5.000e-4");
        assert_eq!(fmt(0.0), "0");
    }
}
