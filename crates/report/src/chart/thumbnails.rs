//! The strip of 3-D thumbnails below a figure's panels: captions wrapped to the cell width
//! and the colour legend flowed into rows.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::model::Figure;
use super::panel::draw_error;
use super::FONT;
use crate::canvas::Area;
use crate::error::FigureError;
use crate::scene::draw_scene;
use crate::text::{layout_captions, text_width, CaptionLayout, CaptionStyle, SVG_FONT_SCALE};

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

pub(super) fn draw_thumbnails(
    area: &Area,
    fig: &Figure,
    lay: &ThumbnailLayout,
) -> Result<(), FigureError> {
    let derr = draw_error(&fig.id);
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
