//! Reference bands across a panel: a value with its spread, drawn as a translucent strip over
//! the whole width (a band in y) or height (a band in x) of the plot, with a line (dashed
//! unless [`Band::solid`]) at its centre. A random-orientation baseline (mean ± 2 sd at each N) and a literature value with
//! its quoted error are both bands; a value without an error is a band of zero width (the line
//! alone).
//!
//! Bands are drawn behind the data, take part in the axis ranges (a baseline or reference is
//! always in view), and have a legend entry when labelled: a strip swatch with the line across.

use plotters::coord::ranged1d::Ranged;
use plotters::prelude::*;

use super::model::{Axis, Colour};

/// Which axis a band spans values of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandAxis {
    /// lo ≤ x ≤ hi over the whole height of the plot (a vertical strip).
    X,
    /// lo ≤ y ≤ hi over the whole width of the plot (a horizontal strip).
    Y,
}

/// A labelled band (data units of its axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Legend entry; empty = none (e.g. the second of several bands sharing one entry).
    pub label: String,
    pub axis: BandAxis,
    /// Lower and upper ends, data units; lo = hi draws the line alone.
    pub lo: f64,
    pub hi: f64,
    /// Where the centre line goes (data units), `None` = no line.
    pub centre: Option<f64>,
    /// Dashed (references, baselines) or solid (an event such as the cell shape being freed).
    pub dashed: bool,
    pub colour: Colour,
}

impl Band {
    /// A band centre ± half_width on `axis` with its centre line.
    pub fn around(
        label: &str,
        axis: BandAxis,
        centre: f64,
        half_width: f64,
        colour: Colour,
    ) -> Self {
        let h = if half_width.is_finite() { half_width.abs() } else { 0.0 };
        Band {
            label: label.into(),
            axis,
            lo: centre - h,
            hi: centre + h,
            centre: Some(centre),
            dashed: true,
            colour,
        }
    }
    /// The same band with a solid centre line.
    pub fn solid(mut self) -> Self {
        self.dashed = false;
        self
    }
    /// A line at `value` (a band of zero width).
    pub fn line(label: &str, axis: BandAxis, value: f64, colour: Colour) -> Self {
        Band::around(label, axis, value, 0.0, colour)
    }
    /// The band's ends and centre in plot coordinates of `axis` (log10 applied); `None` when
    /// the centre, or both ends, cannot be drawn on it. An end below a log axis' domain is
    /// clipped to the other end.
    pub(crate) fn to_plot(&self, axis: &Axis) -> Option<(f64, f64, Option<f64>)> {
        let c = match self.centre {
            Some(c) => Some(axis.to_plot(c)?),
            None => None,
        };
        let (lo, hi) = match (axis.to_plot(self.lo), axis.to_plot(self.hi)) {
            (Some(a), Some(b)) => (a.min(b), a.max(b)),
            (Some(a), None) | (None, Some(a)) => (a, a),
            (None, None) => return None,
        };
        Some((lo, hi, c))
    }
}

/// Plot-coordinate values the bands add to the x and y ranges.
pub(crate) fn range_values(
    bands: &[Band],
    x: &Axis,
    y: &Axis,
    xs: &mut Vec<f64>,
    ys: &mut Vec<f64>,
) {
    for b in bands {
        let (axis, vals) = match b.axis {
            BandAxis::X => (x, &mut *xs),
            BandAxis::Y => (y, &mut *ys),
        };
        if let Some((lo, hi, c)) = b.to_plot(axis) {
            vals.extend([lo, hi]);
            vals.extend(c);
        }
    }
}

/// Points along the centre lines of `bands` (plot coordinates), 21 per line across the plot
/// spanning `ranges` of the axes `axes` (x, y): where the legend should not go.
pub(crate) fn centre_samples(
    bands: &[Band],
    axes: (&Axis, &Axis),
    ranges: ((f64, f64), (f64, f64)),
) -> Vec<(f64, f64)> {
    let (xr, yr) = ranges;
    let along = |r: (f64, f64), k: usize| r.0 + (r.1 - r.0) * k as f64 / 20.0;
    let mut out = Vec::new();
    for b in bands {
        let axis = if b.axis == BandAxis::X { axes.0 } else { axes.1 };
        let Some((_, _, Some(c))) = b.to_plot(axis) else {
            continue;
        };
        out.extend((0..=20).map(|k| {
            if b.axis == BandAxis::X {
                (c, along(yr, k))
            } else {
                (along(xr, k), c)
            }
        }));
    }
    out
}

/// Fill and line styles of a band of colour `c`.
pub(crate) fn styles(c: Colour) -> (ShapeStyle, ShapeStyle) {
    let rgb = c.rgb();
    (rgb.mix(0.16).filled(), ShapeStyle::from(rgb.mix(0.9)).stroke_width(2))
}

/// Draw `bands` on a chart whose plot coordinates span `xr` × `yr` (the axes as given);
/// labelled bands get a legend entry. Returns whether any was labelled.
pub(crate) fn draw<'a, 'b: 'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<X, Y>>,
    bands: &[Band],
    axes: (&Axis, &Axis),
    ranges: ((f64, f64), (f64, f64)),
) -> Result<bool, String>
where
    X: Ranged<ValueType = f64> + 'a,
    Y: Ranged<ValueType = f64> + 'a,
{
    let (xr, yr) = ranges;
    let mut labelled = false;
    for b in bands {
        let axis = if b.axis == BandAxis::X { axes.0 } else { axes.1 };
        let Some((lo, hi, c)) = b.to_plot(axis) else {
            continue;
        };
        let (fill, line) = styles(b.colour);
        let corners = match b.axis {
            BandAxis::X => [(lo, yr.0), (hi, yr.1)],
            BandAxis::Y => [(xr.0, lo), (xr.1, hi)],
        };
        let seg = |v: f64| match b.axis {
            BandAxis::X => vec![(v, yr.0), (v, yr.1)],
            BandAxis::Y => vec![(xr.0, v), (xr.1, v)],
        };
        let mut anno = None;
        if hi > lo {
            anno = Some(
                chart
                    .draw_series(std::iter::once(Rectangle::new(corners, fill)))
                    .map_err(|e| e.to_string())?,
            );
        }
        if let Some(c) = c {
            anno = Some(if b.dashed {
                chart
                    .draw_series(DashedLineSeries::new(seg(c), 7, 4, line))
                    .map_err(|e| e.to_string())?
            } else {
                chart.draw_series(LineSeries::new(seg(c), line)).map_err(|e| e.to_string())?
            });
        }
        if let (Some(anno), false) = (anno, b.label.is_empty()) {
            labelled = true;
            // A line without a strip has a line alone as its sample.
            let h = if hi > lo { 5 } else { 0 };
            anno.label(b.label.clone()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + Rectangle::new([(-10, -h), (10, h)], fill)
                    + PathElement::new(vec![(-10, 0), (10, 0)], line)
            });
        }
    }
    Ok(labelled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::{render_svg, Figure, Panel, Series};
    use crate::text::svg_texts;

    /// (x, y, width, height) of every `<rect>` drawn with the band fill's opacity.
    fn band_rects(svg: &str) -> Vec<(f64, f64, f64, f64)> {
        let num = |head: &str, k: &str| -> f64 {
            let i = head.find(&format!(" {k}=\"")).unwrap() + k.len() + 3;
            head[i..].split('"').next().unwrap().parse().unwrap()
        };
        svg.split("<rect")
            .skip(1)
            .map(|p| &p[..p.find('>').unwrap()])
            .filter(|h| h.contains("opacity=\"0.16\""))
            .map(|h| (num(h, "x"), num(h, "y"), num(h, "width"), num(h, "height")))
            // The legend swatch (20 × 10 px) is not a strip.
            .filter(|r| r.2 > 20.0 || r.3 > 10.0)
            .collect()
    }

    /// Vertical centre of the tick label `text` (y labels are centred on their tick).
    fn tick_y(svg: &str, text: &str) -> f64 {
        let t = svg_texts(svg)
            .into_iter()
            .find(|t| t.text == text)
            .unwrap_or_else(|| panic!("no tick {text}"));
        (t.rect.y0 + t.rect.y1) / 2.0
    }

    #[test]
    fn a_band_spans_its_data_interval_and_widens_the_axis() {
        let mut p = Panel::new("P", Axis::linear("x", ""), Axis::linear("y", ""))
            .with(Series::scatter("data", vec![(0.0, 0.5), (1.0, 1.0)]));
        p.bands.push(Band::around("baseline", BandAxis::Y, 0.2, 0.1, Colour::Palette(2)));
        let svg = render_svg(&Figure::new("t", "T", vec![p], 1)).unwrap();
        assert!(svg.contains("baseline"), "legend entry");
        let rects = band_rects(&svg);
        assert_eq!(rects.len(), 1, "{rects:?}");
        let (_, top, _, height) = rects[0];
        // The axis reaches down to the band (0.1) though the data start at 0.5.
        let (y0, y1) = (tick_y(&svg, "0.2"), tick_y(&svg, "0.4"));
        let px = |v: f64| y0 + (y1 - y0) * (v - 0.2) / 0.2;
        assert!((top - px(0.3)).abs() < 2.0, "top {top} vs {}", px(0.3));
        assert!((top + height - px(0.1)).abs() < 2.0, "bottom {} vs {}", top + height, px(0.1));
    }

    #[test]
    fn a_line_without_width_has_no_strip_and_log_axes_clip() {
        let mut p = Panel::new("P", Axis::log("x", ""), Axis::linear("y", ""))
            .with(Series::scatter("", vec![(1.0, 0.0), (100.0, 1.0)]));
        p.bands.push(Band::line("", BandAxis::X, 10.0, Colour::Black));
        // Lower end below the log axis' domain: clipped to the upper end.
        let b = Band { lo: -1.0, ..Band::around("", BandAxis::X, 5.0, 1.0, Colour::Grey) };
        assert_eq!(
            b.to_plot(&Axis::log("x", "")),
            Some((6f64.log10(), 6f64.log10(), Some(5f64.log10())))
        );
        assert_eq!(
            Band::line("", BandAxis::X, -1.0, Colour::Grey).to_plot(&Axis::log("x", "")),
            None
        );
        let svg = render_svg(&Figure::new("t", "T", vec![p], 1)).unwrap();
        assert!(band_rects(&svg).is_empty());
    }
}
