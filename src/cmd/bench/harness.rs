//! The benchmark harness: rows measured against targets, sections, medians and fits, the
//! machine's facts and clocks, and the table or JSON printout.

use anyhow::Context;
use serde_json::{json, Value};

/// A target a measured value is compared with.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Target {
    /// value ≤ bound.
    AtMost(f64),
    /// value < bound.
    Below(f64),
    /// value ≥ bound.
    AtLeast(f64),
}

impl Target {
    pub(crate) fn met(&self, v: f64) -> bool {
        match *self {
            Target::AtMost(b) => v <= b,
            Target::Below(b) => v < b,
            Target::AtLeast(b) => v >= b,
        }
    }
    pub(crate) fn text(&self) -> String {
        match *self {
            Target::AtMost(b) => format!("<= {}", num(b)),
            Target::Below(b) => format!("< {}", num(b)),
            Target::AtLeast(b) => format!(">= {}", num(b)),
        }
    }
}

/// One measured quantity.
#[derive(Clone, Debug)]
pub(crate) struct Row {
    /// What was measured (e.g. `tetra-tetra`, `cube N=400`).
    item: String,
    /// Which quantity (e.g. `overlapping`, `ns/pair`).
    metric: String,
    /// The median over the samples (or the single value).
    median: f64,
    /// The smallest sample (NaN when not meaningful).
    min: f64,
    /// Unit of `median` and `min`.
    unit: &'static str,
    /// Number of samples.
    samples: usize,
    target: Option<Target>,
    /// Extra facts (pair counts, statuses).
    note: String,
}

impl Row {
    pub(crate) fn new(
        item: impl Into<String>,
        metric: impl Into<String>,
        samples: &[f64],
        unit: &'static str,
    ) -> Row {
        Row {
            item: item.into(),
            metric: metric.into(),
            median: median(samples),
            min: samples.iter().copied().fold(f64::NAN, f64::min),
            unit,
            samples: samples.len(),
            target: None,
            note: String::new(),
        }
    }
    pub(crate) fn value(
        item: impl Into<String>,
        metric: impl Into<String>,
        v: f64,
        unit: &'static str,
    ) -> Row {
        let mut r = Row::new(item, metric, &[v], unit);
        r.min = f64::NAN;
        r
    }
    pub(crate) fn target(mut self, t: Target) -> Row {
        self.target = Some(t);
        self
    }
    pub(crate) fn note(mut self, n: impl Into<String>) -> Row {
        self.note = n.into();
        self
    }
    pub(crate) fn status(&self) -> &'static str {
        match self.target {
            None => "",
            Some(_) if !self.median.is_finite() => "n/a",
            Some(t) if t.met(self.median) => "met",
            Some(_) => "NOT MET",
        }
    }
    pub(crate) fn to_json(&self) -> Value {
        let f = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        json!({
            "item": self.item,
            "metric": self.metric,
            "median": f(self.median),
            "min": f(self.min),
            "unit": self.unit,
            "samples": self.samples,
            "target": self.target.map(|t| t.text()),
            "status": match self.status() { "" => Value::Null, s => json!(s) },
            "note": self.note,
        })
    }
}

/// One section of the report.
pub(crate) struct Section {
    pub(crate) name: &'static str,
    /// What the section measured and how, one line each.
    pub(crate) notes: Vec<String>,
    pub(crate) rows: Vec<Row>,
    pub(crate) wall_seconds: f64,
}

/// Median (mean of the two middle values for an even count); NaN for no finite value.
pub(super) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// Least-squares slope b of ln t = a + b ln N over the finite points (NaN for fewer than 2).
pub(super) fn scaling_exponent(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(n, t)| *n > 0.0 && *t > 0.0 && t.is_finite())
        .map(|(n, t)| (n.ln(), t.ln()))
        .collect();
    if pts.len() < 2 {
        return f64::NAN;
    }
    let k = pts.len() as f64;
    let (mx, my) =
        (pts.iter().map(|p| p.0).sum::<f64>() / k, pts.iter().map(|p| p.1).sum::<f64>() / k);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// A number in a short readable form (3 significant digits, no exponent for common ranges).
pub(super) fn num(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e6).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// The 1-, 5- and 15-minute load averages from `/proc/loadavg`.
pub(super) fn load_average() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<f64> = s.split_whitespace().take(3).filter_map(|x| x.parse().ok()).collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

pub(super) fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// `git rev-parse --short HEAD` of the working directory (with `+dirty` when
/// `git status --porcelain` lists changes), `None` outside a git checkout. This names the
/// checkout the bench runs in, which need not be the binary's source: the record therefore also
/// carries the binary's build-time code fingerprints (`engine_fingerprint`, the first 12 hex
/// digits of the jam tasks' cache fingerprint, and `analysis_fingerprint`).
pub(super) fn git_commit() -> Option<String> {
    let out =
        std::process::Command::new("git").args(["rev-parse", "--short", "HEAD"]).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let mut c = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if let Ok(st) = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
    {
        if st.status.success() && !st.stdout.is_empty() {
            c.push_str("+dirty");
        }
    }
    Some(c)
}

/// Current UTC date and time, `YYYY-MM-DD HH:MM:SS UTC`.
pub(super) fn utc_now() -> String {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    format!("{} UTC", stamp.trim_end_matches('Z').replace('T', " "))
}

pub(super) fn nproc() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

pub(super) fn pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building a rayon thread pool")
}

pub(super) fn machine_json(
    load_start: Option<[f64; 3]>,
    load_end: Option<[f64; 3]>,
    date: &str,
) -> Value {
    json!({
        "cpu": cpu_model(),
        "nproc": nproc(),
        "load_start": load_start,
        "load_end": load_end,
        "date": date,
        "commit": git_commit(),
        "engine_fingerprint": &env!("JAMFLOW_FP_ENGINE")[..12],
        "analysis_fingerprint": &env!("JAMFLOW_FP_ANALYSIS")[..12],
        "jamflow": env!("CARGO_PKG_VERSION"),
    })
}

pub(super) fn fmt_load(l: Option<[f64; 3]>) -> String {
    l.map_or("unknown".into(), |l| format!("{:.2} {:.2} {:.2}", l[0], l[1], l[2]))
}

pub(super) fn print_table(machine: &Value, sections: &[Section]) {
    println!("jamflow bench — {}", machine["date"].as_str().unwrap_or(""));
    println!(
        "machine: {} ({} logical CPUs); working directory at commit {}; binary's engine / analysis fingerprints {} / {}",
        machine["cpu"].as_str().unwrap_or("?"),
        machine["nproc"],
        machine["commit"].as_str().unwrap_or("unknown (not a git checkout)"),
        machine["engine_fingerprint"].as_str().unwrap_or("?"),
        machine["analysis_fingerprint"].as_str().unwrap_or("?"),
    );
    let load = |k: &str| {
        machine[k].as_array().map_or("unknown".into(), |v| {
            v.iter()
                .map(|x| format!("{:.2}", x.as_f64().unwrap_or(0.0)))
                .collect::<Vec<_>>()
                .join(" ")
        })
    };
    println!("load average (1/5/15 min): start {}, end {}", load("load_start"), load("load_end"));
    for s in sections {
        println!();
        println!("== {} ({:.1} s)", s.name, s.wall_seconds);
        for n in &s.notes {
            println!("   {n}");
        }
        let head = ["item", "metric", "median", "min", "unit", "n", "target", "status", "note"];
        let cells: Vec<[String; 9]> = s
            .rows
            .iter()
            .map(|r| {
                [
                    r.item.clone(),
                    r.metric.clone(),
                    num(r.median),
                    num(r.min),
                    r.unit.to_string(),
                    r.samples.to_string(),
                    r.target.map_or(String::new(), |t| t.text()),
                    r.status().to_string(),
                    r.note.clone(),
                ]
            })
            .collect();
        let mut w = head.map(|h| h.chars().count());
        for c in &cells {
            for (k, v) in c.iter().enumerate() {
                w[k] = w[k].max(v.chars().count());
            }
        }
        let line = |c: &[String]| {
            let mut s = String::new();
            for (k, v) in c.iter().enumerate() {
                let pad = w[k] - v.chars().count();
                if (2..=5).contains(&k) {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(v);
                } else {
                    s.push_str(v);
                    if k + 1 < c.len() {
                        s.push_str(&" ".repeat(pad));
                    }
                }
                if k + 1 < c.len() {
                    s.push_str("  ");
                }
            }
            println!("{}", s.trim_end());
        };
        line(&head.map(String::from));
        for c in &cells {
            line(c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(median(&[f64::NAN, 5.0]), 5.0);
    }

    #[test]
    fn exponent_of_a_power_law_is_recovered() {
        let pts: Vec<(f64, f64)> =
            [100.0, 400.0, 1600.0].iter().map(|&n: &f64| (n, 3e-7 * n.powf(1.07))).collect();
        assert!((scaling_exponent(&pts) - 1.07).abs() < 1e-12);
        assert!(scaling_exponent(&pts[..1]).is_nan());
    }

    #[test]
    fn targets_compare_as_documented() {
        assert!(Target::AtMost(60.0).met(60.0) && !Target::AtMost(60.0).met(60.1));
        assert!(!Target::Below(1.0).met(1.0) && Target::Below(1.0).met(0.99));
        assert!(Target::AtLeast(1.7).met(1.7) && !Target::AtLeast(1.7).met(1.69));
        let r = Row::value("x", "y", f64::NAN, "s").target(Target::Below(1.0));
        assert_eq!(r.status(), "n/a");
    }

    #[test]
    fn utc_date_has_the_documented_form() {
        let d = utc_now();
        assert_eq!(d.len(), "2026-01-01 00:00:00 UTC".len(), "{d}");
        assert!(d.ends_with(" UTC") && d.as_bytes()[4] == b'-' && d.as_bytes()[13] == b':');
    }
}
