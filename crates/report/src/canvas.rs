//! What every drawing shares: the SVG drawing area and the categorical palette.

use plotters::coord::Shift;
use plotters::prelude::*;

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
