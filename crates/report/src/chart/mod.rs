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
mod tests;
