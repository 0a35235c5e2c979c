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

pub mod band;
mod legend;
mod model;
mod panel;
mod thumbnails;
mod ticks;
mod title;

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::Pos;

pub use self::band::{Band, BandAxis};
pub use self::model::{
    Annotation, Axis, Colour, Figure, LegendPos, LineKind, Marker, Panel, Scale, Series, Thumbnail,
};
pub use self::panel::draw_panel;
use self::thumbnails::draw_thumbnails;
pub use self::thumbnails::ThumbnailLayout;
pub use self::ticks::{fmt_num, tick_label, ticks};
pub use self::title::TitleLines;
use self::title::FIGURE_TITLE_SIZE;
use crate::error::FigureError;

/// Font family of all text.
const FONT: &str = "sans-serif";

/// Render a figure to an SVG string.
pub fn render_svg(fig: &Figure) -> Result<String, FigureError> {
    let derr = panel::draw_error(&fig.id);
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

#[cfg(test)]
mod tests {
    //! Number formats, ticks, ranges, and properties of rendered SVG.

    use super::ticks::axis_range;
    use super::title::PANEL_TITLE_SIZE;
    use super::*;
    use crate::canvas::PALETTE;
    use crate::scene::Scene;
    use crate::text::{text_width, SVG_FONT_SCALE};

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
