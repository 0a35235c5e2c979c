//! The figure model: series, axes, panels, thumbnails and whole figures, in data units. What
//! is drawn and how it looks is decided here; laying it out and rendering is the rest of
//! [`crate::chart`].

use plotters::style::{RGBColor, BLACK};

use super::band::Band;
use crate::canvas::PALETTE;
use crate::scene::{Scene, View};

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
