//! Text extents and caption layout for the SVG figures.
//!
//! The SVG holds text as `<text>` elements that the viewer sets in its own `sans-serif` font, so
//! extents can only be estimated. We estimate them from the advance widths of DejaVu Sans (the
//! `sans-serif` of most Linux systems and of `rsvg-convert` here; among the widest common sans
//! fonts, so the estimate is conservative for Helvetica or Arial): the width of a string at
//! font size `f` px is `w = f · Σ_c a(c)`, `a(c)` the advance of character `c` in em (read from
//! `DejaVuSans.ttf`, hmtx over unitsPerEm = 2048; a character outside the table counts 1 em).
//!
//! plotters' SVG backend writes `font-size = size / 1.24` ([`SVG_FONT_SCALE`]) and places the
//! text by `dy` (`0.76em` for a top anchor, `0.5ex` centre, `-0.5ex` bottom); [`text_box`]
//! turns a drawn text into the box its glyphs cover (ascent 0.93 em, descent 0.24 em of
//! DejaVu Sans, x-height 0.55 em). [`svg_texts`] reads the texts back from an SVG string so a
//! test can check what was really written, not what the layout meant to write.

use plotters::style::text_anchor::{HPos, VPos};

/// plotters' SVG backend writes `font-size` as the requested size divided by this.
pub const SVG_FONT_SCALE: f64 = 1.24;

/// Advance widths of ASCII 32..=126 in 1/1000 em (DejaVu Sans).
const ASCII_ADVANCE: [u16; 95] = [
    317, 400, 459, 837, 636, 950, 779, 274, 390, 390, 500, 837, 317, 360, 317, 336, 636, 636, 636,
    636, 636, 636, 636, 636, 636, 636, 336, 336, 837, 837, 837, 530, 1000, 684, 686, 698, 770, 631,
    575, 774, 751, 294, 294, 655, 557, 862, 748, 787, 603, 787, 694, 634, 610, 731, 684, 988, 685,
    610, 685, 390, 336, 390, 837, 500, 500, 612, 634, 549, 634, 615, 352, 634, 633, 277, 277, 579,
    277, 974, 633, 611, 634, 634, 411, 520, 392, 633, 591, 817, 591, 591, 524, 636, 336, 636, 837,
];

/// Advance widths of the non-ASCII characters the figures use, 1/1000 em (DejaVu Sans).
const OTHER_ADVANCE: [(char, u16); 30] = [
    ('φ', 659),
    ('τ', 602),
    ('ε', 540),
    ('θ', 611),
    ('Δ', 684),
    ('σ', 633),
    ('δ', 611),
    ('λ', 591),
    ('μ', 636),
    ('π', 602),
    ('ρ', 634),
    ('χ', 577),
    ('α', 659),
    ('β', 638),
    ('γ', 591),
    ('Σ', 631),
    ('Φ', 787),
    ('≤', 837),
    ('≥', 837),
    ('≈', 837),
    ('–', 500),
    ('—', 1000),
    ('−', 837),
    ('·', 317),
    ('°', 500),
    ('×', 837),
    ('±', 837),
    ('…', 1000),
    ('’', 317),
    ('→', 837),
];

/// Advance of `c` in em.
pub fn advance_em(c: char) -> f64 {
    let a = match c as u32 {
        32..=126 => ASCII_ADVANCE[c as usize - 32],
        _ => OTHER_ADVANCE.iter().find(|(k, _)| *k == c).map_or(1000, |(_, a)| *a),
    };
    f64::from(a) / 1000.0
}

/// Estimated width in px of `text` set at `font_px` px.
pub fn text_width(text: &str, font_px: f64) -> f64 {
    font_px * text.chars().map(advance_em).sum::<f64>()
}

/// An axis-aligned box in SVG pixels (y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// Whether the interiors of two boxes overlap (touching edges do not).
    pub fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// Whether point (x, y) lies strictly inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x > self.x0 && x < self.x1 && y > self.y0 && y < self.y1
    }
}

/// Ascent, descent and x-height of DejaVu Sans in em.
const ASCENT_EM: f64 = 0.93;
const DESCENT_EM: f64 = 0.24;
const X_HEIGHT_EM: f64 = 0.55;

/// The box covered by `text` drawn by plotters' SVG backend at (x, y) with emitted font size
/// `font_px` and anchor (h, v): baseline at y + 0.76 em (top), y + ex/2 (centre), y − ex/2
/// (bottom).
pub fn text_box(x: f64, y: f64, font_px: f64, h: HPos, v: VPos, text: &str) -> Rect {
    let w = text_width(text, font_px);
    let x0 = match h {
        HPos::Left => x,
        HPos::Center => x - w / 2.0,
        HPos::Right => x - w,
    };
    let baseline = match v {
        VPos::Top => y + 0.76 * font_px,
        VPos::Center => y + 0.5 * X_HEIGHT_EM * font_px,
        VPos::Bottom => y - 0.5 * X_HEIGHT_EM * font_px,
    };
    Rect { x0, y0: baseline - ASCENT_EM * font_px, x1: x0 + w, y1: baseline + DESCENT_EM * font_px }
}

/// How thumbnail captions are laid out. A caption is wrapped at word boundaries (and inside a
/// word longer than the line) to the cell width less the padding; when some caption needs more
/// than `max_lines` lines, every caption is set smaller (the same size for all, in steps of
/// `shrink`) down to `min_font_px`; what still does not fit is cut with "…".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptionStyle {
    /// Preferred font size in SVG px (as written in the file).
    pub font_px: f64,
    /// Smallest font size in SVG px.
    pub min_font_px: f64,
    /// Factor of each shrinking step, in (0, 1).
    pub shrink: f64,
    /// Lines per caption at most.
    pub max_lines: usize,
    /// Distance between baselines in em; more than ascent + descent so lines cannot touch.
    pub line_spacing_em: f64,
    /// Horizontal padding on each side of a caption and space above the first line, px.
    pub pad_px: f64,
}

impl Default for CaptionStyle {
    /// 11.3 px (plotters size 14) down to 8 px, three lines, 1.25 em spacing, 6 px padding.
    fn default() -> Self {
        CaptionStyle {
            font_px: 14.0 / SVG_FONT_SCALE,
            min_font_px: 8.0,
            shrink: 0.9,
            max_lines: 3,
            line_spacing_em: 1.25,
            pad_px: 6.0,
        }
    }
}

/// Captions wrapped for cells of one width.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptionLayout {
    /// Font size of every caption, SVG px.
    pub font_px: f64,
    /// Distance between baselines, whole px.
    pub line_px: f64,
    /// Lines of each caption.
    pub lines: Vec<Vec<String>>,
    /// Height of the caption band above each thumbnail, px (the same for all cells).
    pub height_px: u32,
}

/// Greedy wrap of one paragraph to lines no wider than `max_w` px at `font_px`.
fn wrap_paragraph(text: &str, max_w: f64, font_px: f64, out: &mut Vec<String>) {
    let mut line = String::new();
    for word in text.split_whitespace() {
        let candidate = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
        if text_width(&candidate, font_px) <= max_w {
            line = candidate;
            continue;
        }
        if !line.is_empty() {
            out.push(std::mem::take(&mut line));
        }
        // A word wider than the line is broken between characters.
        for c in word.chars() {
            let mut next = line.clone();
            next.push(c);
            if !line.is_empty() && text_width(&next, font_px) > max_w {
                out.push(std::mem::take(&mut line));
                line.push(c);
            } else {
                line = next;
            }
        }
    }
    if !line.is_empty() {
        out.push(line);
    }
}

/// Wrap `text` (explicit line breaks `\n` kept) to `max_w` px at `font_px`.
pub fn wrap(text: &str, max_w: f64, font_px: f64) -> Vec<String> {
    let mut out = Vec::new();
    for para in text.split('\n') {
        wrap_paragraph(para, max_w, font_px, &mut out);
    }
    out
}

/// Cut `line` so that it and a trailing "…" fit in `max_w` px.
fn ellipsize(line: &str, max_w: f64, font_px: f64) -> String {
    let mut s: String = line.to_string();
    loop {
        let t = format!("{}…", s.trim_end());
        if text_width(&t, font_px) <= max_w || s.is_empty() {
            return if text_width(&t, font_px) <= max_w { t } else { String::new() };
        }
        s.pop();
    }
}

/// Lay out `labels` for cells `cell_w` px wide.
pub fn layout_captions(labels: &[String], cell_w: f64, style: &CaptionStyle) -> CaptionLayout {
    let max_w = (cell_w - 2.0 * style.pad_px).max(1.0);
    let max_lines = style.max_lines.max(1);
    let mut font = style.font_px.max(style.min_font_px);
    let mut lines: Vec<Vec<String>>;
    loop {
        lines = labels.iter().map(|l| wrap(l, max_w, font)).collect();
        let fits = lines.iter().all(|l| l.len() <= max_lines);
        let smaller = font * style.shrink.clamp(0.5, 0.99);
        if fits || smaller < style.min_font_px {
            break;
        }
        font = smaller;
    }
    for l in &mut lines {
        if l.len() > max_lines {
            l.truncate(max_lines);
            let last = l.pop().unwrap_or_default();
            l.push(ellipsize(&last, max_w, font));
        }
    }
    // Whole pixels, so that text placed at integer coordinates keeps the spacing exactly.
    let line_px = (style.line_spacing_em * font).ceil();
    let n = lines.iter().map(Vec::len).max().unwrap_or(0);
    let height_px = if n == 0 {
        0
    } else {
        (style.pad_px + n as f64 * line_px + 0.5 * style.pad_px).ceil() as u32
    };
    CaptionLayout { font_px: font, line_px, lines, height_px }
}

/// One `<text>` element read back from an SVG string.
#[derive(Debug, Clone, PartialEq)]
pub struct SvgText {
    pub text: String,
    /// The box its glyphs cover ([`text_box`]).
    pub rect: Rect,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(tag[i..j].to_string())
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Every `<text>` of an SVG written by plotters, with the box it covers. A test aid: the
/// boxes are computed from the attributes actually written (x, y, dy, anchor, font size).
pub fn svg_texts(svg: &str) -> Vec<SvgText> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find("<text") {
        rest = &rest[i..];
        let Some(end_tag) = rest.find('>') else { break };
        let tag = &rest[..end_tag];
        let Some(close) = rest.find("</text>") else { break };
        let text = unescape(rest[end_tag + 1..close].trim());
        let num = |n: &str| attr(tag, n).and_then(|v| v.parse::<f64>().ok());
        if let (Some(x), Some(y), Some(f)) = (num("x"), num("y"), num("font-size")) {
            let h = match attr(tag, "text-anchor").as_deref() {
                Some("middle") => HPos::Center,
                Some("end") => HPos::Right,
                _ => HPos::Left,
            };
            let v = match attr(tag, "dy").as_deref() {
                Some("0.76em") => VPos::Top,
                Some("-0.5ex") => VPos::Bottom,
                _ => VPos::Center,
            };
            out.push(SvgText { rect: text_box(x, y, f, h, v, &text), text });
        }
        rest = &rest[close + 7..];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widths_follow_the_font_table() {
        assert_eq!(text_width("", 10.0), 0.0);
        // "i" is narrow, "W" wide, digits are all 0.636 em.
        assert!(text_width("iiii", 10.0) < text_width("WWWW", 10.0));
        assert!((text_width("1600", 10.0) - 4.0 * 6.36).abs() < 1e-9);
        assert_eq!(advance_em('φ'), 0.659);
        assert_eq!(advance_em('漢'), 1.0, "unknown characters count a full em");
    }

    #[test]
    fn wrapping_respects_the_width_and_keeps_every_character() {
        let text = "tetrahedron N = 1600 seed 12 variable, φ_J = 0.6852 averyveryverylongunbrokenwordthatexceedsthewidth";
        for w in [30.0, 80.0, 150.0, 400.0] {
            let lines = wrap(text, w, 11.0);
            for l in &lines {
                // A single character wider than the line is the only allowed excess.
                assert!(text_width(l, 11.0) <= w || l.chars().count() == 1, "{l:?} wider than {w}");
            }
            let joined: String = lines.concat().chars().filter(|c| !c.is_whitespace()).collect();
            let orig: String = text.chars().filter(|c| !c.is_whitespace()).collect();
            assert_eq!(joined, orig);
        }
        assert_eq!(wrap("a\nb", 500.0, 11.0), vec!["a", "b"]);
        assert!(wrap("", 100.0, 11.0).is_empty());
    }

    #[test]
    fn long_captions_shrink_then_ellipsize() {
        let s = CaptionStyle::default();
        let short = layout_captions(&["s = 0.50".to_string()], 200.0, &s);
        assert_eq!(short.lines, vec![vec!["s = 0.50".to_string()]]);
        assert_eq!(short.font_px, s.font_px);
        let long = "word ".repeat(200);
        let l = layout_captions(&[long.clone(), "x".into()], 120.0, &s);
        assert!(l.font_px >= s.min_font_px && l.font_px < s.font_px);
        assert_eq!(l.lines[0].len(), s.max_lines);
        assert!(l.lines[0].last().unwrap().ends_with('…'));
        for line in &l.lines[0] {
            assert!(text_width(line, l.font_px) <= 120.0 - 2.0 * s.pad_px);
        }
        assert!(l.height_px as f64 >= s.max_lines as f64 * l.line_px);
        assert_eq!(layout_captions(&[String::new()], 100.0, &s).height_px, 0);
    }

    #[test]
    fn consecutive_lines_do_not_touch() {
        let s = CaptionStyle::default();
        let f = s.font_px;
        let a = text_box(0.0, 0.0, f, HPos::Left, VPos::Top, "Ag");
        let b = text_box(0.0, s.line_spacing_em * f, f, HPos::Left, VPos::Top, "Ag");
        assert!(!a.intersects(&b));
    }

    #[test]
    fn svg_texts_are_read_back() {
        let svg = r##"<svg><text x="100" y="50" dy="0.76em" text-anchor="middle" font-family="sans-serif" font-size="10" fill="#000000">
a &amp; b
</text></svg>"##;
        let t = svg_texts(svg);
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].text, "a & b");
        let w = text_width("a & b", 10.0);
        assert!((t[0].rect.x0 - (100.0 - w / 2.0)).abs() < 1e-9);
        assert!(t[0].rect.y0 < 50.0 + 7.6 && t[0].rect.y1 > 50.0 + 7.6);
    }
}
