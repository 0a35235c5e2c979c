//! Axis ranges, tick positions and tick labels (our own: plotters' choice gives half-decades
//! on log axes and too few decimals).

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};

use super::model::{Axis, Scale};

/// Padded plot-coordinate range of `vals`, or the axis' fixed range if valid.
pub(super) fn axis_range(axis: &Axis, vals: &[f64]) -> (f64, f64) {
    if let Some((lo, hi)) = axis.range {
        if let (Some(a), Some(b)) = (axis.to_plot(lo), axis.to_plot(hi)) {
            if a < b {
                return (a, b);
            }
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in vals.iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    // A zero span (one point, or constant data) gets a window proportional to the value; 10^-12
    // relative is far below any plotted precision.
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = match axis.scale {
            Scale::Log => 0.5,
            Scale::Linear if lo != 0.0 => 0.1 * lo.abs(),
            Scale::Linear => 1.0,
        };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A linear plot-coordinate axis whose tick positions we choose ourselves (plotters' own
/// choice gives half-decades on log axes and too few decimals).
#[derive(Debug, Clone)]
pub(super) struct TickAxis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) bold: Vec<f64>,
    pub(super) light: Vec<f64>,
}

impl Ranged for TickAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        // Far outside points are clamped so the i32 conversion stays defined.
        px.clamp(-1e6, 1e6).round() as i32
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Tick positions (bold, light) in plot coordinates and the bold step of a linear axis.
/// Linear: steps of 1, 2 or 5 × 10^k, about six ticks, light ticks at half steps. Log: the
/// powers of ten in range (thinned to at most 8), light ticks at 2..9 × 10^k; when fewer than
/// three powers of ten fall in range (two labels would leave the axis unreadable),
/// 1, 2, 5 × 10^k instead, light ticks at the other integers; when even those give fewer
/// than three labels, linear 1-2-5 steps of the values.
pub fn ticks(r: (f64, f64), scale: Scale) -> (Vec<f64>, Vec<f64>, f64) {
    let (lo, hi) = r;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return (vec![], vec![], 1.0);
    }
    let nice = |lo: f64, hi: f64| {
        let raw = (hi - lo) / 5.0;
        let mag = 10f64.powf(raw.log10().floor());
        let f = raw / mag;
        let step = mag
            * if f < 1.5 {
                1.0
            } else if f < 3.0 {
                2.0
            } else if f < 7.0 {
                5.0
            } else {
                10.0
            };
        let at = |k: f64| if (k * step).abs() < 1e-9 * step { 0.0 } else { k * step };
        let bold: Vec<f64> = ((lo / step).ceil() as i64..=(hi / step).floor() as i64)
            .map(|k| at(k as f64))
            .collect();
        let half = step / 2.0;
        let light: Vec<f64> = ((lo / half).ceil() as i64..=(hi / half).floor() as i64)
            .filter(|k| k % 2 != 0)
            .map(|k| k as f64 * half)
            .collect();
        (bold, light, step)
    };
    match scale {
        Scale::Linear => nice(lo, hi),
        Scale::Log => {
            let (k0, k1) = (lo.ceil() as i64, hi.floor() as i64);
            let inside = |v: &f64| *v >= lo && *v <= hi;
            if k1 - k0 >= 2 {
                let every = ((k1 - k0 + 1) as usize).div_ceil(8).max(1) as i64;
                let bold = (k0..=k1).filter(|k| (k - k0) % every == 0).map(|k| k as f64).collect();
                let light = (lo.floor() as i64..=k1)
                    .flat_map(|k| (2..10).map(move |m| k as f64 + (m as f64).log10()))
                    .filter(inside)
                    .collect();
                (bold, light, 1.0)
            } else {
                let bold: Vec<f64> = (lo.floor() as i64..=hi.ceil() as i64)
                    .flat_map(|k| [1.0f64, 2.0, 5.0].map(|m| k as f64 + m.log10()))
                    .filter(inside)
                    .collect();
                let light: Vec<f64> = (lo.floor() as i64..=hi.ceil() as i64)
                    .flat_map(|k| [3.0f64, 4.0, 6.0, 7.0, 8.0, 9.0].map(|m| k as f64 + m.log10()))
                    .filter(inside)
                    .collect();
                if bold.len() >= 3 {
                    (bold, light, 1.0)
                } else {
                    // Fewer than three of 1, 2, 5 × 10^k in range (e.g. N = 100 … 400, where
                    // 400 would go unlabelled): linear ticks of the values, mapped back.
                    let (b, l, _) = nice(10f64.powf(lo), 10f64.powf(hi));
                    let f =
                        |v: Vec<f64>| v.into_iter().filter(|x| *x > 0.0).map(f64::log10).collect();
                    (f(b), f(l), 1.0)
                }
            }
        }
    }
}

/// Tick label of plot coordinate `v`: 10^v on a log axis (compact); on a linear axis with
/// as many decimals as the tick step `step` needs, scientific when the axis magnitude `mag`
/// (largest |end|) is ≥ 1e5 or < 1e-3.
pub fn tick_label(v: f64, scale: Scale, step: f64, mag: f64) -> String {
    match scale {
        Scale::Log => fmt_num(10f64.powf(v)),
        Scale::Linear => {
            if !v.is_finite() || !step.is_finite() || step <= 0.0 {
                return fmt_num(v);
            }
            if v.abs() < 1e-6 * step {
                return "0".into();
            }
            let sd = step.log10().floor() as i32;
            if !(1e-3..1e5).contains(&mag) {
                let e = v.abs().log10().floor() as i32;
                let dec = (e - sd).max(0) as usize;
                format!("{:.dec$}e{e}", v / 10f64.powi(e))
            } else {
                let dec = (-sd).max(0) as usize;
                format!("{v:.dec$}")
            }
        }
    }
}

/// Compact number: up to 4 significant digits, scientific outside [1e-3, 1e5).
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    // Values within rounding noise of zero (a tick at 0 computed as 1e-17) print as 0.
    if a < 1e-300 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        format!("{m}e{e}")
    }
}
