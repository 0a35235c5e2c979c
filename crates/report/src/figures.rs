//! One function per figure of docs/design.md §6 (the paper's Figs. 1c–8c and our method charts). Each
//! takes plain data, writes `<dir>/fig<id>.svg` (dir = `reports/`) and returns its path.
//! Empty or non-finite data yields panels saying "no data", never a panic; inconsistent
//! lengths of parallel arrays are [`FigureError::LengthMismatch`].
//!
//! Units: stresses in Y (ratios to p_ext dimensionless), lengths in V_p^(1/3), angles in
//! degrees, times in seconds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use crate::chart::band::{Band, BandAxis};
use crate::chart::{
    write_figure, Annotation, Axis, Colour, Figure, LegendPos, LineKind, Marker, Panel, Series,
    Thumbnail,
};
use crate::error::FigureError;
use crate::scene::{faces_from_indices, Scene, SceneGrain};

pub use crate::minimization::{fig1c, CellFreedMark, TraceData};

/// A data point with optional symmetric error bars (half-widths, same units as the value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct XyPoint {
    pub x: f64,
    pub y: f64,
    pub x_err: Option<f64>,
    pub y_err: Option<f64>,
    /// Drawn as an open marker: a value its producer marks unreliable (e.g. a φ_J fitted
    /// through fewer than three converged rungs); [`ScatterData::open_note`] says what it means.
    pub open: bool,
}

impl XyPoint {
    /// A point without error bars.
    pub fn new(x: f64, y: f64) -> Self {
        XyPoint { x, y, x_err: None, y_err: None, open: false }
    }
}

/// A set of points drawn in one colour with one legend entry (e.g. one N, one seed, one cell).
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    pub label: String,
    pub points: Vec<XyPoint>,
}

/// A literature or reference point, drawn black, labelled beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct RefPoint {
    pub label: String,
    pub x: f64,
    pub y: f64,
}

/// A labelled curve y(x).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// Data of a scatter figure (2b, 3a, 3b, 5a, 5b, 7b, 8b, 8c): groups, reference points,
/// horizontal reference lines, reference bands, thumbnails.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterData {
    pub groups: Vec<Group>,
    pub references: Vec<RefPoint>,
    /// (label, y) drawn as grey dashed lines.
    pub hlines: Vec<(String, f64)>,
    /// Bands behind the data (a random baseline at each N, a literature value and its error).
    pub bands: Vec<Band>,
    /// Legend entry for the open markers (e.g. "open: φ_J unreliable"), shown when some point
    /// is open; `None` = no entry.
    pub open_note: Option<String>,
    pub thumbnails: Vec<Thumbnail>,
}

/// Cluster-size bins used to colour thumbnail grains (Figs. 2b, 5a, 8b). A grain's colour index
/// is the bin of the size of its face-face cluster.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterBins {
    /// Inclusive upper bounds of all bins but the last (open) one, increasing.
    pub upper: Vec<usize>,
}

impl Default for ClusterBins {
    /// Bins 1 | 2 | 3–4 | 5–9 | 10–19 | ≥ 20 grains.
    fn default() -> Self {
        ClusterBins { upper: vec![1, 2, 4, 9, 19] }
    }
}

impl ClusterBins {
    /// Colour index of a grain in a cluster of `size` grains.
    pub fn index(&self, size: usize) -> usize {
        self.upper.iter().position(|&u| size <= u).unwrap_or(self.upper.len())
    }
    /// The thumbnail palette and legend labels, one per bin.
    pub fn palette(&self) -> Vec<(RGBColor, String)> {
        const COLOURS: [RGBColor; 8] = [
            RGBColor(205, 205, 205),
            RGBColor(86, 180, 233),
            RGBColor(0, 114, 178),
            RGBColor(0, 158, 115),
            RGBColor(230, 159, 0),
            RGBColor(213, 94, 0),
            RGBColor(204, 121, 167),
            RGBColor(120, 60, 20),
        ];
        let mut out = Vec::new();
        let mut lo = 1usize;
        for (i, &u) in self.upper.iter().enumerate() {
            let label = if u <= lo { format!("{u}") } else { format!("{lo}–{u}") };
            out.push((COLOURS[i % COLOURS.len()], label));
            lo = u + 1;
        }
        out.push((COLOURS[self.upper.len() % COLOURS.len()], format!("≥ {lo}")));
        out
    }
}

fn check_len(figure: &str, what: &str, expected: usize, got: usize) -> Result<(), FigureError> {
    if expected != got {
        return Err(FigureError::LengthMismatch {
            figure: figure.into(),
            what: what.into(),
            expected,
            got,
        });
    }
    Ok(())
}

/// A series of `points` with their error bars.
fn points_series(label: &str, points: &[&XyPoint]) -> Series {
    let mut s = Series::scatter(label, points.iter().map(|p| (p.x, p.y)).collect());
    if points.iter().any(|p| p.x_err.is_some()) {
        s = s.x_err(points.iter().map(|p| p.x_err.unwrap_or(0.0)).collect());
    }
    if points.iter().any(|p| p.y_err.is_some()) {
        s = s.y_err(points.iter().map(|p| p.y_err.unwrap_or(0.0)).collect());
    }
    s
}

/// The group's series in colour `i`: its filled points (with the legend entry), then its open
/// points (same colour, hollow, no entry) if it has any.
fn group_series(i: usize, g: &Group) -> Vec<Series> {
    let (open, filled): (Vec<&XyPoint>, Vec<&XyPoint>) = g.points.iter().partition(|p| p.open);
    let mut v = vec![points_series(&g.label, &filled).colour(Colour::Palette(i))];
    if !open.is_empty() {
        v.push(points_series("", &open).colour(Colour::Palette(i)).marker(Marker::Hollow));
    }
    v
}

/// A panel of the data's groups, reference points, lines and bands.
fn scatter_panel(title: &str, x: Axis, y: Axis, d: &ScatterData) -> Panel {
    let mut p = Panel::new(title, x, y);
    for (i, g) in d.groups.iter().enumerate() {
        p.series.extend(group_series(i, g));
    }
    let any_open = d
        .groups
        .iter()
        .flat_map(|g| &g.points)
        .any(|q| q.open && q.x.is_finite() && q.y.is_finite());
    if let (true, Some(note)) = (any_open, &d.open_note) {
        p.series.push(Series::scatter(note, vec![]).colour(Colour::Black).marker(Marker::Hollow));
    }
    p.bands = d.bands.clone();
    for r in &d.references {
        p.series.push(
            Series::scatter("", vec![(r.x, r.y)]).colour(Colour::Black).marker(Marker::Hollow),
        );
        p.annotations.push(Annotation { x: r.x, y: r.y, text: format!("  {}", r.label) });
    }
    p.hlines = d.hlines.clone();
    p
}

/// Mean of y over all groups at each distinct x (exact x values), sorted by x; non-finite y
/// are left out of the mean.
pub fn mean_by_x(groups: &[Group]) -> Vec<(f64, f64)> {
    let mut acc: BTreeMap<u64, (f64, f64, usize)> = BTreeMap::new();
    for p in groups.iter().flat_map(|g| &g.points) {
        if p.x.is_finite() && p.y.is_finite() {
            // Key by the bit pattern of x + 0.0 so that -0 and +0 share a bin.
            let e = acc.entry((p.x + 0.0).to_bits()).or_insert((p.x, 0.0, 0));
            e.1 += p.y;
            e.2 += 1;
        }
    }
    let mut v: Vec<(f64, f64)> = acc.into_values().map(|(x, s, n)| (x, s / n as f64)).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

fn with_mean_line(mut p: Panel, groups: &[Group]) -> Panel {
    let m = mean_by_x(groups);
    if !m.is_empty() {
        p.series.push(Series::line("mean over realizations", m).colour(Colour::Black));
    }
    p
}

fn with_thumbnails(mut f: Figure, thumbs: &[Thumbnail], bins: &ClusterBins) -> Figure {
    f.thumbnails = thumbs.to_vec();
    f.thumbnail_palette = bins.palette();
    f.thumbnail_legend_title = "face-face cluster size:".into();
    f
}

/// An RDF curve of Fig. 2a.
#[derive(Debug, Clone, PartialEq)]
pub struct RdfCurve {
    pub label: String,
    /// r / R_min (R_min = minimum centroid separation of two touching grains).
    pub r_over_rmin: Vec<f64>,
    /// g(r).
    pub g: Vec<f64>,
    /// Translational order T of this packing, shown in the legend.
    pub t_order: Option<f64>,
}

/// Fig. 2a: RDFs of jammed tetrahedra, T in the legend.
pub fn fig2a(dir: &Path, curves: &[RdfCurve]) -> Result<PathBuf, FigureError> {
    let mut p = Panel::new(
        "radial distribution function",
        Axis::linear("r / R_min", ""),
        Axis::linear("g(r)", ""),
    );
    for (i, c) in curves.iter().enumerate() {
        check_len("2a", &format!("g of `{}`", c.label), c.r_over_rmin.len(), c.g.len())?;
        let label = match c.t_order {
            Some(t) => format!("{} (T = {:.3})", c.label, t),
            None => c.label.clone(),
        };
        let pts = c.r_over_rmin.iter().copied().zip(c.g.iter().copied()).collect();
        p.series.push(Series::line(&label, pts).colour(Colour::Palette(i)));
    }
    p.hlines.push(("g = 1".into(), 1.0));
    p.legend = LegendPos::UpperRight;
    write_figure(
        &Figure::new("2a", "Fig. 2a — RDF of hydrostatically jammed tetrahedra", vec![p], 1),
        dir,
    )
}

/// Fig. 2b: T against φ_J per N (groups) with the fitted large-N limit T_∞ as a line, T
/// against N^(-1/2) with that fit and T's random baseline beside it
/// ([`crate::fig2b_limit`], from `limit`: every realization's N, T and baseline), and
/// cluster-coloured thumbnails.
pub fn fig2b(
    dir: &Path,
    d: &ScatterData,
    limit: &[crate::fig2b_limit::TPoint],
    bins: &ClusterBins,
) -> Result<PathBuf, FigureError> {
    let mut p = scatter_panel(
        "translational order against jamming threshold",
        Axis::linear("φ_J", ""),
        Axis::linear("T", ""),
        d,
    );
    if let Some((t, err)) = crate::fig2b_limit::t_infinity(limit) {
        let err = err.map(|e| format!(" ± {}", crate::compare::fmt(e))).unwrap_or_default();
        p.hlines.push((format!("T_∞ = {}{err} (fit over N)", crate::compare::fmt(t)), t));
    }
    let panels = vec![p, crate::fig2b_limit::t_limit_panel(limit)];
    let f = with_thumbnails(
        Figure::new("2b", "Fig. 2b — T vs φ_J, variable cells (tetrahedra)", panels, 2),
        &d.thumbnails,
        bins,
    );
    write_figure(&f, dir)
}

/// Fig. 3a: Z_ff against T, fixed vs variable cell (groups), literature references.
pub fn fig3a(dir: &Path, d: &ScatterData) -> Result<PathBuf, FigureError> {
    let p = scatter_panel(
        "face-face contacts against translational order",
        Axis::linear("T", ""),
        Axis::linear("Z_ff", ""),
        d,
    );
    write_figure(
        &Figure::new("3a", "Fig. 3a — Z_ff vs T, fixed and variable cells", vec![p], 1),
        dir,
    )
}

/// Fig. 3b: T against τ_max (log axis: the variable cell's τ_max is near zero).
pub fn fig3b(dir: &Path, d: &ScatterData) -> Result<PathBuf, FigureError> {
    let p = scatter_panel(
        "translational order against residual shear stress",
        Axis::log("τ_max", "Y"),
        Axis::linear("T", ""),
        d,
    );
    write_figure(
        &Figure::new("3b", "Fig. 3b — T vs τ_max, fixed and variable cells", vec![p], 1),
        dir,
    )
}

/// One shear history (Figs. 4a, 4b).
#[derive(Debug, Clone, PartialEq)]
pub struct ShearSeries {
    /// e.g. "variable cell".
    pub label: String,
    /// Pseudo-time t.
    pub t: Vec<f64>,
    /// Δτ_xy / p_ext.
    pub dtau_over_p: Vec<f64>,
    /// Shear strain ε_xy.
    pub eps_xy: Vec<f64>,
    /// Volumetric strain ε_V.
    pub eps_v: Vec<f64>,
    /// Index of the yield step (the first unstable one), if one was detected.
    pub yield_index: Option<usize>,
    /// Its bracket (last stable, first unstable |Δτ_xy| / p_ext), if it brackets a yield stress.
    pub yield_bracket: Option<(f64, f64)>,
}

/// The yield annotation of a history: its label, with the bracket when there is one.
fn yield_text(h: &ShearSeries) -> String {
    match h.yield_bracket {
        Some((lo, hi)) => format!("yield, Δτ_xy/p ∈ ({lo:.1e}, {hi:.1e}] ({})", h.label),
        None => format!("yield ({})", h.label),
    }
}

fn check_history(fig: &str, h: &ShearSeries) -> Result<(), FigureError> {
    let n = h.t.len();
    check_len(fig, &format!("dtau_over_p of `{}`", h.label), n, h.dtau_over_p.len())?;
    check_len(fig, &format!("eps_xy of `{}`", h.label), n, h.eps_xy.len())?;
    check_len(fig, &format!("eps_v of `{}`", h.label), n, h.eps_v.len())
}

/// Fig. 4a: Δτ_xy/p, ε_xy and ε_V against pseudo-time, one colour per history.
pub fn fig4a(dir: &Path, hs: &[ShearSeries]) -> Result<PathBuf, FigureError> {
    let t = Axis::linear("pseudo-time t", "");
    let mut panels = vec![
        Panel::new("applied shear-stress difference", t.clone(), Axis::linear("Δτ_xy / p_ext", "")),
        Panel::new("shear strain", t.clone(), Axis::linear("ε_xy", "")),
        Panel::new("volumetric strain", t, Axis::linear("ε_V", "")),
    ];
    for (i, h) in hs.iter().enumerate() {
        check_history("4a", h)?;
        for (p, v) in panels.iter_mut().zip([&h.dtau_over_p, &h.eps_xy, &h.eps_v]) {
            let pts: Vec<(f64, f64)> = h.t.iter().copied().zip(v.iter().copied()).collect();
            if let Some(k) = h.yield_index.filter(|&k| k < pts.len()) {
                p.annotations.push(Annotation {
                    x: pts[k].0,
                    y: pts[k].1,
                    text: format!(" {}", yield_text(h)),
                });
            }
            p.series.push(Series::line(&h.label, pts).colour(Colour::Palette(i)));
        }
    }
    let mut f = Figure::new(
        "4a",
        "Fig. 4a — strain response to oscillatory shear stress (tetrahedra)",
        panels,
        1,
    );
    f.panel_height = 300;
    write_figure(&f, dir)
}

/// Fig. 4b: Lissajous–Bowditch curves ε_xy against Δτ_xy/p, yield point marked.
pub fn fig4b(dir: &Path, hs: &[ShearSeries]) -> Result<PathBuf, FigureError> {
    let mut p = Panel::new(
        "Lissajous–Bowditch curves",
        Axis::linear("Δτ_xy / p_ext", ""),
        Axis::linear("ε_xy", ""),
    );
    for (i, h) in hs.iter().enumerate() {
        check_history("4b", h)?;
        let pts: Vec<(f64, f64)> =
            h.dtau_over_p.iter().copied().zip(h.eps_xy.iter().copied()).collect();
        if let Some(k) = h.yield_index.filter(|&k| k < pts.len()) {
            p.series.push(
                Series::scatter("", vec![pts[k]]).colour(Colour::Black).marker(Marker::Hollow),
            );
            p.annotations.push(Annotation {
                x: pts[k].0,
                y: pts[k].1,
                text: format!("  {}", yield_text(h)),
            });
        }
        p.series.push(Series::line(&h.label, pts).colour(Colour::Palette(i)));
    }
    write_figure(
        &Figure::new("4b", "Fig. 4b — ε_xy vs Δτ_xy (tetrahedra, N = 100)", vec![p], 1),
        dir,
    )
}

/// The S2 axis of Figs. 5a, 5b, 6 and 8c. They plot the paper's convention, its own formula
/// S2 = 2 λ_max(Q) − 1 with Q = (1/N) Σ (3/2 u u − I/2) over each sorted director (the
/// analysis crate's `s2_literal`): the one of the three conventions whose random baseline
/// (0.121 at N = 1600) lies below the paper's S2 ≈ 0.2.
pub const S2_AXIS: &str = "S_2 = 2 λ_max(Q) − 1";

/// How many sample standard deviations of the random-orientation S2 a baseline band spans on
/// each side of its mean: ± 2 sd holds about 95 % of random draws at one N.
pub const BASELINE_SDS: f64 = 2.0;

/// Legend label of a random-orientation baseline band; `what` names the N, e.g. "N = 400".
pub fn s2_baseline_label(what: &str) -> String {
    format!("S_2 of random orientations, {what} (mean ± {BASELINE_SDS} sd)")
}

/// The random-orientation baseline of S2 at one N as a band on `axis`: mean ± [`BASELINE_SDS`]
/// sd, in colour `colour` (that of the N's group), labelled `label` ("" = no legend entry).
pub fn s2_baseline_band(
    label: &str,
    axis: BandAxis,
    mean: f64,
    sd: Option<f64>,
    colour: Colour,
) -> Band {
    Band::around(label, axis, mean, BASELINE_SDS * sd.unwrap_or(0.0), colour)
}

/// Fig. 5a: S2 against φ_J for cubes, thumbnails, the random-orientation baseline at each N
/// as a band (`d.bands`), φ_J open where unreliable.
pub fn fig5a(dir: &Path, d: &ScatterData, bins: &ClusterBins) -> Result<PathBuf, FigureError> {
    let p = scatter_panel(
        "nematic order against jamming threshold",
        Axis::linear("φ_J", ""),
        Axis::linear(S2_AXIS, ""),
        d,
    );
    let f = with_thumbnails(
        Figure::new("5a", "Fig. 5a — S_2 vs φ_J, cubes in variable cells", vec![p], 1),
        &d.thumbnails,
        bins,
    );
    write_figure(&f, dir)
}

/// Which S2 values the detail panel of Fig. 5b shows: the paper's inset shows "the variation
/// of Z_ff for small values of S2", small relative to the realizations at hand (S2 of a few
/// hundred cubes is far above that of 1600, and the sorting of axes among directors raises
/// every value), so the window is taken from the data: S2 ≤ S2_cut with
/// S2_cut = max(S2_min + `range_fraction` (S2_max − S2_min), the ⌈`min_share` n⌉-th smallest S2),
/// then capped at `cap` if one is given. The finite S2 values are S2_min ... S2_max, n of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallS2Window {
    /// Share of the observed S2 range from its low end, in (0, 1].
    pub range_fraction: f64,
    /// Share of the points the window holds at least, in (0, 1].
    pub min_share: f64,
    /// Absolute upper bound of the window (dimensionless S2), `None` = none.
    pub cap: Option<f64>,
}

impl Default for SmallS2Window {
    /// The lower half of the observed range, and at least half of the points; no cap.
    fn default() -> Self {
        SmallS2Window { range_fraction: 0.5, min_share: 0.5, cap: None }
    }
}

impl SmallS2Window {
    /// The window's upper end S2_cut for the values `s2` (non-finite ones ignored); `None`
    /// without any finite value.
    pub fn cut(&self, s2: &[f64]) -> Option<f64> {
        let mut v: Vec<f64> = s2.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let (lo, hi) = (v[0], v[v.len() - 1]);
        let by_range = lo + self.range_fraction.clamp(0.0, 1.0) * (hi - lo);
        let k =
            ((self.min_share.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
        let cut = by_range.max(v[k - 1]);
        Some(match self.cap {
            Some(c) if c.is_finite() => cut.min(c),
            _ => cut,
        })
    }
}

/// Fig. 5b: Z_ff against S2, with a second panel zoomed on small S2 (the paper's inset; the
/// window is [`SmallS2Window`]). The detail panel says "no data at this scale" when no point
/// falls in the window (only possible with a cap, or without data).
pub fn fig5b(dir: &Path, d: &ScatterData, window: &SmallS2Window) -> Result<PathBuf, FigureError> {
    let full = scatter_panel(
        "face-face contacts against nematic order",
        Axis::linear(S2_AXIS, ""),
        Axis::linear("Z_ff", ""),
        d,
    );
    let all_s2: Vec<f64> = d
        .groups
        .iter()
        .flat_map(|g| g.points.iter().filter(|p| p.y.is_finite()).map(|p| p.x))
        .collect();
    let cut = window.cut(&all_s2);
    let small = ScatterData {
        groups: d
            .groups
            .iter()
            .map(|g| Group {
                label: g.label.clone(),
                points: g
                    .points
                    .iter()
                    .copied()
                    .filter(|p| cut.is_some_and(|c| p.x <= c))
                    .collect(),
            })
            .collect(),
        bands: d.bands.clone(),
        ..ScatterData::default()
    };
    let title = match cut {
        Some(c) => format!("detail: small S_2 (S_2 ≤ {})", crate::chart::fmt_num(c)),
        None => "detail: small S_2".to_string(),
    };
    let mut zoom =
        scatter_panel(&title, Axis::linear(S2_AXIS, ""), Axis::linear("Z_ff", ""), &small);
    zoom.empty_message = Some(match cut {
        Some(c) => format!("no data at this scale (no S_2 ≤ {})", crate::chart::fmt_num(c)),
        None => "no data at this scale".to_string(),
    });
    // Stacked, not side by side: two columns make the SVG 1400 px wide, which a page shows
    // at about half size, its text a few pixels high.
    write_figure(&Figure::new("5b", "Fig. 5b — Z_ff vs S_2, cubes", vec![full, zoom], 1), dir)
}

/// Fig. 6 data: a shear ramp up to yield and back.
#[derive(Debug, Clone, PartialEq)]
pub struct RampData {
    /// Number of grains N.
    pub n: u64,
    /// Applied τ_xy / p_ext in step order (up, then down).
    pub tau_over_p: Vec<f64>,
    pub eps_v: Vec<f64>,
    pub z_ff: Vec<f64>,
    /// S2 in the convention of [`S2_AXIS`].
    pub s2: Vec<f64>,
    /// S2 of random orientations at this N: mean and sample standard deviation, if known.
    pub s2_random: Option<(f64, Option<f64>)>,
    /// The yield bracket (last stable, first unstable τ_xy / p_ext), if the ramp yielded.
    pub yield_bracket: Option<(f64, f64)>,
}

/// The yield bracket (lo, hi] as two dashed vertical lines over the finite range of `v`,
/// the first labelled for the legend.
fn bracket_lines(panel: &mut Panel, (lo, hi): (f64, f64), v: &[f64]) {
    let (min, max) = v
        .iter()
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
    if min > max {
        return; // no finite value
    }
    let label = format!("yield: τ_y/p_ext ∈ ({lo:.4}, {hi:.4}]");
    for (x, l) in [(lo, label.as_str()), (hi, "")] {
        panel.series.push(
            Series::line(l, vec![(x, min), (x, max)])
                .colour(Colour::Black)
                .line_kind(LineKind::Dashed),
        );
    }
}

/// Fig. 6: ε_V, Z_ff and S2 against applied τ_xy/p; loading (up to the largest τ) and
/// unloading drawn as two series, the yield bracket as two dashed vertical lines; the S2 panel
/// carries the random-orientation baseline band.
pub fn fig6(dir: &Path, d: &RampData) -> Result<PathBuf, FigureError> {
    let n = d.tau_over_p.len();
    check_len("6", "eps_v", n, d.eps_v.len())?;
    check_len("6", "z_ff", n, d.z_ff.len())?;
    check_len("6", "s2", n, d.s2.len())?;
    // The turning point: the first largest finite τ.
    let turn = (0..n)
        .filter(|&i| d.tau_over_p[i].is_finite())
        .max_by(|&a, &b| d.tau_over_p[a].total_cmp(&d.tau_over_p[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let x = Axis::linear("τ_xy / p_ext", "");
    let mk = |title: &str, y: Axis, v: &[f64]| {
        let pts: Vec<(f64, f64)> = d.tau_over_p.iter().copied().zip(v.iter().copied()).collect();
        let (up, down) = if pts.is_empty() {
            (vec![], vec![])
        } else {
            (pts[..=turn].to_vec(), pts[turn..].to_vec())
        };
        Panel::new(title, x.clone(), y)
            .with(Series::line_markers("loading", up).colour(Colour::Palette(0)))
            .with(
                Series::line_markers("unloading", down)
                    .colour(Colour::Palette(1))
                    .marker(Marker::Hollow)
                    .line_kind(LineKind::Dashed),
            )
    };
    let mut panels = Vec::new();
    for (title, y, v) in [
        ("volumetric strain", "ε_V", &d.eps_v),
        ("face-face contacts", "Z_ff", &d.z_ff),
        ("nematic order", S2_AXIS, &d.s2),
    ] {
        let mut p = mk(title, Axis::linear(y, ""), v);
        if let Some(b) = d.yield_bracket {
            bracket_lines(&mut p, b, v);
        }
        panels.push(p);
    }
    if let Some((mean, sd)) = d.s2_random {
        panels[2].bands.push(s2_baseline_band(
            &s2_baseline_label(&format!("N = {}", d.n)),
            BandAxis::Y,
            mean,
            sd,
            Colour::Grey,
        ));
    }
    let mut f = Figure::new("6", &format!("Fig. 6 — shear ramp of {} cubes", d.n), panels, 1);
    f.panel_height = 300;
    write_figure(&f, dir)
}

/// One shape of Fig. 7a: a convex polyhedron given by vertices and faces.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeView {
    /// Shape parameter s.
    pub s: f64,
    /// Vertices in the body frame (V_p^(1/3)).
    pub vertices: Vec<[f64; 3]>,
    /// Faces as loops of vertex indices.
    pub faces: Vec<Vec<usize>>,
    /// Per face: 0 = {100} plane (green), 1 = {111} plane (blue), other = grey.
    pub face_class: Vec<usize>,
}

/// Fig. 7a: the octahedral family against s, {100} faces green and {111} faces blue.
pub fn fig7a(dir: &Path, shapes: &[ShapeView]) -> Result<PathBuf, FigureError> {
    let mut thumbs = Vec::new();
    for sh in shapes {
        check_len(
            "7a",
            &format!("face_class of s = {}", sh.s),
            sh.faces.len(),
            sh.face_class.len(),
        )?;
        let faces = faces_from_indices(&sh.vertices, &sh.faces, "7a")?;
        let grain = SceneGrain::polyhedron_by_face(
            faces,
            sh.face_class.iter().map(|&c| c.min(2)).collect(),
        );
        thumbs.push(Thumbnail {
            label: format!("s = {:.2}", sh.s),
            scene: Scene { grains: vec![grain], lattice: None, origin: [0.0; 3] },
        });
    }
    let mut f = Figure::new(
        "7a",
        "Fig. 7a — octahedrally symmetric grains against shape parameter s",
        vec![],
        1,
    );
    f.panel_height = 0;
    f.thumbnails_per_row = shapes.len().clamp(1, 6);
    f.thumbnail_height = 200;
    f.width = 1200;
    f.thumbnails = thumbs;
    f.thumbnail_palette = vec![
        (RGBColor(40, 170, 70), "{100} faces".into()),
        (RGBColor(50, 100, 210), "{111} faces".into()),
    ];
    // The grey class only when some face is neither {100} nor {111}.
    if shapes.iter().any(|sh| sh.face_class.iter().any(|&c| c >= 2)) {
        f.thumbnail_palette.push((RGBColor(160, 160, 160), "other".into()));
    }
    f.thumbnail_legend_title = "face planes:".into();
    if shapes.is_empty() {
        f.panels.push(Panel::new("shapes", Axis::linear("s", ""), Axis::linear("", "")));
        f.panel_height = 200;
    }
    write_figure(&f, dir)
}

/// Fig. 7b: φ_J against s per seed (groups), black mean line.
pub fn fig7b(dir: &Path, d: &ScatterData) -> Result<PathBuf, FigureError> {
    let p = with_mean_line(
        scatter_panel(
            "jamming threshold against shape",
            Axis::linear("s", ""),
            Axis::linear("φ_J", ""),
            d,
        ),
        &d.groups,
    );
    write_figure(&Figure::new("7b", "Fig. 7b — φ_J vs s, octahedral family", vec![p], 1), dir)
}

/// Fig. 8a: PDF of θ_ff per s (curves; x in degrees, y in 1/deg).
pub fn fig8a(dir: &Path, curves: &[Curve]) -> Result<PathBuf, FigureError> {
    let mut p = Panel::new(
        "face-face alignment angle",
        Axis::linear("θ_ff", "deg"),
        Axis::linear("PDF", "1/deg"),
    );
    for (i, c) in curves.iter().enumerate() {
        check_len("8a", &format!("y of `{}`", c.label), c.x.len(), c.y.len())?;
        p.series.push(
            Series::line(&c.label, c.x.iter().copied().zip(c.y.iter().copied()).collect())
                .colour(Colour::Palette(i)),
        );
    }
    p.legend = LegendPos::UpperRight;
    write_figure(&Figure::new("8a", "Fig. 8a — PDF of θ_ff, octahedral family", vec![p], 1), dir)
}

/// Fig. 8b: Z_ff against s per seed, mean line, cluster thumbnails.
pub fn fig8b(dir: &Path, d: &ScatterData, bins: &ClusterBins) -> Result<PathBuf, FigureError> {
    let p = with_mean_line(
        scatter_panel(
            "face-face contacts against shape",
            Axis::linear("s", ""),
            Axis::linear("Z_ff", ""),
            d,
        ),
        &d.groups,
    );
    let f = with_thumbnails(
        Figure::new("8b", "Fig. 8b — Z_ff vs s, octahedral family", vec![p], 1),
        &d.thumbnails,
        bins,
    );
    write_figure(&f, dir)
}

/// Fig. 8c: Z_ff against l_e/l_f per seed with mean line (left), Z_ff against S2 (right).
pub fn fig8c(
    dir: &Path,
    by_edge_ratio: &ScatterData,
    by_s2: &ScatterData,
) -> Result<PathBuf, FigureError> {
    let a = with_mean_line(
        scatter_panel(
            "against edge-to-face length ratio",
            Axis::linear("l_e / l_f", ""),
            Axis::linear("Z_ff", ""),
            by_edge_ratio,
        ),
        &by_edge_ratio.groups,
    );
    let b = scatter_panel(
        "against nematic order",
        Axis::linear(S2_AXIS, ""),
        Axis::linear("Z_ff", ""),
        by_s2,
    );
    // Stacked for the reason given at Fig. 5b.
    write_figure(
        &Figure::new(
            "8c",
            "Fig. 8c — Z_ff vs l_e/l_f and vs S_2, octahedral family",
            vec![a, b],
            1,
        ),
        dir,
    )
}

/// One run of a method comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodRun {
    /// The study the run belongs to: the speed figure draws one panel per study, each
    /// against its own reference runs.
    pub study: String,
    /// Method name (minimizer and settings), one legend entry each.
    pub method: String,
    /// External pressure p_ext in Y (lowest reached).
    pub p_ext: f64,
    pub iterations: u64,
    /// Machine-independent cost: grain evaluations, N × energy-and-gradient evaluations (the
    /// evaluation is most of the work; L-BFGS's own vector algebra is not counted). CPU
    /// seconds live in the `timings` table, which no figure reads, so figures are the same
    /// bytes on every machine.
    pub cost: f64,
    pub converged: bool,
    /// |φ_J − reference|, if the run produced a φ_J.
    pub phi_j_error: Option<f64>,
}

fn by_method(runs: &[MethodRun]) -> BTreeMap<&str, Vec<&MethodRun>> {
    let mut m: BTreeMap<&str, Vec<&MethodRun>> = BTreeMap::new();
    for r in runs {
        m.entry(r.method.as_str()).or_default().push(r);
    }
    m
}

/// Split runs into converged (filled) and not converged (hollow, unlabelled) series.
fn method_series(
    i: usize,
    name: &str,
    runs: &[&MethodRun],
    xy: impl Fn(&MethodRun) -> Option<(f64, f64)>,
) -> Vec<Series> {
    let ok: Vec<(f64, f64)> = runs.iter().filter(|r| r.converged).filter_map(|r| xy(r)).collect();
    let bad: Vec<(f64, f64)> = runs.iter().filter(|r| !r.converged).filter_map(|r| xy(r)).collect();
    let mut v = vec![Series::scatter(name, ok).colour(Colour::Palette(i))];
    if !bad.is_empty() {
        v.push(Series::scatter("", bad).colour(Colour::Palette(i)).marker(Marker::Hollow));
    }
    v
}

/// Speed against accuracy: |φ_J error| against cost (grain evaluations, [`MethodRun::cost`])
/// per method (log–log), one panel per study (errors are against each study's own reference
/// runs); open markers = not converged.
pub fn fig_speed_accuracy(dir: &Path, runs: &[MethodRun]) -> Result<PathBuf, FigureError> {
    let mut studies: BTreeMap<&str, Vec<MethodRun>> = BTreeMap::new();
    for r in runs {
        studies.entry(r.study.as_str()).or_default().push(r.clone());
    }
    if studies.is_empty() {
        studies.insert("", Vec::new());
    }
    let panels = studies
        .into_iter()
        .map(|(study, rs)| {
            let title = if study.is_empty() {
                "φ_J error against cost (open: not converged)".to_string()
            } else {
                format!("{study}: φ_J error against cost (open: not converged)")
            };
            let mut p = Panel::new(
                &title,
                Axis::log("grain evaluations (N × evaluations)", ""),
                Axis::log("|φ_J − φ_J,ref|", ""),
            );
            for (i, (name, rs)) in by_method(&rs).into_iter().enumerate() {
                p.series
                    .extend(method_series(i, name, &rs, |r| r.phi_j_error.map(|e| (r.cost, e))));
            }
            p
        })
        .collect();
    write_figure(
        &Figure::new("_speed_accuracy", "Speed against accuracy of the φ_J estimate", panels, 1),
        dir,
    )
}

/// Sideways offset between neighbouring methods in the converged-fraction panel, in decades
/// of p_ext (0.03 decades = 7 %: visibly apart, far less than the ladder's steps of ≥ 0.3).
const DODGE_DECADES: f64 = 0.03;

/// Where methods fail: iterations against p_ext per method (open = not converged), and the
/// fraction of converged runs against p_ext (methods dodged sideways by [`DODGE_DECADES`]).
pub fn fig_method_failure(dir: &Path, runs: &[MethodRun]) -> Result<PathBuf, FigureError> {
    let mut it = Panel::new(
        "iterations (open: not converged)",
        Axis::log("p_ext", "Y"),
        Axis::log("iterations", ""),
    );
    let mut frac = Panel::new(
        "fraction of runs converged (methods dodged sideways)",
        Axis::log("p_ext", "Y"),
        Axis::linear("converged fraction", "").range(-0.05, 1.05),
    );
    let methods = by_method(runs);
    let m = methods.len();
    for (i, (name, rs)) in methods.into_iter().enumerate() {
        // Methods often share a fraction (all 0 or all 1): each is drawn shifted along log p_ext
        // by DODGE_DECADES × its offset from the middle method, so none hides another.
        let dodge = 10f64.powf(DODGE_DECADES * (i as f64 - (m as f64 - 1.0) / 2.0));
        it.series.extend(method_series(i, name, &rs, |r| Some((r.p_ext, r.iterations as f64))));
        let mut at: BTreeMap<u64, (f64, usize, usize)> = BTreeMap::new();
        for r in &rs {
            if r.p_ext.is_finite() {
                let e = at.entry(r.p_ext.to_bits()).or_insert((r.p_ext, 0, 0));
                e.1 += usize::from(r.converged);
                e.2 += 1;
            }
        }
        let mut pts: Vec<(f64, f64)> =
            at.into_values().map(|(p, ok, n)| (p * dodge, ok as f64 / n as f64)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        frac.series.push(Series::line_markers(name, pts).colour(Colour::Palette(i)));
    }
    // Stacked for the reason given at Fig. 5b.
    write_figure(
        &Figure::new("_method_failure", "Where the minimizers fail", vec![it, frac], 1),
        dir,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::Colour;
    use crate::scene::tests::cube;

    fn read(p: &Path) -> String {
        std::fs::read_to_string(p).unwrap()
    }
    fn circles(s: &str) -> usize {
        s.matches("<circle").count()
    }
    fn hollow_circles(s: &str) -> usize {
        s.split("<circle")
            .skip(1)
            .filter(|c| c[..c.find('>').unwrap_or(c.len())].contains("fill=\"none\""))
            .count()
    }
    fn pt(x: f64, y: f64) -> XyPoint {
        XyPoint::new(x, y)
    }
    fn groups() -> Vec<Group> {
        vec![
            Group {
                label: "N = 100".into(),
                points: vec![
                    XyPoint { x: 0.62, y: 0.07, x_err: Some(0.002), y_err: None, open: false },
                    pt(0.63, 0.06),
                ],
            },
            Group {
                label: "N = 400".into(),
                points: vec![pt(0.625, 0.065), pt(0.628, 0.062), pt(0.63, 0.061)],
            },
        ]
    }
    fn scene(colours: &[usize]) -> Scene {
        let grains =
            colours.iter().enumerate().map(|(i, &c)| cube([1.2 * i as f64, 0.5, 0.5], c)).collect();
        Scene {
            grains,
            lattice: Some([[4.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.2, 0.0, 2.0]]),
            origin: [-0.5, -0.5, -0.5],
        }
    }

    #[test]
    fn fig2a_curves_with_t_in_legend() {
        let dir = tempfile::tempdir().unwrap();
        let r: Vec<f64> = (0..40).map(|i| 0.1 * i as f64).collect();
        let c = vec![
            RdfCurve {
                label: "variable cell".into(),
                g: r.iter()
                    .map(|x| if *x < 1.0 { 0.0 } else { 1.0 + (-(x - 1.0)).exp() })
                    .collect(),
                r_over_rmin: r.clone(),
                t_order: Some(0.0641),
            },
            RdfCurve {
                label: "fixed cell".into(),
                g: vec![1.0; 40],
                r_over_rmin: r,
                t_order: None,
            },
        ];
        let s = read(&fig2a(dir.path(), &c).unwrap());
        assert!(
            s.contains("variable cell (T = 0.064)")
                && s.contains("fixed cell")
                && s.contains("r / R_min")
                && s.contains("g(r)")
        );
    }

    #[test]
    fn fig2b_scatter_with_thumbnails() {
        let dir = tempfile::tempdir().unwrap();
        let bins = ClusterBins::default();
        let d = ScatterData {
            groups: groups(),
            thumbnails: vec![
                Thumbnail {
                    label: "N = 100, seed 1".into(),
                    scene: scene(&[bins.index(1), bins.index(3), bins.index(30)]),
                },
                Thumbnail { label: "N = 400, seed 2".into(), scene: scene(&[0]) },
            ],
            ..Default::default()
        };
        let limit: Vec<crate::fig2b_limit::TPoint> = d
            .groups
            .iter()
            .flat_map(|g| {
                g.points.iter().map(move |p| crate::fig2b_limit::TPoint {
                    n: g.label[4..].parse().unwrap(),
                    t: p.y,
                    t_random: Some(0.5 / g.label[4..].parse::<f64>().unwrap().sqrt()),
                })
            })
            .collect();
        let s = read(&fig2b(dir.path(), &d, &limit, &bins).unwrap());
        // Left: 5 points + 2 legend markers. Right: the same 5 + 2, the baseline's 2 + 1, T_∞'s
        // 1 + 1, the paper's 2 + 1.
        assert_eq!(circles(&s), 5 + 2 + (5 + 2) + (2 + 1) + (1 + 1) + (2 + 1));
        for t in [
            "Fig. 2b",
            "φ_J",
            "N = 100",
            "N = 400",
            "N = 100, seed 1",
            "face-face cluster size",
            "3–4",
            "≥ 20",
            "N^(-1/2)",
            "T_∞ = ",
            "random baseline",
            "paper: 0.064",
        ] {
            assert!(s.contains(t), "{t}");
        }
        // 4 cubes x 3 visible faces, each a filled polygon.
        assert_eq!(s.matches("<polygon").count(), 12);
    }

    #[test]
    fn fig3a_references_and_fig3b_log_axis() {
        let dir = tempfile::tempdir().unwrap();
        let d = ScatterData {
            groups: groups(),
            references: vec![RefPoint { label: "MRJ (Jiao, Torquato)".into(), x: 0.1, y: 2.21 }],
            ..Default::default()
        };
        let s = read(&fig3a(dir.path(), &d).unwrap());
        assert!(s.contains("MRJ (Jiao, Torquato)") && s.contains("Z_ff"));
        assert_eq!(circles(&s), 5 + 1 + 2);
        let d = ScatterData {
            groups: vec![
                Group { label: "variable".into(), points: vec![pt(0.0, 0.06), pt(1e-9, 0.06)] },
                Group { label: "fixed".into(), points: vec![pt(1e-5, 0.08), pt(3e-5, 0.09)] },
            ],
            ..Default::default()
        };
        let s = read(&fig3b(dir.path(), &d).unwrap());
        assert!(s.contains("τ_max [Y]"));
        assert!(
            s.contains("1 point non-finite or ≤ 0 on a log axis"),
            "τ_max = 0 is dropped and said"
        );
        assert_eq!(circles(&s), 3 + 2);
    }

    fn history(label: &str, yield_index: Option<usize>) -> ShearSeries {
        let t: Vec<f64> = (0..60).map(|i| i as f64 / 10.0).collect();
        ShearSeries {
            label: label.into(),
            dtau_over_p: t.iter().map(|t| 5e-4 * t.sin()).collect(),
            eps_xy: t.iter().map(|t| 1e-5 * t.sin()).collect(),
            eps_v: t.iter().map(|t| -1e-6 * t.cos()).collect(),
            t,
            yield_index,
            yield_bracket: yield_index.map(|_| (4.5e-4, 5.9e-4)),
        }
    }

    #[test]
    fn fig4_shear_histories() {
        let dir = tempfile::tempdir().unwrap();
        let hs = vec![history("variable cell", None), history("fixed cell", Some(12))];
        let s = read(&fig4a(dir.path(), &hs).unwrap());
        for t in [
            "pseudo-time t",
            "Δτ_xy / p_ext",
            "ε_xy",
            "ε_V",
            "variable cell",
            "yield, Δτ_xy/p ∈ (4.5e-4, 5.9e-4] (fixed cell)",
        ] {
            assert!(s.contains(t), "{t}");
        }
        let s = read(&fig4b(dir.path(), &hs).unwrap());
        assert!(
            s.contains("Lissajous") && s.contains("yield, Δτ_xy/p ∈ (4.5e-4, 5.9e-4] (fixed cell)")
        );
        assert_eq!(circles(&s), 1, "the yield marker");
        let mut bad = history("x", None);
        bad.eps_v.pop();
        assert!(matches!(fig4a(dir.path(), &[bad]), Err(FigureError::LengthMismatch { .. })));
    }

    /// Fig. 5a in the paper's convention: the baseline band of each N in its group's colour
    /// spans mean ± 2 sd, and an unreliable φ_J is an open marker with a legend note.
    #[test]
    fn fig5a_baseline_bands_and_open_phi_j() {
        let dir = tempfile::tempdir().unwrap();
        let open = XyPoint { open: true, ..pt(0.70, 0.6) };
        let d = ScatterData {
            groups: vec![
                Group { label: "N = 50".into(), points: vec![pt(0.72, 0.5), open] },
                Group { label: "N = 100".into(), points: vec![pt(0.74, 0.45), pt(0.75, 0.5)] },
            ],
            bands: vec![
                s2_baseline_band(
                    &s2_baseline_label("at each N"),
                    BandAxis::Y,
                    0.3,
                    Some(0.05),
                    Colour::Palette(0),
                ),
                s2_baseline_band("", BandAxis::Y, 0.2, Some(0.025), Colour::Palette(1)),
            ],
            open_note: Some("open: φ_J unreliable".into()),
            ..Default::default()
        };
        let s = read(&fig5a(dir.path(), &d, &ClusterBins::default()).unwrap());
        assert!(
            s.contains(S2_AXIS)
                && s.contains("S_2 of random orientations, at each N (mean ± 2 sd)")
                && s.contains("open: φ_J unreliable")
        );
        // Points 4 (one hollow) + legend markers for 2 groups and the note.
        assert_eq!(circles(&s), 4 + 3);
        assert_eq!(hollow_circles(&s), 2, "the open point and the note's marker");
        // Two strips, the first in palette colour 0 (#0072B2), 0.3 ± 0.1 in data units.
        let strips: Vec<&str> = s
            .split("<rect")
            .skip(1)
            .filter(|r| r.contains("opacity=\"0.16\"") && !r.contains("width=\"20\""))
            .collect();
        assert_eq!(strips.len(), 2, "two strips; the legend's one swatch aside");
        assert!(strips[0].contains("#0072B2") && strips[1].contains("#D55E00"));
        let d_no_note = ScatterData { open_note: None, ..d };
        assert_eq!(
            circles(&read(&fig5a(dir.path(), &d_no_note, &ClusterBins::default()).unwrap())),
            4 + 2
        );
    }

    #[test]
    fn fig5_cubes() {
        let dir = tempfile::tempdir().unwrap();
        let d = ScatterData {
            groups: vec![Group {
                label: "N = 1600".into(),
                points: vec![pt(0.78, 0.2), pt(0.8, 0.05), pt(0.79, 0.22)],
            }],
            hlines: vec![("random orientations".into(), 0.03)],
            thumbnails: vec![Thumbnail { label: "seed 3".into(), scene: scene(&[1, 2]) }],
            ..Default::default()
        };
        let s = read(&fig5a(dir.path(), &d, &ClusterBins::default()).unwrap());
        assert!(s.contains("S_2") && s.contains("random orientations") && s.contains("seed 3"));
        assert_eq!(circles(&s), 3 + 1);
        let d = ScatterData {
            groups: vec![Group {
                label: "N = 1600".into(),
                points: vec![pt(0.2, 2.0), pt(0.05, 1.0), pt(0.22, 2.1)],
            }],
            ..Default::default()
        };
        // Window: max(0.05 + 0.5 (0.22 - 0.05), 2nd smallest 0.2) = 0.2: two points.
        let s = read(&fig5b(dir.path(), &d, &SmallS2Window::default()).unwrap());
        assert!(s.contains("detail: small S_2 (S_2 ≤ 0.2)"), "{s}");
        assert_eq!(circles(&s), (3 + 1) + (2 + 1));
    }

    /// The quick profile's cubes (N = 50 and 100) have S2 between 0.72 and 0.85, so a detail
    /// panel fixed at S2 ≤ 0.1 would be empty: the data-relative window shows the smaller half.
    #[test]
    fn fig5b_detail_panel_follows_the_data() {
        let dir = tempfile::tempdir().unwrap();
        let d = ScatterData {
            groups: vec![
                Group { label: "N = 50".into(), points: vec![pt(0.835, 1.44), pt(0.849, 1.76)] },
                Group { label: "N = 100".into(), points: vec![pt(0.719, 1.44), pt(0.793, 1.68)] },
            ],
            ..Default::default()
        };
        let w = SmallS2Window::default();
        assert_eq!(w.cut(&[0.835, 0.849, 0.719, 0.793]), Some(0.793));
        let s = read(&fig5b(dir.path(), &d, &w).unwrap());
        assert!(!s.contains("no data"), "the detail panel has data");
        // Full panel: 4 points + 2 legend markers; detail: 2 points + 2 legend markers (the
        // N = 50 group is present but empty there, its legend entry stays for the colours).
        assert_eq!(circles(&s), (4 + 2) + (2 + 2));
        // With a cap below every value, the panel says so inside its frame.
        let capped = SmallS2Window { cap: Some(0.1), ..w };
        let s = read(&fig5b(dir.path(), &d, &capped).unwrap());
        assert!(s.contains("no data at this scale (no S_2 ≤ 0.1)"));
        assert_eq!(circles(&s), 4 + 2);
        // No data at all: both panels say so, neither is blank.
        let s = read(&fig5b(dir.path(), &ScatterData::default(), &w).unwrap());
        assert!(
            s.contains("no data at this scale")
                && s.contains("no data (Z_ff vs S_2 = 2 λ_max(Q) − 1)")
        );
        assert_eq!(w.cut(&[f64::NAN]), None);
        assert_eq!(w.cut(&[0.3]), Some(0.3));
    }

    #[test]
    fn fig6_ramp_up_and_down() {
        let dir = tempfile::tempdir().unwrap();
        let tau: Vec<f64> = (0..=10).chain((0..10).rev()).map(|i| 0.0035 * i as f64).collect();
        let n = tau.len();
        let mut d = RampData {
            n: 1600,
            eps_v: vec![1e-4; n],
            z_ff: (0..n).map(|i| 2.0 + 0.01 * i as f64).collect(),
            s2: vec![0.2; n],
            tau_over_p: tau,
            s2_random: Some((0.121, Some(0.01))),
            yield_bracket: None,
        };
        let s = read(&fig6(dir.path(), &d).unwrap());
        assert!(
            s.contains("loading")
                && s.contains("unloading")
                && s.contains("τ_xy / p_ext")
                && s.contains("1600 cubes")
        );
        assert!(
            s.contains("S_2 = 2 λ_max(Q) − 1")
                && s.contains("S_2 of random orientations, N = 1600 (mean ± 2 sd)")
        );
        assert!(!s.contains("yield"));
        // 11 loading + 10 unloading points (the turning point is in both) per panel, plus 2
        // legend markers per panel.
        assert_eq!(circles(&s), 3 * (11 + 11 + 2));
        // A ramp that yielded: the bracket is drawn and named on every panel.
        d.yield_bracket = Some((0.0315, 0.035));
        let s = read(&fig6(dir.path(), &d).unwrap());
        assert_eq!(s.matches("yield: τ_y/p_ext ∈ (0.0315, 0.0350]").count(), 3, "{s}");
        assert_eq!(circles(&s), 3 * (11 + 11 + 2));
    }

    #[test]
    fn fig7a_shapes() {
        let dir = tempfile::tempdir().unwrap();
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        for f in &crate::scene::unit_cube_faces([0.0; 3]) {
            faces.push((vertices.len()..vertices.len() + f.len()).collect());
            vertices.extend(f.iter().copied());
        }
        let shapes = vec![
            ShapeView {
                s: 1.0,
                vertices: vertices.clone(),
                faces: faces.clone(),
                face_class: vec![0; 6],
            },
            ShapeView {
                s: 0.5,
                vertices: vertices.clone(),
                faces: faces.clone(),
                face_class: vec![0, 1, 0, 1, 0, 1],
            },
        ];
        let s = read(&fig7a(dir.path(), &shapes).unwrap());
        assert!(
            s.contains("s = 1.00")
                && s.contains("s = 0.50")
                && s.contains("{100} faces")
                && s.contains("{111} faces")
        );
        assert_eq!(s.matches("<polygon").count(), 6);
        let bad =
            vec![ShapeView { s: 0.0, vertices, faces: vec![vec![0, 1, 99]], face_class: vec![0] }];
        assert!(matches!(fig7a(dir.path(), &bad), Err(FigureError::BadPolygon { .. })));
        let s = read(&fig7a(dir.path(), &[]).unwrap());
        assert!(s.contains("no data"));
    }

    #[test]
    fn fig7b_8b_8c_mean_lines() {
        let dir = tempfile::tempdir().unwrap();
        let seeds = vec![
            Group {
                label: "seed 1".into(),
                points: vec![pt(0.0, 0.60), pt(0.5, 0.66), pt(1.0, 0.7)],
            },
            Group {
                label: "seed 2".into(),
                points: vec![pt(0.0, 0.62), pt(0.5, 0.68), pt(1.0, f64::NAN)],
            },
        ];
        assert_eq!(mean_by_x(&seeds), vec![(0.0, 0.61), (0.5, 0.67), (1.0, 0.7)]);
        let d = ScatterData { groups: seeds, ..Default::default() };
        let s = read(&fig7b(dir.path(), &d).unwrap());
        assert!(
            s.contains("mean over realizations")
                && s.contains("seed 2")
                && s.contains("1 point non-finite")
        );
        assert_eq!(circles(&s), 5 + 2);
        let s = read(&fig8b(dir.path(), &d, &ClusterBins::default()).unwrap());
        assert!(s.contains("Z_ff"));
        let s = read(&fig8c(dir.path(), &d, &d).unwrap());
        assert!(s.contains("l_e / l_f") && s.contains("S_2"));
        assert_eq!(circles(&s), 2 * (5 + 2));
    }

    #[test]
    fn fig8a_pdfs() {
        let dir = tempfile::tempdir().unwrap();
        let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.2).collect();
        let curves = vec![Curve {
            label: "s = 0.25".into(),
            y: x.iter().map(|t| (-t).exp()).collect(),
            x: x.clone(),
        }];
        let s = read(&fig8a(dir.path(), &curves).unwrap());
        assert!(s.contains("θ_ff [deg]") && s.contains("PDF [1/deg]") && s.contains("s = 0.25"));
        let bad = vec![Curve { label: "b".into(), x, y: vec![] }];
        assert!(fig8a(dir.path(), &bad).is_err());
    }

    #[test]
    fn method_charts() {
        let dir = tempfile::tempdir().unwrap();
        let run = |m: &str, p: f64, it: u64, ok: bool, e: Option<f64>| MethodRun {
            study: "speed".into(),
            method: m.into(),
            p_ext: p,
            iterations: it,
            cost: it as f64 * 120.0,
            converged: ok,
            phi_j_error: e,
        };
        let runs = vec![
            run("lbfgs", 1e-4, 500, true, Some(1e-4)),
            run("lbfgs", 1e-6, 900, true, Some(2e-5)),
            run("fire", 1e-4, 3000, true, Some(3e-4)),
            run("fire", 1e-6, 10000, false, None),
            run("cg", 1e-6, 8000, false, Some(1e-2)),
        ];
        let s = read(&fig_speed_accuracy(dir.path(), &runs).unwrap());
        assert!(dir.path().join("fig_speed_accuracy.svg").exists());
        assert!(
            s.contains("grain evaluations (N × evaluations)")
                && s.contains("lbfgs")
                && s.contains("fire")
                && s.contains("cg")
        );
        // Points with an error: 4 (3 filled in 3 labelled series + 1 hollow); legend: 3.
        assert_eq!(circles(&s), 4 + 3);
        // A second study gets a panel of its own, titled by the study.
        let mut two = runs.clone();
        two.push(MethodRun {
            study: "protocols".into(),
            ..run("lbfgs", 1e-6, 700, true, Some(3e-5))
        });
        let s = read(&fig_speed_accuracy(dir.path(), &two).unwrap());
        assert!(s.contains("protocols: φ_J error") && s.contains("speed: φ_J error"));
        assert_eq!(circles(&s), 4 + 3 + 1 + 1);
        let s = read(&fig_method_failure(dir.path(), &runs).unwrap());
        assert!(s.contains("p_ext [Y]") && s.contains("converged fraction"));
        // Left: 5 points + 3 legend; right: 5 (method, p_ext) fractions + 3 legend.
        assert_eq!(circles(&s), 5 + 3 + 5 + 3);
    }

    #[test]
    fn empty_inputs_say_no_data() {
        let dir = tempfile::tempdir().unwrap();
        let empty = ScatterData::default();
        for p in [
            fig2b(dir.path(), &empty, &[], &ClusterBins::default()).unwrap(),
            fig3a(dir.path(), &empty).unwrap(),
            fig3b(dir.path(), &empty).unwrap(),
            fig5a(dir.path(), &empty, &ClusterBins::default()).unwrap(),
            fig7b(dir.path(), &empty).unwrap(),
            fig2a(dir.path(), &[]).unwrap(),
            fig4a(dir.path(), &[]).unwrap(),
            fig4b(dir.path(), &[]).unwrap(),
            fig8a(dir.path(), &[]).unwrap(),
            fig_speed_accuracy(dir.path(), &[]).unwrap(),
            fig_method_failure(dir.path(), &[]).unwrap(),
            fig6(
                dir.path(),
                &RampData {
                    n: 0,
                    tau_over_p: vec![f64::NAN],
                    eps_v: vec![f64::NAN],
                    z_ff: vec![1.0],
                    s2: vec![1.0],
                    s2_random: None,
                    yield_bracket: Some((0.01, 0.02)),
                },
            )
            .unwrap(),
        ] {
            assert!(read(&p).contains("no data"), "{}", p.display());
        }
        let nan = ScatterData {
            groups: vec![Group { label: "nan".into(), points: vec![pt(f64::NAN, f64::NAN)] }],
            ..Default::default()
        };
        assert!(read(&fig3a(dir.path(), &nan).unwrap()).contains("no data"));
    }

    #[test]
    fn cluster_bins() {
        let b = ClusterBins::default();
        assert_eq!(
            [1, 2, 3, 4, 5, 9, 10, 19, 20, 1600].map(|s| b.index(s)),
            [0, 1, 2, 2, 3, 3, 4, 4, 5, 5]
        );
        let labels: Vec<String> = b.palette().into_iter().map(|(_, l)| l).collect();
        assert_eq!(labels, ["1", "2", "3–4", "5–9", "10–19", "≥ 20"]);
    }
}
