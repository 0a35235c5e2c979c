//! Titles of figures and panels, wrapped to the width they are drawn in.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::text_style;
use crate::canvas::Area;
use crate::error::FigureError;
use crate::text::{wrap, SVG_FONT_SCALE};

/// plotters font sizes of the figure title and of a panel title (SVG px × [`SVG_FONT_SCALE`]).
pub(super) const FIGURE_TITLE_SIZE: u32 = 20;
pub(super) const PANEL_TITLE_SIZE: u32 = 17;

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
    pub(super) fn draw(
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
