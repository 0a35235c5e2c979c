//! Drawing one panel: points reduced to plot coordinates, the axes and mesh, reference bands
//! and lines, error bars, lines and markers, annotations and the legend. The drawing order
//! (mesh, bands, reference lines, then per series error bars, line, markers; annotations;
//! legend) is the SVG's element order.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::band;
use super::legend::{draw_side_legend, LegendPlacement};
use super::model::{Axis, LineKind, Marker, Panel, Scale, Series};
use super::ticks::{axis_range, tick_label, ticks, TickAxis};
use super::title::{TitleLines, PANEL_TITLE_SIZE};
use super::{text_style, FONT};
use crate::canvas::Area;
use crate::error::FigureError;

/// A drawable point: (x, y, x error interval, y error interval) in plot coordinates.
pub(super) type PlotPoint = (f64, f64, Option<(f64, f64)>, Option<(f64, f64)>);

/// A series reduced to drawable points in plot coordinates (log10 applied).
pub(super) struct Prepared {
    pub(super) pts: Vec<PlotPoint>,
}

/// The cartesian chart of one panel, on our tick axes.
type PanelChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<TickAxis, TickAxis>>;

/// A drawing error of figure `figure`, as a closure the drawing calls map their errors with.
pub(super) fn draw_error(figure: &str) -> impl Fn(&dyn std::fmt::Display) -> FigureError + '_ {
    move |e| FigureError::Draw { figure: figure.to_string(), message: e.to_string() }
}

/// Error interval [v - e, v + e] in plot coordinates; on a log axis the lower end is clipped
/// to a tenth of v when v - e <= 0.
fn err_interval(axis: &Axis, v: f64, e: Option<f64>) -> Option<(f64, f64)> {
    let e = e.filter(|e| e.is_finite() && *e > 0.0)?;
    let lo = axis.to_plot(v - e).or_else(|| axis.to_plot(v / 10.0))?;
    let hi = axis.to_plot(v + e)?;
    Some((lo, hi))
}

/// Every series' drawable points, and how many points were dropped (non-finite, or ≤ 0 on a
/// log axis).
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
                        let err =
                            |errs: &Option<Vec<f64>>| errs.as_ref().and_then(|v| v.get(i).copied());
                        let xe = err_interval(&panel.x, x, err(&s.x_err));
                        let ye = err_interval(&panel.y, y, err(&s.y_err));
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

/// Every series' error bars have one half-width per point.
fn check_error_lengths(panel: &Panel, figure: &str) -> Result<(), FigureError> {
    for (i, s) in panel.series.iter().enumerate() {
        for (what, errs) in [("x_err", &s.x_err), ("y_err", &s.y_err)] {
            if let Some(e) = errs.as_ref().filter(|e| e.len() != s.points.len()) {
                return Err(FigureError::LengthMismatch {
                    figure: figure.to_string(),
                    what: format!("{what} of series {i} ({})", s.label.as_deref().unwrap_or("")),
                    expected: s.points.len(),
                    got: e.len(),
                });
            }
        }
    }
    Ok(())
}

/// A panel without a drawable point: its title, an empty frame and what it lacks.
fn draw_empty(area: &Area, panel: &Panel, figure: &str) -> Result<(), FigureError> {
    let derr = draw_error(figure);
    let (w, h) = area.dim_in_pixel();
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
    .map_err(|e| derr(&e))
}

/// The plot-coordinate ranges the panel must show: its points with their error bars, its
/// reference lines and bands.
fn data_ranges(panel: &Panel, prepared: &[Prepared]) -> ((f64, f64), (f64, f64)) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for &(x, y, xe, ye) in prepared.iter().flat_map(|p| &p.pts) {
        xs.push(x);
        ys.push(y);
        if let Some((a, b)) = xe {
            xs.extend([a, b]);
        }
        if let Some((a, b)) = ye {
            ys.extend([a, b]);
        }
    }
    ys.extend(panel.hlines.iter().filter_map(|(_, v)| panel.y.to_plot(*v)));
    band::range_values(&panel.bands, &panel.x, &panel.y, &mut xs, &mut ys);
    (axis_range(&panel.x, &xs), axis_range(&panel.y, &ys))
}

/// The axes on our ticks, and the mesh with its labels; the x label says how many points
/// were dropped.
fn build_chart<'a, 'b>(
    plot_area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    panel: &Panel,
    (xr, yr): ((f64, f64), (f64, f64)),
    dropped: usize,
    derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
) -> Result<PanelChart<'a, 'b>, FigureError> {
    let (x_ticks, x_light, x_step) = ticks(xr, panel.x.scale);
    let (y_ticks, y_light, y_step) = ticks(yr, panel.y.scale);
    let mut chart = ChartBuilder::on(plot_area)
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
    Ok(chart)
}

/// Horizontal reference lines, grey dashed across the plot; true if any has a legend label.
fn draw_hlines<'a, 'b: 'a>(
    chart: &mut PanelChart<'a, 'b>,
    panel: &Panel,
    xr: (f64, f64),
    derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
) -> Result<bool, FigureError> {
    let mut any_label = false;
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
    Ok(any_label)
}

/// One series' error bars with caps (`cap` = half-widths of the caps in plot coordinates).
fn draw_error_bars<'a, 'b: 'a>(
    chart: &mut PanelChart<'a, 'b>,
    s: &Series,
    p: &Prepared,
    (cap_w, cap_h): (f64, f64),
    derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
) -> Result<(), FigureError> {
    let bar = ShapeStyle::from(s.colour.rgb().mix(0.8)).stroke_width(1);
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
    Ok(())
}

/// One series' line and markers, with its legend entry; true if it has a legend label.
fn draw_series<'a, 'b: 'a>(
    chart: &mut PanelChart<'a, 'b>,
    s: &Series,
    p: &Prepared,
    derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
) -> Result<bool, FigureError> {
    let rgb = s.colour.rgb();
    let line_style = ShapeStyle::from(rgb).stroke_width(2);
    let xy: Vec<(f64, f64)> = p.pts.iter().map(|&(x, y, _, _)| (x, y)).collect();
    let marker_style = match s.marker {
        Marker::Filled => ShapeStyle::from(rgb).filled(),
        Marker::Hollow => ShapeStyle::from(rgb).stroke_width(2),
        Marker::None => ShapeStyle::from(TRANSPARENT),
    };
    let mut anno = match s.line {
        LineKind::Solid => {
            Some(chart.draw_series(LineSeries::new(xy.clone(), line_style)).map_err(|e| derr(&e))?)
        }
        LineKind::Dashed => Some(
            chart
                .draw_series(DashedLineSeries::new(xy.clone(), 8, 5, line_style))
                .map_err(|e| derr(&e))?,
        ),
        LineKind::None => None,
    };
    if s.marker != Marker::None {
        anno = Some(
            chart
                .draw_series(xy.iter().map(|&c| Circle::new(c, 4, marker_style)))
                .map_err(|e| derr(&e))?,
        );
    }
    let (Some(anno), Some(label)) = (anno, &s.label) else { return Ok(false) };
    let legend_line =
        if s.line == LineKind::None { ShapeStyle::from(TRANSPARENT) } else { line_style };
    anno.label(label.clone()).legend(move |(x, y)| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(-10, 0), (10, 0)], legend_line)
            + Circle::new((0, 0), 4, marker_style)
    });
    Ok(true)
}

/// Text labels at data positions.
fn draw_annotations<'a, 'b: 'a>(
    chart: &mut PanelChart<'a, 'b>,
    panel: &Panel,
    derr: &dyn Fn(&dyn std::fmt::Display) -> FigureError,
) -> Result<(), FigureError> {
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
    Ok(())
}

/// Draw one panel into `area`.
pub fn draw_panel(area: &Area, panel: &Panel, figure: &str) -> Result<(), FigureError> {
    let derr = draw_error(figure);
    check_error_lengths(panel, figure)?;
    let (prepared, dropped) = prepare(panel);
    if prepared.iter().all(|p| p.pts.is_empty()) {
        return draw_empty(area, panel, figure);
    }
    let (xr, yr) = data_ranges(panel, &prepared);
    let legend = LegendPlacement::choose(area, panel, &prepared, xr, yr);
    let yr = legend.yr;
    let (w, _) = area.dim_in_pixel();
    let (plot_area, side_area) = area.split_horizontally(w - legend.side_w);
    // The title, wrapped to the plot's width, above the chart.
    let title = TitleLines::new(&panel.title, (w - legend.side_w) as f64 - 40.0, PANEL_TITLE_SIZE);
    let (title_area, plot_area) = plot_area.split_vertically(12 + title.height());
    title.draw(&title_area, ((w - legend.side_w) / 2) as i32, 10, &derr)?;

    let mut chart = build_chart(&plot_area, panel, (xr, yr), dropped, &derr)?;
    let mut any_label = band::draw(&mut chart, &panel.bands, (&panel.x, &panel.y), (xr, yr))
        .map_err(|e| derr(&e))?;
    any_label |= draw_hlines(&mut chart, panel, xr, &derr)?;
    let caps = (0.006 * (xr.1 - xr.0), 0.006 * (yr.1 - yr.0));
    for (s, p) in panel.series.iter().zip(&prepared) {
        draw_error_bars(&mut chart, s, p, caps, &derr)?;
        any_label |= draw_series(&mut chart, s, p, &derr)?;
    }
    draw_annotations(&mut chart, panel, &derr)?;
    if any_label && legend.side_w > 0 {
        draw_side_legend(&side_area, panel, figure)?;
    } else if any_label {
        chart
            .configure_series_labels()
            .position(legend.pos)
            .margin(8)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(|e| derr(&e))?;
    }
    Ok(())
}
