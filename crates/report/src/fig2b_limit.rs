//! Fig. 2b's second panel: T against N^(-1/2), with the large-N fit
//! ([`crate::finite_size`]) and its limit at N^(-1/2) = 0, T's random baseline at each N (the
//! counting-noise floor, which falls on a line through the origin) and the paper's two numbers.

use crate::chart::{Axis, Colour, LineKind, Marker, Panel, Series};
use crate::compare::fmt;
use crate::finite_size::large_n_limit;
use crate::paper::{number, Claim};

/// One realization of Fig. 2b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TPoint {
    /// Number of grains N.
    pub n: u64,
    /// Translational order T.
    pub t: f64,
    /// T's random baseline at the same N and bins.
    pub t_random: Option<f64>,
}

fn x_of(n: u64) -> f64 {
    1.0 / (n as f64).sqrt()
}

/// Distinct sizes of `pts`, increasing.
fn sizes(pts: &[TPoint]) -> Vec<u64> {
    let mut v: Vec<u64> = pts.iter().map(|p| p.n).collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// The fitted T_∞ and its standard error, for a reference line on the T–φ_J panel.
pub fn t_infinity(pts: &[TPoint]) -> Option<(f64, Option<f64>)> {
    large_n_limit(&pts.iter().map(|p| (p.n, p.t)).collect::<Vec<_>>())
        .map(|f| (f.limit, f.limit_err))
}

/// The panel. Colours follow the sizes in increasing order, as the T–φ_J panel's groups do.
pub fn t_limit_panel(pts: &[TPoint]) -> Panel {
    let mut p = Panel::new(
        "large-N limit and noise floor",
        Axis::linear("N^(-1/2)", ""),
        Axis::linear("T", ""),
    );
    let ns = sizes(pts);
    for (i, &n) in ns.iter().enumerate() {
        let xy = pts.iter().filter(|q| q.n == n).map(|q| (x_of(n), q.t)).collect();
        p.series.push(Series::scatter(&format!("N = {n}"), xy).colour(Colour::Palette(i)));
    }
    let floor: Vec<(f64, f64)> = ns
        .iter()
        .filter_map(|&n| {
            let v: Vec<f64> = pts.iter().filter(|q| q.n == n).filter_map(|q| q.t_random).collect();
            (!v.is_empty()).then(|| (x_of(n), v.iter().sum::<f64>() / v.len() as f64))
        })
        .collect();
    if !floor.is_empty() {
        p.series.push(
            Series::line_markers("random baseline (ideal gas, same N and bins)", floor)
                .colour(Colour::Grey)
                .marker(Marker::Hollow)
                .line_kind(LineKind::Dashed),
        );
    }
    if let Some(f) = large_n_limit(&pts.iter().map(|q| (q.n, q.t)).collect::<Vec<_>>()) {
        let x_max = x_of(f.sizes[0]);
        p.series.push(
            Series::line(
                "fit T_∞ + a N^(-1/2)",
                vec![(0.0, f.limit), (x_max, f.limit + f.slope * x_max)],
            )
            .colour(Colour::Black),
        );
        let err = f.limit_err.map(|e| format!(" ± {}", fmt(e))).unwrap_or_default();
        let mut lim =
            Series::scatter(&format!("T_∞ = {}{err}", fmt(f.limit)), vec![(0.0, f.limit)])
                .colour(Colour::Black);
        if let Some(e) = f.limit_err {
            lim = lim.y_err(vec![e]);
        }
        p.series.push(lim);
    }
    let (at, inf) = (number(Claim::TetraT1600), number(Claim::TetraTInfinite));
    p.series.push(
        Series::scatter(
            &format!("paper: {} at N = 1600, {} at N → ∞", at.quoted, inf.quoted),
            vec![(x_of(1600), at.value), (0.0, inf.value)],
        )
        .colour(Colour::Black)
        .marker(Marker::Hollow),
    );
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panel_has_the_sizes_the_baseline_the_fit_and_the_paper() {
        let pts: Vec<TPoint> = [100u64, 400, 1600]
            .iter()
            .flat_map(|&n| {
                [0.9, 1.1].map(|k| TPoint {
                    n,
                    t: 0.058 + k * 0.24 / (n as f64).sqrt(),
                    t_random: Some(0.76 / (n as f64).sqrt()),
                })
            })
            .collect();
        let p = t_limit_panel(&pts);
        let labels: Vec<&str> = p.series.iter().filter_map(|s| s.label.as_deref()).collect();
        assert_eq!(labels[..3], ["N = 100", "N = 400", "N = 1600"]);
        assert!(labels.contains(&"random baseline (ideal gas, same N and bins)"));
        // The seeds scatter symmetrically about the model: the fit returns T_∞ = 0.058.
        let (t_inf, err) = t_infinity(&pts).unwrap();
        assert!((t_inf - 0.058).abs() < 1e-12, "{t_inf}");
        assert!(err.unwrap() > 0.0);
        assert!(labels.iter().any(|l| l.starts_with("T_∞ = 0.05800 ± ")), "{labels:?}");
        assert!(labels.contains(&"paper: 0.064 at N = 1600, 0.058 at N → ∞"));
        // One size: no fit, the rest still drawn.
        let one = t_limit_panel(&pts[..2]);
        assert!(one.series.iter().all(|s| !s.label.as_deref().unwrap_or("").starts_with("fit")));
    }
}
