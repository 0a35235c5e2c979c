//! Where a panel's legend goes (the emptiest corner, above the data, or beside the plot) and
//! the legend drawn beside the plot.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::band;
use super::model::{LegendPos, LineKind, Marker, Panel};
use super::panel::{draw_error, Prepared};
use super::FONT;
use crate::canvas::Area;
use crate::error::FigureError;
use crate::text::{text_width, SVG_FONT_SCALE};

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
pub(super) fn draw_side_legend(
    area: &Area,
    panel: &Panel,
    figure: &str,
) -> Result<(), FigureError> {
    let derr = draw_error(figure);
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

/// Where a panel's legend goes: `pos` inside the plot, or a column `side_w` px wide beside
/// it (0 = inside); `yr` is the y range, raised when the legend must sit above the data.
pub(super) struct LegendPlacement {
    pub(super) pos: SeriesLabelPosition,
    pub(super) side_w: u32,
    pub(super) yr: (f64, f64),
}

impl LegendPlacement {
    /// The emptiest corner of the plot (reference bands count as data where their centre
    /// lines cross it); when every corner holds data, beside the plot if that leaves the plot
    /// most of the width, otherwise above the data of a fitted y axis.
    pub(super) fn choose(
        area: &Area,
        panel: &Panel,
        prepared: &[Prepared],
        xr: (f64, f64),
        yr: (f64, f64),
    ) -> Self {
        let labels = legend_labels(panel);
        let n_entries = labels.len();
        // Legend box as a fraction of the plot: about 20 px per entry in height, 7 px per
        // character plus the sample in width (the plot is the panel less the label areas).
        let (w_px, h_px) = area.dim_in_pixel();
        let max_chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        let band = (
            ((7 * max_chars + 70) as f64 / (w_px as f64 - 110.0).max(1.0)).min(0.9),
            ((20 * n_entries + 20) as f64 / (h_px as f64 - 110.0).max(1.0)).min(0.9),
        );
        let band_pts = Prepared {
            pts: band::centre_samples(&panel.bands, (&panel.x, &panel.y), (xr, yr))
                .into_iter()
                .map(|(x, y)| (x, y, None, None))
                .collect(),
        };
        let with_bands: Vec<&Prepared> =
            prepared.iter().chain(std::iter::once(&band_pts)).collect();
        let counts = corner_counts(&with_bands, xr, yr, band);
        let mut pos = match panel.legend {
            LegendPos::UpperLeft => SeriesLabelPosition::UpperLeft,
            LegendPos::LowerLeft => SeriesLabelPosition::LowerLeft,
            LegendPos::LowerRight => SeriesLabelPosition::LowerRight,
            LegendPos::UpperRight => SeriesLabelPosition::UpperRight,
            // The emptiest corner, ties in the order UR, UL, LR, LL.
            LegendPos::Auto => corner((0..4).min_by_key(|&i| (counts[i], i)).unwrap_or(0)),
        };
        let crowded =
            panel.legend == LegendPos::Auto && n_entries > 0 && counts.iter().all(|&c| c > 0);
        let side_w = if crowded {
            let widest =
                labels.iter().map(|l| text_width(l, SIDE_LEGEND_FONT_PX)).fold(0.0, f64::max);
            (SIDE_LEGEND_TEXT_X + widest + 10.0).ceil() as u32
        } else {
            0
        };
        let side_w = if side_w as f64 <= 0.4 * w_px as f64 { side_w } else { 0 };
        let mut yr = yr;
        if crowded && side_w == 0 && panel.y.range.is_none() {
            let span = yr.1 - yr.0;
            yr.1 += span * band.1 / (1.0 - band.1);
            pos = SeriesLabelPosition::UpperRight;
        }
        LegendPlacement { pos, side_w, yr }
    }
}
