//! Chart primitives on plotters' SVG backend: series (lines, markers, error bars) with a legend,
//! axes with units and optional log scale, several panels and a strip of 3-D thumbnails in one
//! SVG. Text is SVG `<text>` (no fonts are read).
//!
//! Robustness: non-finite points (and non-positive ones on a log axis) are dropped and counted
//! in the axis label; a panel without any drawable point says "no data"; a single point or a
//! zero span gets a padded range. Nothing here panics on user data.
//!
//! Marker accounting (the tests rely on it): every drawn point of a series with markers is one
//! SVG `<circle>`, and every labelled series with markers adds one `<circle>` in the legend.

use std::path::{Path, PathBuf};

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::band::{self, Band};
use crate::error::FigureError;
use crate::scene::{draw_scene, Scene, View};
use crate::text::{layout_captions, text_width, wrap, CaptionLayout, CaptionStyle, SVG_FONT_SCALE};

/// The SVG drawing area type used throughout.
pub type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Colour-blind-safe categorical palette (Okabe and Ito), then greys.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(170, 150, 0),
    RGBColor(110, 110, 110),
];

/// Font family of all text.
const FONT: &str = "sans-serif";

/// Colour of a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Colour {
    /// Entry `i % 8` of [`PALETTE`].
    Palette(usize),
    /// Black (averages, references).
    Black,
    /// Mid grey (reference lines).
    Grey,
}

impl Colour {
    pub(crate) fn rgb(self) -> RGBColor {
        match self {
            Colour::Palette(i) => PALETTE[i % PALETTE.len()],
            Colour::Black => BLACK,
            Colour::Grey => RGBColor(128, 128, 128),
        }
    }
}

/// How a series' points are joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    None,
    Solid,
    Dashed,
}

/// How a series' points are marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    None,
    /// Filled circle.
    Filled,
    /// Open circle (e.g. a run that did not converge).
    Hollow,
}

/// One data series: points in data units, optional symmetric error bars.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry; `None` = not in the legend.
    pub label: Option<String>,
    /// (x, y) in the axes' data units.
    pub points: Vec<(f64, f64)>,
    /// Half-widths of horizontal error bars, one per point (same units as x).
    pub x_err: Option<Vec<f64>>,
    /// Half-widths of vertical error bars, one per point (same units as y).
    pub y_err: Option<Vec<f64>>,
    pub line: LineKind,
    pub marker: Marker,
    pub colour: Colour,
}

impl Series {
    fn new(label: &str, points: Vec<(f64, f64)>, line: LineKind, marker: Marker) -> Self {
        Series {
            label: if label.is_empty() { None } else { Some(label.to_string()) },
            points,
            x_err: None,
            y_err: None,
            line,
            marker,
            colour: Colour::Palette(0),
        }
    }
    /// A solid line without markers (empty label = no legend entry).
    pub fn line(label: &str, points: Vec<(f64, f64)>) -> Self {
        Series::new(label, points, LineKind::Solid, Marker::None)
    }
    /// Filled markers without a line.
    pub fn scatter(label: &str, points: Vec<(f64, f64)>) -> Self {
        Series::new(label, points, LineKind::None, Marker::Filled)
    }
    /// A solid line with filled markers.
    pub fn line_markers(label: &str, points: Vec<(f64, f64)>) -> Self {
        Series::new(label, points, LineKind::Solid, Marker::Filled)
    }
    /// Set the colour.
    pub fn colour(mut self, c: Colour) -> Self {
        self.colour = c;
        self
    }
    /// Set the marker.
    pub fn marker(mut self, m: Marker) -> Self {
        self.marker = m;
        self
    }
    /// Set the line kind.
    pub fn line_kind(mut self, l: LineKind) -> Self {
        self.line = l;
        self
    }
    /// Vertical error bars (half-widths).
    pub fn y_err(mut self, e: Vec<f64>) -> Self {
        self.y_err = Some(e);
        self
    }
    /// Horizontal error bars (half-widths).
    pub fn x_err(mut self, e: Vec<f64>) -> Self {
        self.x_err = Some(e);
        self
    }
}

/// Linear or base-10 logarithmic axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
}

/// An axis: its quantity, unit and scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The quantity, e.g. "φ_J".
    pub label: String,
    /// Unit in the project's system ("Y", "s", "deg"); "" or "1" = dimensionless, not shown.
    pub unit: String,
    pub scale: Scale,
    /// Fixed range in data units; `None` = fit the data (padded 5 %).
    pub range: Option<(f64, f64)>,
}

impl Axis {
    /// A linear axis.
    pub fn linear(label: &str, unit: &str) -> Self {
        Axis { label: label.into(), unit: unit.into(), scale: Scale::Linear, range: None }
    }
    /// A log10 axis.
    pub fn log(label: &str, unit: &str) -> Self {
        Axis { label: label.into(), unit: unit.into(), scale: Scale::Log, range: None }
    }
    /// Fix the range (data units).
    pub fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
    /// "label [unit]" as drawn.
    pub fn description(&self) -> String {
        if self.unit.is_empty() || self.unit == "1" {
            self.label.clone()
        } else {
            format!("{} [{}]", self.label, self.unit)
        }
    }
    pub(crate) fn to_plot(&self, v: f64) -> Option<f64> {
        match self.scale {
            Scale::Linear if v.is_finite() => Some(v),
            Scale::Log if v.is_finite() && v > 0.0 => Some(v.log10()),
            _ => None,
        }
    }
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPos {
    /// The corner with the fewest data points.
    Auto,
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

/// A text label at a data position.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    pub x: f64,
    pub y: f64,
    pub text: String,
}

/// One chart: axes, series, reference lines, annotations.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    /// Horizontal reference lines: (label, y in data units), drawn grey dashed, in the legend.
    pub hlines: Vec<(String, f64)>,
    /// Reference bands (baselines, literature values with their errors), behind the data.
    pub bands: Vec<Band>,
    pub annotations: Vec<Annotation>,
    pub legend: LegendPos,
    /// What the panel says when it has no drawable point; `None` = "no data (y vs x)".
    pub empty_message: Option<String>,
}

impl Panel {
    /// An empty panel.
    pub fn new(title: &str, x: Axis, y: Axis) -> Self {
        Panel {
            title: title.into(),
            x,
            y,
            series: Vec::new(),
            hlines: Vec::new(),
            bands: Vec::new(),
            annotations: Vec::new(),
            legend: LegendPos::Auto,
            empty_message: None,
        }
    }
    /// Add a series.
    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }
}

/// A labelled 3-D thumbnail below the panels.
#[derive(Debug, Clone, PartialEq)]
pub struct Thumbnail {
    pub label: String,
    pub scene: Scene,
}

/// A whole figure: a title, panels on a grid, optional thumbnails with their colour legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem after "fig": `fig<id>.svg`.
    pub id: String,
    pub title: String,
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub cols: usize,
    pub thumbnails: Vec<Thumbnail>,
    /// Colours the thumbnails' colour indices map to, and their legend labels.
    pub thumbnail_palette: Vec<(RGBColor, String)>,
    /// Title of the thumbnails' colour legend.
    pub thumbnail_legend_title: String,
    /// Width of the SVG in pixels.
    pub width: u32,
    /// Height of one panel row in pixels.
    pub panel_height: u32,
    /// Height of one thumbnail row in pixels.
    pub thumbnail_height: u32,
    /// Thumbnails per row.
    pub thumbnails_per_row: usize,
    pub view: View,
}

impl Figure {
    /// A figure with default sizes (900 px wide per column up to 1400, 420 px per panel row).
    pub fn new(id: &str, title: &str, panels: Vec<Panel>, cols: usize) -> Self {
        let cols = cols.max(1);
        Figure {
            id: id.into(),
            title: title.into(),
            panels,
            cols,
            thumbnails: Vec::new(),
            thumbnail_palette: Vec::new(),
            thumbnail_legend_title: String::new(),
            width: (700 * cols as u32).clamp(800, 1400),
            panel_height: 420,
            thumbnail_height: 260,
            thumbnails_per_row: 4,
            view: View::default(),
        }
    }
}

/// plotters font sizes of the figure title and of a panel title (SVG px × [`SVG_FONT_SCALE`]).
const FIGURE_TITLE_SIZE: u32 = 20;
const PANEL_TITLE_SIZE: u32 = 17;

/// A title wrapped at word boundaries to `width` px at plotters size `size`, with the distance
/// between its baselines (1.25 em, whole px): a long title takes more lines, never more width.
#[derive(Debug, Clone, PartialEq)]
pub struct TitleLines {
    pub lines: Vec<String>,
    pub line_px: u32,
    size: u32,
}

impl TitleLines {
    pub fn new(title: &str, width: f64, size: u32) -> Self {
        let font_px = f64::from(size) / SVG_FONT_SCALE;
        TitleLines {
            lines: wrap(title, width.max(1.0), font_px),
            line_px: (1.25 * font_px).ceil() as u32,
            size,
        }
    }
    /// Height of the lines, px.
    pub fn height(&self) -> u32 {
        self.lines.len() as u32 * self.line_px
    }
    /// Draw the lines centred on x = `cx`, the first one's top at `top`.
    fn draw(
        &self,
        area: &Area,
        cx: i32,
        top: i32,
        derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
    ) -> Result<(), FigureError> {
        for (k, line) in self.lines.iter().enumerate() {
            let y = top + (k as u32 * self.line_px) as i32;
            area.draw(&Text::new(
                line.clone(),
                (cx, y),
                text_style(self.size, Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(|e| derr(&e))?;
        }
        Ok(())
    }
}

/// Render a figure to an SVG string.
pub fn render_svg(fig: &Figure) -> Result<String, FigureError> {
    let derr = |e: &dyn std::fmt::Display| FigureError::Draw {
        figure: fig.id.clone(),
        message: e.to_string(),
    };
    let cols = fig.cols.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1) as u32;
    let title = TitleLines::new(&fig.title, fig.width as f64 - 40.0, FIGURE_TITLE_SIZE);
    // One line in a 40 px band as before; each further line adds its height.
    let title_h = 40 + title.height().saturating_sub(title.line_px);
    let strip = ThumbnailLayout::new(fig);
    let thumbs_h = strip.height();
    let height = title_h + rows * fig.panel_height + thumbs_h;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (fig.width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| derr(&e))?;
        let (title_area, rest) = root.split_vertically(title_h);
        title.draw(
            &title_area,
            fig.width as i32 / 2,
            ((title_h - title.height()) / 2) as i32,
            &derr,
        )?;
        let (panels_area, thumbs_area) = rest.split_vertically(rows * fig.panel_height);
        let areas = panels_area.split_evenly((rows as usize, cols));
        for (panel, area) in fig.panels.iter().zip(areas.iter()) {
            draw_panel(area, panel, &fig.id)?;
        }
        if !fig.thumbnails.is_empty() {
            draw_thumbnails(&thumbs_area, fig, &strip)?;
        }
        root.present().map_err(|e| derr(&e))?;
    }
    Ok(out)
}

/// Render `fig` and write it to `<dir>/fig<id>.svg` (temp file + rename); returns the path.
pub fn write_figure(fig: &Figure, dir: &Path) -> Result<PathBuf, FigureError> {
    let svg = render_svg(fig)?;
    let path = dir.join(format!("fig{}.svg", fig.id));
    let io = |source| FigureError::Io { path: path.clone(), source };
    std::fs::create_dir_all(dir).map_err(io)?;
    let tmp = dir.join(format!(".fig{}.svg.tmp{}", fig.id, std::process::id()));
    std::fs::write(&tmp, svg).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)?;
    Ok(path)
}

fn text_style(size: u32, pos: Pos) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK).pos(pos)
}

/// A drawable point: (x, y, x error interval, y error interval) in plot coordinates.
type PlotPoint = (f64, f64, Option<(f64, f64)>, Option<(f64, f64)>);

/// A series reduced to drawable points in plot coordinates (log10 applied).
struct Prepared {
    pts: Vec<PlotPoint>,
}

/// Error interval [v - e, v + e] in plot coordinates; on a log axis the lower end is clipped
/// to a tenth of v when v - e <= 0.
fn err_interval(axis: &Axis, v: f64, e: Option<f64>) -> Option<(f64, f64)> {
    let e = e.filter(|e| e.is_finite() && *e > 0.0)?;
    let lo = axis.to_plot(v - e).or_else(|| axis.to_plot(v / 10.0))?;
    let hi = axis.to_plot(v + e)?;
    Some((lo, hi))
}

fn prepare(panel: &Panel) -> (Vec<Prepared>, usize) {
    let mut dropped = 0;
    let prepared = panel
        .series
        .iter()
        .map(|s| {
            let mut pts = Vec::with_capacity(s.points.len());
            for (i, &(x, y)) in s.points.iter().enumerate() {
                match (panel.x.to_plot(x), panel.y.to_plot(y)) {
                    (Some(px), Some(py)) => {
                        let xe = err_interval(
                            &panel.x,
                            x,
                            s.x_err.as_ref().and_then(|v| v.get(i).copied()),
                        );
                        let ye = err_interval(
                            &panel.y,
                            y,
                            s.y_err.as_ref().and_then(|v| v.get(i).copied()),
                        );
                        pts.push((px, py, xe, ye));
                    }
                    _ => dropped += 1,
                }
            }
            Prepared { pts }
        })
        .collect();
    (prepared, dropped)
}

/// Padded plot-coordinate range of `vals`, or the axis' fixed range if valid.
fn axis_range(axis: &Axis, vals: &[f64]) -> (f64, f64) {
    if let Some((lo, hi)) = axis.range {
        if let (Some(a), Some(b)) = (axis.to_plot(lo), axis.to_plot(hi)) {
            if a < b {
                return (a, b);
            }
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in vals.iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    // A zero span (one point, or constant data) gets a window proportional to the value; 10^-12
    // relative is far below any plotted precision.
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = match axis.scale {
            Scale::Log => 0.5,
            Scale::Linear if lo != 0.0 => 0.1 * lo.abs(),
            Scale::Linear => 1.0,
        };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A linear plot-coordinate axis whose tick positions we choose ourselves (plotters' own
/// choice gives half-decades on log axes and too few decimals).
#[derive(Debug, Clone)]
struct TickAxis {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for TickAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        // Far outside points are clamped so the i32 conversion stays defined.
        px.clamp(-1e6, 1e6).round() as i32
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Tick positions (bold, light) in plot coordinates and the bold step of a linear axis.
/// Linear: steps of 1, 2 or 5 × 10^k, about six ticks, light ticks at half steps. Log: the
/// powers of ten in range (thinned to at most 8), light ticks at 2..9 × 10^k; when fewer than
/// three powers of ten fall in range (two labels would leave the axis unreadable),
/// 1, 2, 5 × 10^k instead, light ticks at the other integers; when even those give fewer
/// than three labels, linear 1-2-5 steps of the values.
pub fn ticks(r: (f64, f64), scale: Scale) -> (Vec<f64>, Vec<f64>, f64) {
    let (lo, hi) = r;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return (vec![], vec![], 1.0);
    }
    let nice = |lo: f64, hi: f64| {
        let raw = (hi - lo) / 5.0;
        let mag = 10f64.powf(raw.log10().floor());
        let f = raw / mag;
        let step = mag
            * if f < 1.5 {
                1.0
            } else if f < 3.0 {
                2.0
            } else if f < 7.0 {
                5.0
            } else {
                10.0
            };
        let at = |k: f64| if (k * step).abs() < 1e-9 * step { 0.0 } else { k * step };
        let bold: Vec<f64> = ((lo / step).ceil() as i64..=(hi / step).floor() as i64)
            .map(|k| at(k as f64))
            .collect();
        let half = step / 2.0;
        let light: Vec<f64> = ((lo / half).ceil() as i64..=(hi / half).floor() as i64)
            .filter(|k| k % 2 != 0)
            .map(|k| k as f64 * half)
            .collect();
        (bold, light, step)
    };
    match scale {
        Scale::Linear => nice(lo, hi),
        Scale::Log => {
            let (k0, k1) = (lo.ceil() as i64, hi.floor() as i64);
            let inside = |v: &f64| *v >= lo && *v <= hi;
            if k1 - k0 >= 2 {
                let every = ((k1 - k0 + 1) as usize).div_ceil(8).max(1) as i64;
                let bold = (k0..=k1).filter(|k| (k - k0) % every == 0).map(|k| k as f64).collect();
                let light = (lo.floor() as i64..=k1)
                    .flat_map(|k| (2..10).map(move |m| k as f64 + (m as f64).log10()))
                    .filter(inside)
                    .collect();
                (bold, light, 1.0)
            } else {
                let bold: Vec<f64> = (lo.floor() as i64..=hi.ceil() as i64)
                    .flat_map(|k| [1.0f64, 2.0, 5.0].map(|m| k as f64 + m.log10()))
                    .filter(inside)
                    .collect();
                let light: Vec<f64> = (lo.floor() as i64..=hi.ceil() as i64)
                    .flat_map(|k| [3.0f64, 4.0, 6.0, 7.0, 8.0, 9.0].map(|m| k as f64 + m.log10()))
                    .filter(inside)
                    .collect();
                if bold.len() >= 3 {
                    (bold, light, 1.0)
                } else {
                    // Fewer than three of 1, 2, 5 × 10^k in range (e.g. N = 100 … 400, where
                    // 400 would go unlabelled): linear ticks of the values, mapped back.
                    let (b, l, _) = nice(10f64.powf(lo), 10f64.powf(hi));
                    let f =
                        |v: Vec<f64>| v.into_iter().filter(|x| *x > 0.0).map(f64::log10).collect();
                    (f(b), f(l), 1.0)
                }
            }
        }
    }
}

/// Tick label of plot coordinate `v`: 10^v on a log axis (compact); on a linear axis with
/// as many decimals as the tick step `step` needs, scientific when the axis magnitude `mag`
/// (largest |end|) is ≥ 1e5 or < 1e-3.
pub fn tick_label(v: f64, scale: Scale, step: f64, mag: f64) -> String {
    match scale {
        Scale::Log => fmt_num(10f64.powf(v)),
        Scale::Linear => {
            if !v.is_finite() || !step.is_finite() || step <= 0.0 {
                return fmt_num(v);
            }
            if v.abs() < 1e-6 * step {
                return "0".into();
            }
            let sd = step.log10().floor() as i32;
            if !(1e-3..1e5).contains(&mag) {
                let e = v.abs().log10().floor() as i32;
                let dec = (e - sd).max(0) as usize;
                format!("{:.dec$}e{e}", v / 10f64.powi(e))
            } else {
                let dec = (-sd).max(0) as usize;
                format!("{v:.dec$}")
            }
        }
    }
}

/// Compact number: up to 4 significant digits, scientific outside [1e-3, 1e5).
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    // Values within rounding noise of zero (a tick at 0 computed as 1e-17) print as 0.
    if a < 1e-300 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        format!("{m}e{e}")
    }
}

/// Number of points in each corner band (order: upper right, upper left, lower right, lower
/// left); `band` = (width, height) of the legend box as fractions of the plot.
fn corner_counts(
    prepared: &[&Prepared],
    xr: (f64, f64),
    yr: (f64, f64),
    band: (f64, f64),
) -> [usize; 4] {
    let mut counts = [0usize; 4];
    for &(x, y, _, _) in prepared.iter().flat_map(|p| &p.pts) {
        let fx = (x - xr.0) / (xr.1 - xr.0);
        let fy = (y - yr.0) / (yr.1 - yr.0);
        let (right, left) = (fx > 1.0 - band.0, fx < band.0);
        let (up, low) = (fy > 1.0 - band.1, fy < band.1);
        counts[0] += usize::from(up && right);
        counts[1] += usize::from(up && left);
        counts[2] += usize::from(low && right);
        counts[3] += usize::from(low && left);
    }
    counts
}

/// The corner of index `i` in the order of [`corner_counts`].
fn corner(i: usize) -> SeriesLabelPosition {
    match i {
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        3 => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// Font size (SVG px) of a legend drawn beside the plot, and where its labels start, px.
const SIDE_LEGEND_FONT_PX: f64 = 13.0 / SVG_FONT_SCALE;
const SIDE_LEGEND_TEXT_X: f64 = 36.0;

/// Legend labels in drawing order: labelled bands, labelled reference lines, then labelled
/// series.
fn legend_labels(panel: &Panel) -> Vec<String> {
    let bands = panel.bands.iter().map(|b| b.label.clone());
    let lines = panel.hlines.iter().map(|(l, _)| l.clone());
    bands
        .chain(lines)
        .filter(|l| !l.is_empty())
        .chain(panel.series.iter().filter_map(|s| s.label.clone()))
        .collect()
}

/// The legend as a column beside the plot: per entry a sample (line, and marker if the series
/// has one; grey dashed for reference lines) and the label, 20 px apart from below the title.
fn draw_side_legend(area: &Area, panel: &Panel, figure: &str) -> Result<(), FigureError> {
    let derr = |e: &dyn std::fmt::Display| FigureError::Draw {
        figure: figure.to_string(),
        message: e.to_string(),
    };
    let style = TextStyle::from((FONT, SIDE_LEGEND_FONT_PX * SVG_FONT_SCALE).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = 56;
    for b in panel.bands.iter().filter(|b| !b.label.is_empty()) {
        let (fill, line) = band::styles(b.colour);
        if b.hi > b.lo {
            area.draw(&Rectangle::new([(6, y - 5), (26, y + 5)], fill)).map_err(|e| derr(&e))?;
        }
        area.draw(&PathElement::new(vec![(6, y), (26, y)], line)).map_err(|e| derr(&e))?;
        area.draw(&Text::new(b.label.clone(), (SIDE_LEGEND_TEXT_X as i32, y), style.clone()))
            .map_err(|e| derr(&e))?;
        y += 20;
    }
    let grey = ShapeStyle::from(RGBColor(128, 128, 128)).stroke_width(1);
    for (label, _) in panel.hlines.iter().filter(|(l, _)| !l.is_empty()) {
        area.draw(&PathElement::new(vec![(6, y), (12, y)], grey)).map_err(|e| derr(&e))?;
        area.draw(&PathElement::new(vec![(18, y), (26, y)], grey)).map_err(|e| derr(&e))?;
        area.draw(&Text::new(label.clone(), (SIDE_LEGEND_TEXT_X as i32, y), style.clone()))
            .map_err(|e| derr(&e))?;
        y += 20;
    }
    for s in panel.series.iter().filter(|s| s.label.is_some()) {
        let rgb = s.colour.rgb();
        let line = ShapeStyle::from(rgb).stroke_width(2);
        match s.line {
            LineKind::Solid => {
                area.draw(&PathElement::new(vec![(6, y), (26, y)], line)).map_err(|e| derr(&e))?
            }
            LineKind::Dashed => {
                area.draw(&PathElement::new(vec![(6, y), (12, y)], line)).map_err(|e| derr(&e))?;
                area.draw(&PathElement::new(vec![(20, y), (26, y)], line)).map_err(|e| derr(&e))?;
            }
            LineKind::None => {}
        }
        match s.marker {
            Marker::Filled => area
                .draw(&Circle::new((16, y), 4, ShapeStyle::from(rgb).filled()))
                .map_err(|e| derr(&e))?,
            Marker::Hollow => area
                .draw(&Circle::new((16, y), 4, ShapeStyle::from(rgb).stroke_width(2)))
                .map_err(|e| derr(&e))?,
            Marker::None => {}
        }
        area.draw(&Text::new(
            s.label.clone().unwrap_or_default(),
            (SIDE_LEGEND_TEXT_X as i32, y),
            style.clone(),
        ))
        .map_err(|e| derr(&e))?;
        y += 20;
    }
    Ok(())
}

/// Draw one panel into `area`.
pub fn draw_panel(area: &Area, panel: &Panel, figure: &str) -> Result<(), FigureError> {
    let derr = |e: &dyn std::fmt::Display| FigureError::Draw {
        figure: figure.to_string(),
        message: e.to_string(),
    };
    for (i, s) in panel.series.iter().enumerate() {
        for (what, errs) in [("x_err", &s.x_err), ("y_err", &s.y_err)] {
            if let Some(e) = errs {
                if e.len() != s.points.len() {
                    return Err(FigureError::LengthMismatch {
                        figure: figure.to_string(),
                        what: format!(
                            "{what} of series {i} ({})",
                            s.label.as_deref().unwrap_or("")
                        ),
                        expected: s.points.len(),
                        got: e.len(),
                    });
                }
            }
        }
    }
    let (prepared, dropped) = prepare(panel);
    let n_points: usize = prepared.iter().map(|p| p.pts.len()).sum();
    let (w, h) = area.dim_in_pixel();
    if n_points == 0 {
        let title = TitleLines::new(&panel.title, w as f64 - 40.0, PANEL_TITLE_SIZE);
        title.draw(area, w as i32 / 2, 14, &derr)?;
        let top = 44 + title.height().saturating_sub(title.line_px) as i32;
        area.draw(&Rectangle::new([(70, top), (w as i32 - 20, h as i32 - 50)], BLACK.mix(0.4)))
            .map_err(|e| derr(&e))?;
        let msg = panel.empty_message.clone().unwrap_or_else(|| {
            format!("no data ({} vs {})", panel.y.description(), panel.x.description())
        });
        area.draw(&Text::new(
            msg,
            (w as i32 / 2, h as i32 / 2),
            text_style(16, Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(|e| derr(&e))?;
        return Ok(());
    }
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for p in &prepared {
        for &(x, y, xe, ye) in &p.pts {
            xs.push(x);
            ys.push(y);
            if let Some((a, b)) = xe {
                xs.extend([a, b]);
            }
            if let Some((a, b)) = ye {
                ys.extend([a, b]);
            }
        }
    }
    for (_, v) in &panel.hlines {
        if let Some(v) = panel.y.to_plot(*v) {
            ys.push(v);
        }
    }
    band::range_values(&panel.bands, &panel.x, &panel.y, &mut xs, &mut ys);
    let xr = axis_range(&panel.x, &xs);
    let mut yr = axis_range(&panel.y, &ys);
    let n_entries = legend_labels(panel).len();
    // Legend box as a fraction of the plot: about 20 px per entry in height, 7 px per
    // character plus the sample in width (the plot is the panel less the label areas).
    let (w_px, h_px) = area.dim_in_pixel();
    let max_chars = legend_labels(panel).iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let band = (
        ((7 * max_chars + 70) as f64 / (w_px as f64 - 110.0).max(1.0)).min(0.9),
        ((20 * n_entries + 20) as f64 / (h_px as f64 - 110.0).max(1.0)).min(0.9),
    );
    // Reference bands count as data where their centre lines cross the plot, so that the
    // legend does not sit on them.
    let band_pts = Prepared {
        pts: band::centre_samples(&panel.bands, (&panel.x, &panel.y), (xr, yr))
            .into_iter()
            .map(|(x, y)| (x, y, None, None))
            .collect(),
    };
    let with_bands: Vec<&Prepared> = prepared.iter().chain(std::iter::once(&band_pts)).collect();
    let counts = corner_counts(&with_bands, xr, yr, band);
    let mut legend_pos = match panel.legend {
        LegendPos::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendPos::LowerLeft => SeriesLabelPosition::LowerLeft,
        LegendPos::LowerRight => SeriesLabelPosition::LowerRight,
        LegendPos::UpperRight => SeriesLabelPosition::UpperRight,
        // The emptiest corner, ties in the order UR, UL, LR, LL.
        LegendPos::Auto => corner((0..4).min_by_key(|&i| (counts[i], i)).unwrap_or(0)),
    };
    // Every corner holds data: the legend goes beside the plot (a column at the right of the
    // panel, measured text) when that leaves the plot most of the width; otherwise the top of
    // a fitted axis is raised so that the legend sits above the data.
    let crowded = panel.legend == LegendPos::Auto && n_entries > 0 && counts.iter().all(|&c| c > 0);
    let labels = legend_labels(panel);
    let side_w = if crowded {
        let widest = labels.iter().map(|l| text_width(l, SIDE_LEGEND_FONT_PX)).fold(0.0, f64::max);
        (SIDE_LEGEND_TEXT_X + widest + 10.0).ceil() as u32
    } else {
        0
    };
    let side_w = if side_w as f64 <= 0.4 * w as f64 { side_w } else { 0 };
    if crowded && side_w == 0 && panel.y.range.is_none() {
        let span = yr.1 - yr.0;
        yr.1 += span * band.1 / (1.0 - band.1);
        legend_pos = SeriesLabelPosition::UpperRight;
    }
    let (plot_area, side_area) = area.split_horizontally(w - side_w);
    // The title, wrapped to the plot's width, above the chart.
    let title = TitleLines::new(&panel.title, (w - side_w) as f64 - 40.0, PANEL_TITLE_SIZE);
    let (title_area, plot_area) = plot_area.split_vertically(12 + title.height());
    title.draw(&title_area, ((w - side_w) / 2) as i32, 10, &derr)?;

    let (x_ticks, x_light, x_step) = ticks(xr, panel.x.scale);
    let (y_ticks, y_light, y_step) = ticks(yr, panel.y.scale);
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(12)
        .margin_right(24)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(
            TickAxis { lo: xr.0, hi: xr.1, bold: x_ticks, light: x_light },
            TickAxis { lo: yr.0, hi: yr.1, bold: y_ticks, light: y_light },
        )
        .map_err(|e| derr(&e))?;
    let mut x_desc = panel.x.description();
    if dropped > 0 {
        let why = if panel.x.scale == Scale::Log || panel.y.scale == Scale::Log {
            "non-finite or ≤ 0 on a log axis"
        } else {
            "non-finite"
        };
        let noun = if dropped == 1 { "point" } else { "points" };
        x_desc.push_str(&format!("   ({dropped} {noun} {why}, not shown)"));
    }
    let (xs_scale, ys_scale) = (panel.x.scale, panel.y.scale);
    let x_mag = xr.0.abs().max(xr.1.abs());
    let y_mag = yr.0.abs().max(yr.1.abs());
    let x_fmt = move |v: &f64| tick_label(*v, xs_scale, x_step, x_mag);
    let y_fmt = move |v: &f64| tick_label(*v, ys_scale, y_step, y_mag);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(panel.y.description())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(|e| derr(&e))?;

    let mut any_label = band::draw(&mut chart, &panel.bands, (&panel.x, &panel.y), (xr, yr))
        .map_err(|e| derr(&e))?;
    for (label, v) in &panel.hlines {
        if let Some(v) = panel.y.to_plot(*v) {
            let style = ShapeStyle::from(RGBColor(128, 128, 128)).stroke_width(1);
            let anno = chart
                .draw_series(DashedLineSeries::new(vec![(xr.0, v), (xr.1, v)], 6, 4, style))
                .map_err(|e| derr(&e))?;
            if !label.is_empty() {
                any_label = true;
                anno.label(label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], style));
            }
        }
    }

    let cap_w = 0.006 * (xr.1 - xr.0);
    let cap_h = 0.006 * (yr.1 - yr.0);
    for (s, p) in panel.series.iter().zip(&prepared) {
        let rgb = s.colour.rgb();
        let bar = ShapeStyle::from(rgb.mix(0.8)).stroke_width(1);
        for &(x, y, xe, ye) in &p.pts {
            if let Some((lo, hi)) = ye {
                let segs = [
                    vec![(x, lo), (x, hi)],
                    vec![(x - cap_w, lo), (x + cap_w, lo)],
                    vec![(x - cap_w, hi), (x + cap_w, hi)],
                ];
                chart
                    .draw_series(segs.into_iter().map(|v| PathElement::new(v, bar)))
                    .map_err(|e| derr(&e))?;
            }
            if let Some((lo, hi)) = xe {
                let segs = [
                    vec![(lo, y), (hi, y)],
                    vec![(lo, y - cap_h), (lo, y + cap_h)],
                    vec![(hi, y - cap_h), (hi, y + cap_h)],
                ];
                chart
                    .draw_series(segs.into_iter().map(|v| PathElement::new(v, bar)))
                    .map_err(|e| derr(&e))?;
            }
        }
        let line_style = ShapeStyle::from(rgb).stroke_width(2);
        let xy: Vec<(f64, f64)> = p.pts.iter().map(|&(x, y, _, _)| (x, y)).collect();
        let marker_style = match s.marker {
            Marker::Filled => ShapeStyle::from(rgb).filled(),
            Marker::Hollow => ShapeStyle::from(rgb).stroke_width(2),
            Marker::None => ShapeStyle::from(TRANSPARENT),
        };
        let mut anno = None;
        match s.line {
            LineKind::Solid => {
                anno = Some(
                    chart
                        .draw_series(LineSeries::new(xy.clone(), line_style))
                        .map_err(|e| derr(&e))?,
                )
            }
            LineKind::Dashed => {
                anno = Some(
                    chart
                        .draw_series(DashedLineSeries::new(xy.clone(), 8, 5, line_style))
                        .map_err(|e| derr(&e))?,
                )
            }
            LineKind::None => {}
        }
        if s.marker != Marker::None {
            anno = Some(
                chart
                    .draw_series(xy.iter().map(|&c| Circle::new(c, 4, marker_style)))
                    .map_err(|e| derr(&e))?,
            );
        }
        if let (Some(anno), Some(label)) = (anno, &s.label) {
            any_label = true;
            let legend_line =
                if s.line == LineKind::None { ShapeStyle::from(TRANSPARENT) } else { line_style };
            anno.label(label.clone()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(-10, 0), (10, 0)], legend_line)
                    + Circle::new((0, 0), 4, marker_style)
            });
        }
    }
    for a in &panel.annotations {
        if let (Some(x), Some(y)) = (panel.x.to_plot(a.x), panel.y.to_plot(a.y)) {
            chart
                .draw_series(std::iter::once(Text::new(
                    a.text.clone(),
                    (x, y),
                    text_style(13, Pos::new(HPos::Left, VPos::Bottom)),
                )))
                .map_err(|e| derr(&e))?;
        }
    }
    if any_label && side_w > 0 {
        draw_side_legend(&side_area, panel, figure)?;
    } else if any_label {
        chart
            .configure_series_labels()
            .position(legend_pos)
            .margin(8)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(|e| derr(&e))?;
    }
    Ok(())
}

/// Where the thumbnail strip puts its captions and its colour legend.
#[derive(Debug, Clone, PartialEq)]
pub struct ThumbnailLayout {
    /// Thumbnails per row and rows.
    pub per_row: usize,
    pub rows: usize,
    /// Captions wrapped to the cell width ([`layout_captions`]).
    pub captions: CaptionLayout,
    /// Legend: x of the title and of each palette entry's swatch, and the legend row of each.
    pub legend_x: Vec<(f64, usize)>,
    /// Height of the legend (0 without a palette), px.
    pub legend_h: u32,
    /// Height of one thumbnail row including its caption band, px.
    pub row_h: u32,
}

/// Legend geometry: row height and padding, px; font sizes in SVG px.
const LEGEND_ROW_PX: f64 = 24.0;
const LEGEND_PAD_PX: f64 = 20.0;
const LEGEND_TITLE_PX: f64 = 14.0 / SVG_FONT_SCALE;
const LEGEND_LABEL_PX: f64 = 13.0 / SVG_FONT_SCALE;
/// Swatch side, swatch-to-label gap and gap after a label, px.
const SWATCH_PX: f64 = 14.0;
const SWATCH_GAP_PX: f64 = 6.0;
const ENTRY_GAP_PX: f64 = 18.0;

impl ThumbnailLayout {
    /// Lay out `fig`'s thumbnail strip: captions wrapped (or shrunk) to the cell width, legend
    /// entries flowed into as many rows as the width needs. Widths are measured with
    /// [`text_width`], so no two texts of the strip overlap (tested below).
    pub fn new(fig: &Figure) -> Self {
        let per_row = fig.thumbnails_per_row.max(1);
        let rows = fig.thumbnails.len().div_ceil(per_row);
        // split_evenly rounds cell edges to whole pixels: one pixel of slack.
        let cell_w = (fig.width as f64 / per_row as f64).floor() - 1.0;
        let labels: Vec<String> = fig.thumbnails.iter().map(|t| t.label.clone()).collect();
        let captions = layout_captions(&labels, cell_w, &CaptionStyle::default());
        let mut legend_x = Vec::new();
        let mut legend_h = 0;
        if !fig.thumbnails.is_empty() && !fig.thumbnail_palette.is_empty() {
            let right = fig.width as f64 - LEGEND_PAD_PX;
            let (mut x, mut row) = (LEGEND_PAD_PX, 0usize);
            legend_x.push((x, row));
            x += text_width(&fig.thumbnail_legend_title, LEGEND_TITLE_PX) + ENTRY_GAP_PX;
            for (_, label) in &fig.thumbnail_palette {
                let w = SWATCH_PX + SWATCH_GAP_PX + text_width(label, LEGEND_LABEL_PX);
                if x + w > right && x > LEGEND_PAD_PX {
                    row += 1;
                    x = LEGEND_PAD_PX;
                }
                legend_x.push((x, row));
                x += w + ENTRY_GAP_PX;
            }
            legend_h = ((row + 1) as f64 * LEGEND_ROW_PX + 10.0).ceil() as u32;
        }
        let row_h = fig.thumbnail_height + captions.height_px;
        ThumbnailLayout { per_row, rows, captions, legend_x, legend_h, row_h }
    }

    /// Total height of the strip, px.
    pub fn height(&self) -> u32 {
        self.rows as u32 * self.row_h + self.legend_h
    }
}

fn draw_thumbnails(area: &Area, fig: &Figure, lay: &ThumbnailLayout) -> Result<(), FigureError> {
    let derr = |e: &dyn std::fmt::Display| FigureError::Draw {
        figure: fig.id.clone(),
        message: e.to_string(),
    };
    let (_, h) = area.dim_in_pixel();
    let (grid, legend) = area.split_vertically(h - lay.legend_h);
    let cells = grid.split_evenly((lay.rows.max(1), lay.per_row));
    let palette: Vec<RGBColor> = fig.thumbnail_palette.iter().map(|(c, _)| *c).collect();
    let cap = &lay.captions;
    let pad = CaptionStyle::default().pad_px;
    let caption_style = TextStyle::from((FONT, cap.font_px * SVG_FONT_SCALE).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for ((t, cell), lines) in fig.thumbnails.iter().zip(cells.iter()).zip(&cap.lines) {
        let (cw, _) = cell.dim_in_pixel();
        for (j, line) in lines.iter().enumerate() {
            let y = (pad + j as f64 * cap.line_px).round() as i32;
            cell.draw(&Text::new(line.clone(), (cw as i32 / 2, y), caption_style.clone()))
                .map_err(|e| derr(&e))?;
        }
        let (_, body) = cell.split_vertically(cap.height_px);
        draw_scene(&body.margin(2, 6, 6, 6), &t.scene, &palette, &fig.view, &fig.id)?;
    }
    if lay.legend_h > 0 {
        let y_of = |row: usize| (LEGEND_ROW_PX / 2.0 + row as f64 * LEGEND_ROW_PX).round() as i32;
        let title_style = TextStyle::from((FONT, LEGEND_TITLE_PX * SVG_FONT_SCALE).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        let label_style = TextStyle::from((FONT, LEGEND_LABEL_PX * SVG_FONT_SCALE).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        let (tx, trow) = lay.legend_x[0];
        legend
            .draw(&Text::new(
                fig.thumbnail_legend_title.clone(),
                (tx.round() as i32, y_of(trow)),
                title_style,
            ))
            .map_err(|e| derr(&e))?;
        for ((c, label), &(x, row)) in fig.thumbnail_palette.iter().zip(&lay.legend_x[1..]) {
            let (x, y) = (x.round() as i32, y_of(row));
            let s = SWATCH_PX as i32;
            legend
                .draw(&Rectangle::new([(x, y - s / 2), (x + s, y + s / 2)], c.filled()))
                .map_err(|e| derr(&e))?;
            legend
                .draw(&Rectangle::new([(x, y - s / 2), (x + s, y + s / 2)], BLACK.stroke_width(1)))
                .map_err(|e| derr(&e))?;
            legend
                .draw(&Text::new(
                    label.clone(),
                    (x + s + SWATCH_GAP_PX as i32, y),
                    label_style.clone(),
                ))
                .map_err(|e| derr(&e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_format_compactly() {
        assert_eq!(fmt_num(0.627), "0.627");
        assert_eq!(fmt_num(1600.0), "1600");
        assert_eq!(fmt_num(1e-4), "1e-4");
        assert_eq!(fmt_num(3.5e-5), "3.5e-5");
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(-0.00001), "-1e-5");
        assert_eq!(fmt_num(2.0e6), "2e6");
        assert_eq!(tick_label(-4.0, Scale::Log, 1.0, 4.0), "1e-4");
        assert_eq!(tick_label(2.0, Scale::Log, 1.0, 2.0), "100");
        assert_eq!(tick_label(0.6245, Scale::Linear, 0.0005, 0.63), "0.6245");
        assert_eq!(tick_label(0.62, Scale::Linear, 0.0005, 0.63), "0.6200");
        assert_eq!(tick_label(2e-5, Scale::Linear, 1e-5, 4e-5), "2e-5");
        assert_eq!(tick_label(2.5e-5, Scale::Linear, 5e-6, 4e-5), "2.5e-5");
        assert_eq!(tick_label(1e-20, Scale::Linear, 0.1, 1.0), "0");
    }

    #[test]
    fn tick_positions() {
        let (b, _, step) = ticks((0.0, 1.0), Scale::Linear);
        assert_eq!(step, 0.2);
        assert_eq!(b.len(), 6);
        assert_eq!(b[0], 0.0);
        // Log over decades: powers of ten only.
        let (b, l, _) = ticks((-7.2, -2.8), Scale::Log);
        assert_eq!(b, vec![-7.0, -6.0, -5.0, -4.0, -3.0]);
        assert!(l.iter().all(|v| *v > -7.2 && *v < -2.8) && !l.is_empty());
        // Log within one decade: 1, 2, 5 multiples.
        let (b, _, _) = ticks((2.3, 3.2), Scale::Log);
        assert_eq!(b.len(), 3);
        // Log within a factor 2: linear ticks mapped back.
        let (b, _, _) = ticks((0.0, 0.2), Scale::Log);
        assert!(b.len() >= 2);
        assert!(ticks((1.0, 1.0), Scale::Linear).0.is_empty());
    }

    #[test]
    fn ranges_of_degenerate_data() {
        let a = Axis::linear("x", "");
        assert_eq!(axis_range(&a, &[]), (0.0, 1.0));
        assert_eq!(axis_range(&a, &[f64::NAN]), (0.0, 1.0));
        let (lo, hi) = axis_range(&a, &[2.0]);
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = axis_range(&a, &[0.0, 0.0]);
        assert_eq!((lo, hi), (-1.0, 1.0));
        let (lo, hi) = axis_range(&Axis::log("x", ""), &[-4.0]);
        assert_eq!((lo, hi), (-4.5, -3.5));
        let (lo, hi) = axis_range(&a, &[1.0, 3.0]);
        assert!((lo - 0.9).abs() < 1e-12 && (hi - 3.1).abs() < 1e-12);
        // An invalid fixed range is ignored.
        assert_eq!(axis_range(&a.clone().range(1.0, 1.0), &[]), (0.0, 1.0));
        assert_eq!(axis_range(&Axis::log("x", "").range(-1.0, 10.0), &[]), (0.0, 1.0));
    }

    fn count(svg: &str, pat: &str) -> usize {
        svg.matches(pat).count()
    }

    #[test]
    fn markers_legend_and_units_are_in_the_svg() {
        let p = Panel::new("A title", Axis::linear("φ_J", ""), Axis::log("τ_max", "Y"))
            .with(
                Series::scatter("first", vec![(0.6, 1e-5), (0.61, 2e-5), (0.62, 4e-5)])
                    .y_err(vec![1e-6; 3]),
            )
            .with(
                Series::line("a line", vec![(0.6, 1e-5), (0.62, 3e-5)]).colour(Colour::Palette(1)),
            )
            .with(
                Series::scatter("", vec![(0.6, f64::NAN), (0.63, -1.0), (0.64, 1e-5)])
                    .marker(Marker::Hollow),
            );
        let svg = render_svg(&Figure::new("t", "Fig title", vec![p], 1)).unwrap();
        assert!(svg.contains("Fig title") && svg.contains("A title"));
        assert!(svg.contains("τ_max [Y]") && svg.contains("φ_J"));
        assert!(svg.contains("first") && svg.contains("a line"));
        assert!(svg.contains("2 points"), "dropped points are reported");
        // 3 + 1 markers drawn, plus one legend marker for the labelled scatter.
        assert_eq!(count(&svg, "<circle"), 5);
    }

    #[test]
    fn empty_and_single_point_panels_render() {
        let empty = Panel::new("Empty", Axis::linear("x", "s"), Axis::linear("y", ""))
            .with(Series::scatter("nan", vec![(f64::NAN, 1.0)]));
        let single = Panel::new("Single", Axis::log("x", ""), Axis::linear("y", ""))
            .with(Series::scatter("one", vec![(1.0, 1.0)]));
        let svg = render_svg(&Figure::new(
            "t",
            "T",
            vec![empty, single, Panel::new("None", Axis::linear("a", ""), Axis::linear("b", ""))],
            2,
        ))
        .unwrap();
        assert_eq!(count(&svg, "no data"), 2);
        assert_eq!(count(&svg, "<circle"), 2);
    }

    #[test]
    fn error_length_mismatch_is_typed() {
        let p = Panel::new("E", Axis::linear("x", ""), Axis::linear("y", ""))
            .with(Series::scatter("s", vec![(1.0, 1.0)]).y_err(vec![]));
        let e = render_svg(&Figure::new("t", "T", vec![p], 1)).unwrap_err();
        assert!(matches!(e, FigureError::LengthMismatch { expected: 1, got: 0, .. }), "{e}");
    }

    use crate::scene::SceneGrain;
    use crate::text::{svg_texts, Rect};

    /// Numbers in `attr="..."` of every element named `tag`.
    fn attr_values(svg: &str, tag: &str, attr: &str) -> Vec<String> {
        let mut out = Vec::new();
        for part in svg.split(&format!("<{tag} ")).skip(1) {
            let head = &part[..part.find('>').unwrap_or(part.len())];
            if let Some(i) = head.find(&format!("{attr}=\"")) {
                let rest = &head[i + attr.len() + 2..];
                out.push(rest[..rest.find('"').unwrap()].to_string());
            }
        }
        out
    }

    fn polygon_points(svg: &str) -> Vec<(f64, f64)> {
        attr_values(svg, "polygon", "points")
            .iter()
            .flat_map(|p| p.split_whitespace().map(str::to_string).collect::<Vec<_>>())
            .filter_map(|xy| {
                xy.split_once(',').and_then(|(x, y)| Some((x.parse().ok()?, y.parse().ok()?)))
            })
            .collect()
    }

    fn thumb_scene(k: usize) -> Scene {
        let grains = (0..3)
            .map(|i| crate::scene::tests::cube([1.3 * i as f64, 0.2 * k as f64, 0.0], i))
            .collect();
        Scene {
            grains,
            lattice: Some([[4.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]),
            origin: [-0.5, -0.5, -0.5],
        }
    }

    /// The caption band of every thumbnail: no two texts of the strip (captions, legend) overlap,
    /// none leaves the figure, and no face of a scene reaches into a caption — at every
    /// caption length from empty to far longer than a cell, unbreakable words included.
    #[test]
    fn thumbnail_captions_never_overlap() {
        let words = "tetrahedron N = 1600 seed 12 variable cell φ_J = 0.6852 ";
        for (width, per_row) in [(800u32, 4usize), (800, 3), (1200, 6), (1400, 4), (400, 5)] {
            for len in [0usize, 5, 20, 48, 90, 200, 400] {
                let thumbs: Vec<Thumbnail> = (0..per_row + 1)
                    .map(|k| {
                        let label = if k % 3 == 2 {
                            "x".repeat(len)
                        } else {
                            words.repeat(8).chars().take(len + 7 * k).collect()
                        };
                        Thumbnail { label, scene: thumb_scene(k) }
                    })
                    .collect();
                let mut f = Figure::new("t", "T", vec![], 1);
                f.width = width;
                f.panel_height = 0;
                f.thumbnails_per_row = per_row;
                f.thumbnails = thumbs;
                f.thumbnail_palette =
                    (0..9).map(|i| (PALETTE[i % 8], format!("bin {i} with a label"))).collect();
                f.thumbnail_legend_title = "face-face cluster size:".into();
                let svg = render_svg(&f).unwrap();
                let texts: Vec<_> = svg_texts(&svg).into_iter().filter(|t| t.text != "T").collect();
                for (i, a) in texts.iter().enumerate() {
                    assert!(
                        a.rect.x0 >= 0.0 && a.rect.x1 <= width as f64,
                        "{width}/{per_row}/{len}: {:?} leaves the figure",
                        a.text
                    );
                    for b in &texts[i + 1..] {
                        assert!(
                            !a.rect.intersects(&b.rect),
                            "{width}/{per_row}/{len}: {:?} {:?} overlaps {:?} {:?}",
                            a.text,
                            a.rect,
                            b.text,
                            b.rect
                        );
                    }
                }
                let pts = polygon_points(&svg);
                assert!(!pts.is_empty());
                for t in &texts {
                    let r: &Rect = &t.rect;
                    assert!(
                        pts.iter().all(|&(x, y)| !r.contains(x, y)),
                        "{width}/{per_row}/{len}: a face reaches into {:?}",
                        t.text
                    );
                }
                // Every character of a caption that fits in three lines is drawn.
                if len <= 48 && width / per_row as u32 >= 200 {
                    let drawn: String =
                        texts.iter().map(|t| t.text.as_str()).collect::<Vec<_>>().concat();
                    let first: String = f.thumbnails[0].label.split_whitespace().collect();
                    assert!(
                        drawn.replace(' ', "").contains(&first),
                        "{width}/{per_row}/{len}: {first:?} not drawn whole"
                    );
                }
            }
        }
    }

    #[test]
    fn sphere_thumbnails_render() {
        let grains = (0..8)
            .map(|i| {
                SceneGrain::sphere([(i % 2) as f64, ((i / 2) % 2) as f64, (i / 4) as f64], 0.45, 0)
            })
            .collect();
        let mut f = Figure::new("t", "T", vec![], 1);
        f.panel_height = 0;
        f.thumbnails = vec![Thumbnail {
            label: "sphere, N = 8".into(),
            scene: Scene {
                grains,
                lattice: Some([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]),
                origin: [-0.5; 3],
            },
        }];
        f.thumbnail_palette = vec![(PALETTE[5], "sphere".into())];
        let svg = render_svg(&f).unwrap();
        assert_eq!(count(&svg, "<circle"), 8 * 4, "rim, outline and two highlights per sphere");
        assert!(svg.contains("sphere, N = 8"));
    }

    /// Data in all four corners: the legend moves beside the plot and covers no marker.
    #[test]
    fn crowded_legend_goes_beside_the_plot() {
        let corners = vec![(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)];
        let mut p =
            Panel::new("P", Axis::linear("x", ""), Axis::linear("y", "").range(-0.05, 1.05));
        for k in 0..6 {
            p.series.push(
                Series::line_markers(&format!("method number {k}"), corners.clone())
                    .colour(Colour::Palette(k)),
            );
        }
        let svg = render_svg(&Figure::new("t", "T", vec![p], 1)).unwrap();
        let cx: Vec<f64> =
            attr_values(&svg, "circle", "cx").iter().map(|v| v.parse().unwrap()).collect();
        let cy: Vec<f64> =
            attr_values(&svg, "circle", "cy").iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(cx.len(), 6 * 5 + 6);
        let legend: Vec<_> =
            svg_texts(&svg).into_iter().filter(|t| t.text.starts_with("method number")).collect();
        assert_eq!(legend.len(), 6);
        let data_right = cx[..30].iter().cloned().fold(0.0, f64::max);
        for t in &legend {
            assert!(
                t.rect.x0 > data_right,
                "legend {:?} left of the data's right edge {data_right}",
                t.text
            );
            assert!(cx.iter().zip(&cy).all(|(&x, &y)| !t.rect.contains(x, y)));
            assert!(t.rect.x1 <= 800.0);
        }
    }

    /// Titles longer than their panel (or the figure) wrap: every line stays inside its panel,
    /// no two texts of the title band overlap, and every word is drawn.
    #[test]
    fn long_titles_wrap_inside_their_panels() {
        let long = "face-face contact number against the edge-to-face length ratio of the octahedral family, every seed";
        let panel = |t: &str| {
            Panel::new(t, Axis::linear("x", ""), Axis::linear("y", ""))
                .with(Series::scatter("", vec![(0.0, 0.0), (1.0, 1.0)]))
        };
        let fig_title = format!("Fig. 8c — {long}, {long}");
        let mut f = Figure::new(
            "t",
            &fig_title,
            vec![
                panel(long),
                panel(long),
                panel("short"),
                Panel::new(long, Axis::linear("a", ""), Axis::linear("b", "")),
            ],
            2,
        );
        f.width = 800;
        let svg = render_svg(&f).unwrap();
        let texts = svg_texts(&svg);
        let words: Vec<&str> = long.split_whitespace().collect();
        let title_texts: Vec<_> = texts
            .iter()
            .filter(|t| {
                words.iter().any(|w| t.text.split_whitespace().next() == Some(*w))
                    && t.text != "short"
            })
            .collect();
        for t in &title_texts {
            assert!(t.rect.x0 >= 0.0 && t.rect.x1 <= 800.0, "{:?} leaves the figure", t.text);
            // A panel title stays in its half of the figure.
            if !t.text.starts_with("Fig.") && t.rect.y0 > 60.0 {
                let half = if t.rect.x0 < 400.0 { (0.0, 400.0) } else { (400.0, 800.0) };
                assert!(
                    t.rect.x0 >= half.0 && t.rect.x1 <= half.1,
                    "{:?} {:?} crosses into the next panel",
                    t.text,
                    t.rect
                );
            }
        }
        for (i, a) in title_texts.iter().enumerate() {
            for b in &title_texts[i + 1..] {
                assert!(!a.rect.intersects(&b.rect), "{:?} overlaps {:?}", a.text, b.text);
            }
        }
        let squeeze = |t: &str| t.chars().filter(|c| !c.is_whitespace()).collect::<String>();
        let drawn = squeeze(&texts.iter().map(|t| t.text.as_str()).collect::<String>());
        assert_eq!(
            drawn.matches(&squeeze(long)).count(),
            2 + 3,
            "the whole title in the figure title (twice) and in each of 3 panels"
        );
        let t = TitleLines::new(long, 360.0, PANEL_TITLE_SIZE);
        assert!(
            t.lines.len() >= 2
                && t.lines.iter().all(|l| text_width(l, 17.0 / SVG_FONT_SCALE) <= 360.0)
        );
    }

    #[test]
    fn short_log_axes_get_1_2_5_labels() {
        // p_int / p_ext from 0.1 to 1.5: 0.1, 0.2, 0.5, 1 instead of 0.1 and 1 alone.
        let (b, l, _) = ticks((-1.05, 0.2), Scale::Log);
        let labels: Vec<String> = b.iter().map(|v| tick_label(*v, Scale::Log, 1.0, 1.0)).collect();
        assert_eq!(labels, ["0.1", "0.2", "0.5", "1"]);
        assert!(!l.is_empty());
        // N from 100 to 400 (the spheres figure): 1, 2, 5 would label only 100 and 200.
        let (b, _, _) = ticks((100f64.log10(), 400f64.log10()), Scale::Log);
        let labels: Vec<String> = b.iter().map(|v| tick_label(*v, Scale::Log, 1.0, 1.0)).collect();
        assert_eq!(labels.first().map(String::as_str), Some("100"), "{labels:?}");
        assert_eq!(labels.last().map(String::as_str), Some("400"), "{labels:?}");
        assert!(labels.len() >= 4, "{labels:?}");
    }
}
