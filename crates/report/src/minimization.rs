//! Fig. 1c: the whole minimization of a jam from the dilute start (φ = 0.001), both stages: the
//! fixed-shape precompression (stage 0, the cell held cubic) and the final minimization
//! (stage 1, all six g_ij free in a variable cell), with a mark where the cell shape is freed.
//!
//! Axes: the iteration axis is logarithmic in (iteration + 1), because the precompression
//! takes tens of iterations and the final stage thousands: on a linear axis the first stage
//! would be a few pixels wide. H is logarithmic too (p_ext V at φ = 0.001 is ~600 times its
//! jammed value); φ stays linear as in the paper. Units: H in Y V_p, p_ext in Y.

use std::path::{Path, PathBuf};

use crate::chart::band::{Band, BandAxis};
use crate::chart::{fmt_num, write_figure, Axis, Colour, Figure, LineKind, Panel, Series};
use crate::error::FigureError;

/// The state of the cell when its shape was freed (the end of stage 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellFreedMark {
    /// Iteration counted from the dilute start.
    pub iteration: f64,
    /// Packing fraction, contact number Z and p_int / p_ext at that iteration, if recorded.
    pub phi: Option<f64>,
    pub z: Option<f64>,
    pub p_ratio: Option<f64>,
}

impl CellFreedMark {
    /// Legend text: "cell shape freed at iteration 52 (φ = 0.081, Z = 1.02, p_int/p_ext = 0.1)".
    pub fn label(&self) -> String {
        let parts: Vec<String> = [("φ", self.phi), ("Z", self.z), ("p_int/p_ext", self.p_ratio)]
            .into_iter()
            .filter_map(|(k, v)| {
                v.filter(|v| v.is_finite()).map(|v| format!("{k} = {}", fmt_num(v)))
            })
            .collect();
        let at = format!("cell shape freed at iteration {}", fmt_num(self.iteration));
        if parts.is_empty() {
            at
        } else {
            format!("{at} ({})", parts.join(", "))
        }
    }
}

/// Fig. 1c data: a minimization trace, one entry per recorded row in iteration order.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceData {
    /// Number of grains N.
    pub n: u64,
    /// External pressure p_ext in Y.
    pub p_ext: f64,
    /// Iteration counted from the dilute start through both stages.
    pub iteration: Vec<f64>,
    /// Stage of each row: 0 = fixed-shape precompression, 1 = final minimization.
    pub stage: Vec<u64>,
    /// Packing fraction φ.
    pub phi: Vec<f64>,
    /// p_int / p_ext.
    pub p_ratio: Vec<f64>,
    /// Generalized enthalpy H in Y V_p.
    pub enthalpy: Vec<f64>,
    /// Where the cell shape was freed; `None` = unknown (then the first stage-1 row, if a
    /// stage-0 row precedes it).
    pub cell_freed: Option<CellFreedMark>,
}

impl TraceData {
    /// The mark drawn: the recorded one, else the first stage-1 iteration after stage 0.
    pub fn freed_mark(&self) -> Option<CellFreedMark> {
        self.cell_freed.or_else(|| {
            let first = self.stage.iter().position(|&s| s >= 1)?;
            (first > 0 && self.stage[..first].iter().all(|&s| s == 0)).then(|| CellFreedMark {
                iteration: self.iteration[first],
                phi: None,
                z: None,
                p_ratio: None,
            })
        })
    }
    fn has_stage0(&self) -> bool {
        self.stage.contains(&0)
    }
}

/// Legend labels of the two stages.
pub const STAGE_LABELS: [&str; 2] =
    ["stage 0: fixed-shape precompression", "stage 1: final minimization, variable cell"];

/// One panel: `v` against iteration + 1, a series per stage (stage 0 dashed), the freed mark.
fn stage_panel(d: &TraceData, title: &str, y: Axis, v: &[f64], legend: bool) -> Panel {
    let x = Axis::log("iteration + 1", "");
    let mut p = Panel::new(title, x, y);
    for (stage, (label, line, colour)) in
        [(STAGE_LABELS[0], LineKind::Dashed, 1), (STAGE_LABELS[1], LineKind::Solid, 0)]
            .into_iter()
            .enumerate()
    {
        let pts: Vec<(f64, f64)> = (0..v.len())
            .filter(|&k| d.stage[k] == stage as u64)
            .map(|k| (d.iteration[k] + 1.0, v[k]))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let label = if legend { label } else { "" };
        p.series.push(Series::line(label, pts).colour(Colour::Palette(colour)).line_kind(line));
    }
    if let Some(m) = d.freed_mark() {
        let label = if legend { m.label() } else { String::new() };
        p.bands.push(Band::line(&label, BandAxis::X, m.iteration + 1.0, Colour::Black).solid());
    }
    p
}

/// Fig. 1c: φ, p_int/p_ext and H against iteration (three stacked panels), stage 0 dashed and
/// stage 1 solid, the iteration where the cell shape is freed marked by a vertical line. A
/// trace without a stage-0 row says in its title that it starts where the precompression ended.
pub fn fig1c(dir: &Path, d: &TraceData) -> Result<PathBuf, FigureError> {
    let n = d.iteration.len();
    for (what, len) in [
        ("stage", d.stage.len()),
        ("phi", d.phi.len()),
        ("p_ratio", d.p_ratio.len()),
        ("enthalpy", d.enthalpy.len()),
    ] {
        if len != n {
            return Err(FigureError::LengthMismatch {
                figure: "1c".into(),
                what: what.into(),
                expected: n,
                got: len,
            });
        }
    }
    let mut ratio = stage_panel(
        d,
        "internal over external pressure",
        Axis::log("p_int / p_ext", ""),
        &d.p_ratio,
        false,
    );
    ratio.hlines.push(("p_int = p_ext".into(), 1.0));
    let panels = vec![
        stage_panel(d, "packing fraction", Axis::linear("φ", ""), &d.phi, true),
        ratio,
        stage_panel(d, "generalized enthalpy", Axis::log("H", "Y V_p"), &d.enthalpy, false),
    ];
    let scope = if n == 0 || d.has_stage0() {
        ""
    } else {
        " (final stage only: this trace has no precompression rows)"
    };
    let title = format!(
        "Fig. 1c — minimization of {} grains at p_ext = {} Y{scope}",
        d.n,
        fmt_num(d.p_ext)
    );
    let mut f = Figure::new("1c", &title, panels, 1);
    f.panel_height = 320;
    write_figure(&f, dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::text::svg_texts;

    /// A two-stage trace: 5 precompression rows to iteration 40 (φ from 0.001), then 20 rows.
    fn two_stage() -> TraceData {
        let it: Vec<f64> = (0..5)
            .map(|i| 10.0 * i as f64)
            .chain((0..20).map(|i| 50.0 + 100.0 * i as f64))
            .collect();
        let stage: Vec<u64> = (0..25).map(|k| u64::from(k >= 5)).collect();
        TraceData {
            n: 1600,
            p_ext: 1e-4,
            phi: it.iter().map(|i| 0.001 + 0.63 * (1.0 - (-i / 400.0).exp())).collect(),
            p_ratio: it.iter().map(|i| 1e-3 + (1.0 - (-i / 300.0).exp())).collect(),
            enthalpy: it.iter().map(|i| 0.25 + 160.0 * (-i / 20.0).exp()).collect(),
            iteration: it,
            stage,
            cell_freed: Some(CellFreedMark {
                iteration: 45.0,
                phi: Some(0.081),
                z: Some(1.02),
                p_ratio: Some(0.1),
            }),
        }
    }

    /// x of every vertical black line (a two-point polyline of one x).
    fn vertical_black_lines(svg: &str) -> Vec<f64> {
        let mut out = Vec::new();
        for part in svg.split("<polyline").skip(1) {
            let head = &part[..part.find("/>").unwrap_or(part.len())];
            let Some(i) = head.find("points=\"") else {
                continue;
            };
            if !head.contains("stroke=\"#000000\"") {
                continue;
            }
            let pts: Vec<(f64, f64)> = head[i + 8..]
                .split('"')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    p.split_once(',').and_then(|(x, y)| Some((x.parse().ok()?, y.parse().ok()?)))
                })
                .collect();
            if pts.len() == 2 && pts[0].0 == pts[1].0 && pts[0].1 != pts[1].1 {
                out.push(pts[0].0);
            }
        }
        out
    }

    #[test]
    fn both_stages_and_the_freed_mark_are_drawn() {
        let dir = tempfile::tempdir().unwrap();
        let d = two_stage();
        let s = std::fs::read_to_string(fig1c(dir.path(), &d).unwrap()).unwrap();
        for t in [
            STAGE_LABELS[0],
            STAGE_LABELS[1],
            "cell shape freed at iteration 45 (φ = 0.081, Z = 1.02, p_int/p_ext = 0.1)",
            "iteration + 1",
            "H [Y V_p]",
            "1600 grains",
        ] {
            assert!(s.contains(t), "{t}");
        }
        assert!(!s.contains("final stage only"));
        // The mark is one vertical black line per panel at iteration 45, i.e. at 46 on the
        // log axis of iteration + 1: located from the tick labels 10 and 100 of the panels.
        let texts = svg_texts(&s);
        let ticks = |label: &str| -> Vec<f64> {
            texts
                .iter()
                .filter(|t| t.text == label)
                .map(|t| (t.rect.x0 + t.rect.x1) / 2.0)
                .collect()
        };
        let (x10, x100) = (ticks("10")[0], ticks("100")[0]);
        let at = x10 + (x100 - x10) * (46f64.log10() - 1.0);
        let marks: Vec<f64> =
            vertical_black_lines(&s).into_iter().filter(|x| (x - at).abs() < 2.0).collect();
        assert_eq!(
            marks.len(),
            3,
            "one mark per panel near x = {at}: {:?}",
            vertical_black_lines(&s)
        );
    }

    #[test]
    fn the_mark_falls_back_to_the_stage_boundary() {
        let d = TraceData { cell_freed: None, ..two_stage() };
        let m = d.freed_mark().unwrap();
        assert_eq!((m.iteration, m.phi), (50.0, None));
        assert_eq!(m.label(), "cell shape freed at iteration 50");
        // A trace recorded before stages were kept: all stage 1, no mark, and the title says so.
        let old = TraceData { stage: vec![1; 25], cell_freed: None, ..two_stage() };
        assert_eq!(old.freed_mark(), None);
        let dir = tempfile::tempdir().unwrap();
        let s = std::fs::read_to_string(fig1c(dir.path(), &old).unwrap()).unwrap();
        assert!(
            s.contains("final stage only")
                && !s.contains("cell shape freed")
                && !s.contains(STAGE_LABELS[0])
        );
    }

    #[test]
    fn lengths_are_checked_and_empty_says_no_data() {
        let dir = tempfile::tempdir().unwrap();
        let bad = TraceData { stage: vec![0], ..two_stage() };
        assert!(matches!(fig1c(dir.path(), &bad), Err(FigureError::LengthMismatch { .. })));
        let empty = TraceData {
            n: 0,
            p_ext: f64::NAN,
            iteration: vec![],
            stage: vec![],
            phi: vec![],
            p_ratio: vec![],
            enthalpy: vec![],
            cell_freed: None,
        };
        let s = std::fs::read_to_string(fig1c(dir.path(), &empty).unwrap()).unwrap();
        assert!(s.contains("no data"));
    }
}
