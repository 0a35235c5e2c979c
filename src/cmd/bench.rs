//! `jamflow bench`: benchmarks of the kernels against their speed targets (BENCHMARKS.md).
//!
//! `jamflow bench <what> [--repeats N] [--threads 1,2] [--json]`, `what` one of
//! - `overlap`: ns per [`geom::overlap`] call per shape pair, on overlapping pairs (volume and
//!   all gradients), shallow contacts and rejected pairs (bounding spheres overlap, grains do
//!   not), via [`geom::overlap::bench_support`]; one thread.
//! - `pairs`: the cell-list pair search at N = 400, 1600, 6400 ([`cell::bench_support`]).
//! - `evaluate`: one evaluation of the generalized enthalpy H and its gradient
//!   ([`sim::Enthalpy`] as a [`sim::minimize::Objective`]) of jammed packings of tetrahedra,
//!   cubes and s = 0.5 grains at N = 100, 400, 1600: ns per neighbour-list pair and per
//!   contact, the fitted exponent b of t ∝ N^b, and the speedup of each thread count over the
//!   first (rayon thread pools).
//! - `analysis`: [`analysis::synthetic::bench_analysis`] at N = 1600 on one thread, cold (in a
//!   fresh process, the random S2 baseline not yet memoised) and warm.
//! - `jam`: [`sim::protocol::jam`] of N = 100, 400 tetrahedra at p_ext = 1e-4 (and 1600 with
//!   `--full`): wall time, iterations, evaluations.
//! - `pipeline`: the orchestrator on a generated study of 8404 tiny tasks (no-op run, check,
//!   plan, per-task executor overhead, files per cache entry; `--write-only` writes the study):
//!   see [`super::bench_pipeline`].
//! - `all`: every section above but `pipeline` (and without the `--full` items).
//!
//! Timing on a shared, noisy machine: every number is a median over `--repeats` samples, the
//! variants being compared are interleaved within each repeat (so a burst of load hits all of
//! them alike), and ratios (thread speedups) are medians of per-repeat ratios. Single-thread
//! rows also report the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`, `pipeline::cputime`),
//! which other processes inflate less than wall time. Nothing here asserts on a timing: each row
//! is compared with its target and reported as met or not met.
//!
//! Dense packings for `evaluate`: one jam of N = 100 grains per shape at p_ext = 1e-4 (seed 1,
//! default options), cached as extended XYZ in `--cache` (default `$TMPDIR/jamflow-bench`);
//! N = 400 and 1600 are its 2×2×1 and 4×2×2 periodic supercells, which are jammed states too
//! (every image is force- and torque-balanced, σ_int unchanged) with the same contacts per
//! grain, so the N-scaling measures the code and not a change of structure.
//!
//! Exit codes: 0 after a completed run (targets not met are data, not failures), 1 if a
//! benchmark could not run (a library error), 2 for bad arguments.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde_json::{json, Value};

use super::BadInput;
use geom::overlap::bench_support::{sample_pairs, time_list, PairSample};
use geom::{Shape, ShapeKind};
use packing::Packing;
use pipeline::cputime::thread_cpu_seconds;
use sim::minimize::Objective;
use sim::protocol::{jam, JamSpec, RelaxOptions};
use sim::{Enthalpy, EnthalpyConfig, ExternalStress};

/// Which benchmark to run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum What {
    /// The overlap kernel per shape pair.
    Overlap,
    /// The cell-list pair search.
    Pairs,
    /// One enthalpy + gradient evaluation of jammed packings.
    Evaluate,
    /// The full analysis of a 1600-grain snapshot.
    Analysis,
    /// Full jams of tetrahedra at p_ext = 1e-4.
    Jam,
    /// The orchestrator on a generated study of thousands of tiny tasks.
    Pipeline,
    /// Every section but pipeline (without the --full items).
    All,
    /// Internal: one cold analysis timing in this fresh process, printed as JSON.
    #[value(hide = true)]
    AnalysisCold,
}

/// Arguments of `jamflow bench`.
#[derive(clap::Args)]
pub struct Args {
    /// What to benchmark.
    #[arg(value_enum)]
    pub what: What,
    /// Samples per measurement (the median is reported). Jams of N ≥ 400 run once.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Thread counts compared in `evaluate` (comma-separated; the first is the baseline).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Print the results as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Include the long items (the N = 1600 jam).
    #[arg(long)]
    pub full: bool,
    /// overlap: seeded pose pairs per class (overlapping, contact, rejected).
    #[arg(long, default_value_t = 512)]
    pub pairs: usize,
    /// overlap: minimum seconds of timing per class and repeat.
    #[arg(long, default_value_t = 0.1, value_parser = super::finite)]
    pub seconds: f64,
    /// Seed of the benchmark inputs.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory caching the jammed packings of `evaluate` (default `$TMPDIR/jamflow-bench`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// pipeline: realizations of the generated study (a multiple of 10; 7 tasks each).
    #[arg(long, default_value_t = 1200)]
    pub realizations: usize,
    /// pipeline: directory of the generated study and its caches (default
    /// `$TMPDIR/jamflow-bench-pipeline/R<realizations>`).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// pipeline: cores of the runs (`-j`).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// pipeline: reuse a complete cache instead of timing a first run from an empty one.
    #[arg(long)]
    pub keep_cache: bool,
    /// pipeline: only write the study (its directory is printed) and exit.
    #[arg(long)]
    pub write_only: bool,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg))
}

// ---------------------------------------------------------------------------------------------
// Results

/// A target a measured value is compared with.
#[derive(Clone, Copy, Debug)]
pub(super) enum Target {
    /// value ≤ bound.
    AtMost(f64),
    /// value < bound.
    Below(f64),
    /// value ≥ bound.
    AtLeast(f64),
}

impl Target {
    fn met(&self, v: f64) -> bool {
        match *self {
            Target::AtMost(b) => v <= b,
            Target::Below(b) => v < b,
            Target::AtLeast(b) => v >= b,
        }
    }
    fn text(&self) -> String {
        match *self {
            Target::AtMost(b) => format!("<= {}", num(b)),
            Target::Below(b) => format!("< {}", num(b)),
            Target::AtLeast(b) => format!(">= {}", num(b)),
        }
    }
}

/// One measured quantity.
#[derive(Clone, Debug)]
pub(super) struct Row {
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
    pub(super) fn new(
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
    pub(super) fn value(
        item: impl Into<String>,
        metric: impl Into<String>,
        v: f64,
        unit: &'static str,
    ) -> Row {
        let mut r = Row::new(item, metric, &[v], unit);
        r.min = f64::NAN;
        r
    }
    pub(super) fn target(mut self, t: Target) -> Row {
        self.target = Some(t);
        self
    }
    pub(super) fn note(mut self, n: impl Into<String>) -> Row {
        self.note = n.into();
        self
    }
    fn status(&self) -> &'static str {
        match self.target {
            None => "",
            Some(_) if !self.median.is_finite() => "n/a",
            Some(t) if t.met(self.median) => "met",
            Some(_) => "NOT MET",
        }
    }
    fn to_json(&self) -> Value {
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
pub(super) struct Section {
    pub(super) name: &'static str,
    /// What the section measured and how, one line each.
    pub(super) notes: Vec<String>,
    pub(super) rows: Vec<Row>,
    pub(super) wall_seconds: f64,
}

/// Median (mean of the two middle values for an even count); NaN for no finite value.
fn median(v: &[f64]) -> f64 {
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
fn scaling_exponent(points: &[(f64, f64)]) -> f64 {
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
fn num(v: f64) -> String {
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

// ---------------------------------------------------------------------------------------------
// Machine facts and clocks

/// The 1-, 5- and 15-minute load averages from `/proc/loadavg`.
fn load_average() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<f64> = s.split_whitespace().take(3).filter_map(|x| x.parse().ok()).collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

fn cpu_model() -> String {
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
fn git_commit() -> Option<String> {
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
fn utc_now() -> String {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    format!("{} UTC", stamp.trim_end_matches('Z').replace('T', " "))
}

fn nproc() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

fn pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building a rayon thread pool")
}

// ---------------------------------------------------------------------------------------------
// overlap

/// The kernel's speed targets (ns per overlapping pair with gradients, one thread;
/// BENCHMARKS.md, "overlap").
fn overlap_target(label: &str) -> Option<Target> {
    match label {
        "tetra-tetra" => Some(Target::AtMost(500.0)),
        "cube-cube" => Some(Target::AtMost(1500.0)),
        "s0.5-s0.5" => Some(Target::AtMost(4000.0)),
        _ => None,
    }
}

/// The kernel's speed target for rejected pairs (ns).
const REJECTION_TARGET_NS: f64 = 60.0;

fn overlap_pairs() -> anyhow::Result<Vec<(&'static str, Shape, Shape)>> {
    let oct = |s: f64| Shape::new(ShapeKind::Octahedral { s });
    Ok(vec![
        ("tetra-tetra", Shape::new(ShapeKind::Tetrahedron)?, Shape::new(ShapeKind::Tetrahedron)?),
        ("cube-cube", Shape::new(ShapeKind::Cube)?, Shape::new(ShapeKind::Cube)?),
        ("s0.5-s0.5", oct(0.5)?, oct(0.5)?),
        ("s0-s0", oct(0.0)?, oct(0.0)?),
        ("s0.25-s0.25", oct(0.25)?, oct(0.25)?),
        ("s0.75-s0.75", oct(0.75)?, oct(0.75)?),
        ("sphere-sphere", Shape::new(ShapeKind::Sphere)?, Shape::new(ShapeKind::Sphere)?),
        ("tetra-cube", Shape::new(ShapeKind::Tetrahedron)?, Shape::new(ShapeKind::Cube)?),
    ])
}

fn bench_overlap(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let pairs = overlap_pairs()?;
    let samples: Vec<PairSample> = pairs
        .iter()
        .map(|(_, sa, sb)| sample_pairs(sa, sb, a.pairs, a.seed))
        .collect::<Result<_, _>>()
        .context("sampling pose pairs")?;
    // times[pair][class] over repeats; classes: overlapping, contact, rejected.
    let mut times = vec![[Vec::new(), Vec::new(), Vec::new()]; pairs.len()];
    for _ in 0..a.repeats {
        for (k, ((_, sa, sb), s)) in pairs.iter().zip(&samples).enumerate() {
            for (c, list) in [&s.overlapping, &s.contact, &s.rejected].into_iter().enumerate() {
                times[k][c].push(time_list(sa, sb, list, a.seconds));
            }
        }
    }
    let mut rows = Vec::new();
    for (k, (label, _, _)) in pairs.iter().enumerate() {
        let s = &samples[k];
        let mut overlapping_row = Row::new(*label, "overlapping", &times[k][0], "ns")
            .note(format!("{} pairs", s.overlapping.len()));
        if let Some(t) = overlap_target(label) {
            overlapping_row = overlapping_row.target(t);
        }
        rows.push(overlapping_row);
        rows.push(
            Row::new(*label, "contact (δ < 1% reach)", &times[k][1], "ns")
                .note(format!("{} pairs", s.contact.len())),
        );
        rows.push(
            Row::new(*label, "rejected", &times[k][2], "ns")
                .target(Target::AtMost(REJECTION_TARGET_NS))
                .note(if s.rejected.is_empty() && label.starts_with("sphere") {
                    "none: a sphere is its own bounding sphere".to_string()
                } else {
                    format!("{} pairs", s.rejected.len())
                }),
        );
    }
    Ok(Section {
        name: "overlap",
        notes: vec![
            format!(
                "geom::overlap::bench_support: {} seeded pose pairs per class (seed {}), one thread; each sample is \
                 the per-chunk minimum over >= {} s of passes (bench_support::time_list); median over {} repeats, shape pairs interleaved",
                a.pairs, a.seed, a.seconds, a.repeats
            ),
            "overlapping: V > 0 with B's centroid uniform in the ball of radius R_A + R_B; contact: its shallow subset \
             (depth < 1% of R_A + R_B); rejected: bounding spheres overlap, V = 0. sN = octahedral family s = N"
                .into(),
        ],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

// ---------------------------------------------------------------------------------------------
// pairs

fn bench_pairs(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let ns = [400usize, 1600, 6400];
    // Tetrahedron-like cutoff with the engine's skin: 2 R_c + 0.4 R_c, R_c = 1.25 (unit volume).
    let (phi, tilt, cutoff) = (0.6, 0.1, 3.0);
    let loads: Vec<_> = ns
        .iter()
        .map(|&n| cell::bench_support::random_workload(n, phi, tilt, cutoff, a.seed))
        .collect();
    let mut found = vec![0usize; ns.len()];
    let mut candidates = vec![0u64; ns.len()];
    // Calls per sample so that one sample lasts about 20 ms (calibrated once, before timing).
    let reps: Vec<usize> = loads
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let t = Instant::now();
            let (np, st) = cell::bench_support::run_pair_search(w);
            found[k] = np;
            candidates[k] = st.candidates;
            ((0.02 / t.elapsed().as_secs_f64().max(1e-7)).ceil() as usize).clamp(1, 10_000)
        })
        .collect();
    let mut t = vec![Vec::new(); ns.len()];
    for _ in 0..a.repeats {
        for (k, w) in loads.iter().enumerate() {
            let s = Instant::now();
            for _ in 0..reps[k] {
                std::hint::black_box(cell::bench_support::run_pair_search(std::hint::black_box(w)));
            }
            t[k].push(s.elapsed().as_secs_f64() / reps[k] as f64);
        }
    }
    let mut rows = Vec::new();
    let mut pts = Vec::new();
    for (k, &n) in ns.iter().enumerate() {
        let us: Vec<f64> = t[k].iter().map(|v| v * 1e6).collect();
        let per_grain: Vec<f64> = t[k].iter().map(|v| v * 1e9 / n as f64).collect();
        rows.push(Row::new(format!("N={n}"), "search", &us, "us").note(format!(
            "{} pairs ({:.1}/grain), {} candidates",
            found[k],
            found[k] as f64 / n as f64,
            candidates[k]
        )));
        rows.push(Row::new(format!("N={n}"), "per grain", &per_grain, "ns"));
        pts.push((n as f64, median(&t[k])));
    }
    rows.push(
        Row::value("N=400..6400", "exponent b (t ~ N^b)", scaling_exponent(&pts), "")
            .note("no target"),
    );
    Ok(Section {
        name: "pairs",
        notes: vec![format!(
            "cell::bench_support::random_workload(N, phi = {phi}, tilt = {tilt}, cutoff = {cutoff}, seed {}): uniform \
             random grains in a sheared cell, one cell-list search per call, one thread; median over {} repeats, N interleaved",
            a.seed, a.repeats
        )],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

// ---------------------------------------------------------------------------------------------
// evaluate

/// Pressure of the benchmark packings (Y).
const P_EXT: f64 = 1e-4;

/// Target length of one `evaluate` sample (seconds, one thread).
const EVAL_SAMPLE_SECONDS: f64 = 0.5;

fn evaluate_shapes() -> [(&'static str, ShapeKind); 3] {
    [
        ("tetrahedron", ShapeKind::Tetrahedron),
        ("cube", ShapeKind::Cube),
        ("s=0.5", ShapeKind::Octahedral { s: 0.5 }),
    ]
}

fn cache_dir(a: &Args) -> PathBuf {
    a.cache.clone().unwrap_or_else(|| std::env::temp_dir().join("jamflow-bench"))
}

/// A jammed packing of `n` grains of `kind` at [`P_EXT`] from `seed`, read from the cache or
/// jammed now (default relax options) and cached. Returns the packing and whether it was jammed
/// now (and then its status and wall time).
fn jammed_base(
    dir: &Path,
    kind: ShapeKind,
    n: usize,
    seed: u64,
) -> anyhow::Result<(Packing, String)> {
    let file = dir.join(format!(
        "{}-n{n}-p{P_EXT:e}-seed{seed}-v{}.xyz",
        kind.to_string().replace(':', "_"),
        env!("CARGO_PKG_VERSION")
    ));
    if let Ok(text) = std::fs::read_to_string(&file) {
        if let Ok(p) = packing::xyz::from_xyz(&text) {
            if p.n() == n {
                return Ok((p, format!("cached {}", file.display())));
            }
        }
    }
    let spec = JamSpec { shape: kind, n, seed, p_ext: P_EXT, ..JamSpec::default() };
    let t = Instant::now();
    let j = jam(&spec, &RelaxOptions::default(), None)
        .with_context(|| format!("jamming {n} {kind} grains"))?;
    let how = format!(
        "jammed now in {:.1} s, {} ({} iterations)",
        t.elapsed().as_secs_f64(),
        j.relaxed.report.status.as_str(),
        j.relaxed.report.iterations
    );
    let p = j.relaxed.packing;
    // The cache is a convenience: a failure to write it only costs a re-jam next time.
    if std::fs::create_dir_all(dir).is_ok() {
        if let Ok(text) = packing::xyz::to_xyz(&p) {
            let _ = std::fs::write(&file, text);
        }
    }
    Ok((p, how))
}

/// The m0 × m1 × m2 periodic supercell of `p`: lattice vectors a_k → m_k a_k, grain i's copy at
/// integer offset t has fractional coordinates (s_i + t) / m (componentwise). The new cell is
/// brought to its symmetric form h~' = R (h~ diag(m)); lab-frame orientations rotate by R.
fn supercell(p: &Packing, m: [usize; 3]) -> anyhow::Result<Packing> {
    let h =
        *p.cell.h() * Matrix3::from_diagonal(&Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64));
    let (cell, r) = cell::Cell::from_lattice_vectors_with_rotation(h).context("supercell")?;
    let rot = UnitQuaternion::from_matrix(&r);
    let mut s = Vec::with_capacity(p.n() * m[0] * m[1] * m[2]);
    let mut q = Vec::with_capacity(s.capacity());
    for a in 0..m[0] {
        for b in 0..m[1] {
            for c in 0..m[2] {
                let t = Vector3::new(a as f64, b as f64, c as f64);
                for (si, qi) in p.s.iter().zip(&p.q) {
                    let w = si.map(|v| v - v.floor()) + t;
                    s.push(Vector3::new(w.x / m[0] as f64, w.y / m[1] as f64, w.z / m[2] as f64));
                    q.push(rot * qi);
                }
            }
        }
    }
    let mut out = Packing::new(p.shape.clone(), cell, s, q)?;
    out.y = p.y;
    out.vp = p.vp;
    out.meta = p.meta.clone();
    Ok(out)
}

/// One timed evaluation setup: the enthalpy at a fixed state, its neighbour list built.
struct EvalCase {
    label: String,
    shape: &'static str,
    n: usize,
    obj: Enthalpy,
    x: Vec<f64>,
    g: Vec<f64>,
    nl_pairs: usize,
    contacts: usize,
    /// Evaluations per sample (about 50 ms of one thread each).
    reps: usize,
}

fn bench_evaluate(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let dir = cache_dir(a);
    let threads = &a.threads;
    let pools: Vec<rayon::ThreadPool> =
        threads.iter().map(|&t| pool(t)).collect::<anyhow::Result<_>>()?;
    let mut notes = vec![
        format!(
            "sim::Enthalpy::eval (H and its full gradient: positions, rotations, 6 metric entries; neighbour list \
             built beforehand, so each call is the list's skin check + packing::evaluate_pairs + the gradient assembly) \
             at p_ext = {P_EXT:e}, variable cell; median over {} repeats, shapes, N and thread counts interleaved",
            a.repeats
        ),
        format!(
            "packings: one jam of N = 100 per shape (seed {}, default options) cached in {}; N = 400 and 1600 are its \
             2x2x1 and 4x2x2 periodic supercells (jammed too, same contacts per grain)",
            a.seed,
            dir.display()
        ),
    ];
    let mut cases = Vec::new();
    for (shape, kind) in evaluate_shapes() {
        let (base, how) = jammed_base(&dir, kind, 100, a.seed)?;
        notes.push(format!("{shape} N=100: {how}, phi = {:.4}", base.phi()));
        for (n, m) in [(100usize, [1, 1, 1]), (400, [2, 2, 1]), (1600, [4, 2, 2])] {
            let p = if m == [1, 1, 1] { base.clone() } else { supercell(&base, m)? };
            debug_assert_eq!(p.n(), n);
            let rc = p.shape.circumradius();
            let config = EnthalpyConfig::default();
            let nl = cell::NeighborList::build(&p.cell, &p.s, 2.0 * rc, config.skin_factor * rc)
                .context("neighbour list")?;
            let mut obj = Enthalpy::new(p, ExternalStress::hydrostatic(P_EXT), config)?;
            let x = obj.initial_x();
            let mut g = vec![0.0; x.len()];
            let h = obj.eval(&x, &mut g);
            if !h.is_finite() {
                anyhow::bail!("{shape} N={n}: non-finite enthalpy ({:?})", obj.last_error());
            }
            let contacts = obj.evaluation().map_or(0, |e| e.n_contacts);
            // Warm up once, then size each sample to about EVAL_SAMPLE_SECONDS on one thread:
            // a sample of a few evaluations is dominated by scheduler noise on a shared machine.
            pools[0].install(|| obj.eval(&x, &mut g));
            let t = Instant::now();
            pools[0].install(|| obj.eval(&x, &mut g));
            let reps = ((EVAL_SAMPLE_SECONDS / t.elapsed().as_secs_f64().max(1e-7)).ceil()
                as usize)
                .clamp(1, 10_000);
            cases.push(EvalCase {
                label: format!("{shape} N={n}"),
                shape,
                n,
                obj,
                x,
                g,
                nl_pairs: nl.pairs().len(),
                contacts,
                reps,
            });
        }
    }
    // wall[case][thread] and cpu[case] (first thread count only) per repeat; values at each
    // thread count, to check that they agree bit for bit.
    let mut wall = vec![vec![Vec::new(); threads.len()]; cases.len()];
    let mut cpu = vec![Vec::new(); cases.len()];
    let mut identical = vec![true; cases.len()];
    for rep in 0..a.repeats {
        for (k, c) in cases.iter_mut().enumerate() {
            let mut first = None;
            // Alternate the order of the thread counts between repeats.
            let order: Vec<usize> = if rep % 2 == 0 {
                (0..threads.len()).collect()
            } else {
                (0..threads.len()).rev().collect()
            };
            for &ti in &order {
                let (obj, x, g, reps) = (&mut c.obj, &c.x, &mut c.g, c.reps);
                let (w, cpu_t, h) = pools[ti].install(|| {
                    let c0 = thread_cpu_seconds();
                    let s = Instant::now();
                    let mut h = 0.0;
                    for _ in 0..reps {
                        h = obj.eval(std::hint::black_box(x), g);
                    }
                    let w = s.elapsed().as_secs_f64() / reps as f64;
                    let cpu_t = match (c0, thread_cpu_seconds()) {
                        (Some(a), Some(b)) => (b - a) / reps as f64,
                        _ => f64::NAN,
                    };
                    (w, cpu_t, h)
                });
                wall[k][ti].push(w);
                if ti == 0 {
                    cpu[k].push(cpu_t);
                }
                match first {
                    None => first = Some(h.to_bits()),
                    Some(b) => identical[k] &= b == h.to_bits(),
                }
            }
        }
    }
    let mut rows = Vec::new();
    let t1 = threads[0];
    for (k, c) in cases.iter().enumerate() {
        let ms: Vec<f64> = wall[k][0].iter().map(|v| v * 1e3).collect();
        let per_pair: Vec<f64> =
            wall[k][0].iter().map(|v| v * 1e9 / c.nl_pairs.max(1) as f64).collect();
        let per_contact: Vec<f64> =
            wall[k][0].iter().map(|v| v * 1e9 / c.contacts.max(1) as f64).collect();
        let cpu_ms: Vec<f64> = cpu[k].iter().map(|v| v * 1e3).collect();
        rows.push(Row::new(&c.label, format!("eval, {t1} thread(s)"), &ms, "ms").note(format!(
            "{} list pairs, {} contacts, {} evals/sample",
            c.nl_pairs, c.contacts, c.reps
        )));
        rows.push(
            Row::new(&c.label, "CPU time (1st thread count)", &cpu_ms, "ms")
                .note("CLOCK_THREAD_CPUTIME_ID"),
        );
        let cpu_pair: Vec<f64> =
            cpu[k].iter().map(|v| v * 1e9 / c.nl_pairs.max(1) as f64).collect();
        let cpu_contact: Vec<f64> =
            cpu[k].iter().map(|v| v * 1e9 / c.contacts.max(1) as f64).collect();
        rows.push(Row::new(&c.label, "per list pair", &per_pair, "ns"));
        rows.push(Row::new(&c.label, "per list pair, CPU", &cpu_pair, "ns"));
        rows.push(Row::new(&c.label, "per contact", &per_contact, "ns"));
        rows.push(Row::new(&c.label, "per contact, CPU", &cpu_contact, "ns"));
        for ti in 1..threads.len() {
            let sp: Vec<f64> = wall[k][0].iter().zip(&wall[k][ti]).map(|(a, b)| a / b).collect();
            let mut r =
                Row::new(&c.label, format!("speedup {} vs {} threads", threads[ti], t1), &sp, "x")
                    .note(if identical[k] {
                        "H bit-identical across thread counts"
                    } else {
                        "H DIFFERS across thread counts"
                    });
            if t1 == 1 && threads[ti] == 2 {
                r = r.target(Target::AtLeast(1.7));
            }
            rows.push(r);
        }
    }
    for (shape, _) in evaluate_shapes() {
        let pts = |times: &Vec<Vec<f64>>| -> Vec<(f64, f64)> {
            cases
                .iter()
                .zip(times)
                .filter(|(c, _)| c.shape == shape)
                .map(|(c, t)| (c.n as f64, median(t)))
                .collect()
        };
        let wall1: Vec<Vec<f64>> = wall.iter().map(|w| w[0].clone()).collect();
        rows.push(
            Row::value(
                format!("{shape} N=100..1600"),
                format!("exponent b (t ~ N^b), {t1} thread(s)"),
                scaling_exponent(&pts(&wall1)),
                "",
            )
            .target(Target::AtMost(1.1)),
        );
        rows.push(
            Row::value(
                format!("{shape} N=100..1600"),
                "exponent b from CPU time",
                scaling_exponent(&pts(&cpu)),
                "",
            )
            .target(Target::AtMost(1.1)),
        );
    }
    notes.push(format!(
        "load average during this section: see the machine facts; nproc = {}",
        nproc()
    ));
    Ok(Section { name: "evaluate", notes, rows, wall_seconds: t0.elapsed().as_secs_f64() })
}

// ---------------------------------------------------------------------------------------------
// analysis

/// N of the analysis benchmark (the paper's largest systems).
const ANALYSIS_N: usize = 1600;

/// One timing of the analysis on a one-thread pool: (wall seconds, thread CPU seconds).
fn analysis_once(seed: u64) -> anyhow::Result<(f64, f64)> {
    let p = pool(1)?;
    p.install(|| {
        let c0 = thread_cpu_seconds();
        let (wall, res) = analysis::synthetic::bench_analysis(ANALYSIS_N, seed);
        let cpu = match (c0, thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        res.map_err(|e| anyhow::anyhow!("analysis failed: {e}"))?;
        Ok((wall, cpu))
    })
}

fn bench_analysis(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let exe = std::env::current_exe().context("locating the jamflow executable")?;
    let (mut cold, mut cold_cpu, mut warm, mut warm_cpu) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Warm the baseline memo of this process once before the warm samples.
    analysis_once(a.seed)?;
    for _ in 0..a.repeats {
        // Cold: a fresh process, so nothing is memoised yet.
        let out = std::process::Command::new(&exe)
            .args(["bench", "analysis-cold", "--seed", &a.seed.to_string()])
            .output()
            .context("running the cold analysis probe")?;
        if !out.status.success() {
            anyhow::bail!("cold analysis probe failed: {}", String::from_utf8_lossy(&out.stderr));
        }
        let v: Value =
            serde_json::from_slice(&out.stdout).context("reading the cold analysis probe")?;
        cold.push(v["wall_seconds"].as_f64().unwrap_or(f64::NAN));
        cold_cpu.push(v["cpu_seconds"].as_f64().unwrap_or(f64::NAN));
        let (w, c) = analysis_once(a.seed)?;
        warm.push(w);
        warm_cpu.push(c);
    }
    let rows = vec![
        Row::new("N=1600 cubes", "cold, wall", &cold, "s").target(Target::Below(1.0)),
        Row::new("N=1600 cubes", "cold, CPU", &cold_cpu, "s"),
        Row::new("N=1600 cubes", "warm, wall", &warm, "s").target(Target::Below(1.0)),
        Row::new("N=1600 cubes", "warm, CPU", &warm_cpu, "s"),
    ];
    Ok(Section {
        name: "analysis",
        notes: vec![format!(
            "analysis::synthetic::bench_analysis({ANALYSIS_N}, seed {}) on a one-thread pool: cold = in a fresh process \
             (includes the random S2 baseline), warm = baseline memoised; cold and warm samples alternate; median over {} repeats",
            a.seed, a.repeats
        )],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

// ---------------------------------------------------------------------------------------------
// jam

fn bench_jam(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let mut ns = vec![100usize, 400];
    if a.full {
        ns.push(1600);
    }
    let mut rows = Vec::new();
    for &n in &ns {
        let runs = if n <= 100 { a.repeats.clamp(1, 3) } else { 1 };
        let spec = JamSpec {
            shape: ShapeKind::Tetrahedron,
            n,
            seed: a.seed,
            p_ext: P_EXT,
            ..JamSpec::default()
        };
        let (mut wall, mut cpu) = (Vec::new(), Vec::new());
        let mut last = None;
        for _ in 0..runs {
            let s = Instant::now();
            let j = jam(&spec, &RelaxOptions::default(), None)
                .with_context(|| format!("jamming {n} tetrahedra"))?;
            wall.push(s.elapsed().as_secs_f64());
            let pre = j.precompression.as_ref().and_then(|r| r.cpu_seconds).unwrap_or(0.0);
            cpu.push(j.relaxed.report.cpu_seconds.map_or(f64::NAN, |c| c + pre));
            last = Some(j);
        }
        let j = last.expect("at least one run");
        let r = &j.relaxed.report;
        let pre_it = j.precompression.as_ref().map_or(0, |p| p.iterations);
        let mut w = Row::new(format!("N={n} tetrahedra"), "jam, wall", &wall, "s").note(format!(
            "{}, phi = {:.4}, Z = {:.2}",
            r.status.as_str(),
            j.relaxed.summary.phi,
            j.relaxed.summary.z
        ));
        if n == 1600 {
            w = w.target(Target::Below(300.0));
        }
        rows.push(w);
        rows.push(Row::new(format!("N={n} tetrahedra"), "jam, CPU (all threads)", &cpu, "s"));
        rows.push(
            Row::value(format!("N={n} tetrahedra"), "iterations", r.iterations as f64, "")
                .note(format!("+ {pre_it} precompression; {} evaluations", r.evaluations)),
        );
    }
    if !a.full {
        rows.push(
            Row::value("N=1600 tetrahedra", "jam, wall", f64::NAN, "s")
                .target(Target::Below(300.0))
                .note("not run: needs --full"),
        );
    }
    Ok(Section {
        name: "jam",
        notes: vec![format!(
            "sim::protocol::jam: tetrahedra, seed {}, p_ext = {P_EXT:e}, default options (preconditioned L-BFGS, \
             residuals <= 1e-3, variable cell, fixed-shape precompression to 0.1 p_ext), rayon's global pool ({} threads); \
             N = 100 median over min(repeats, 3) runs, larger N one run",
            a.seed,
            rayon::current_num_threads()
        )],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

// ---------------------------------------------------------------------------------------------
// Output

fn machine_json(load_start: Option<[f64; 3]>, load_end: Option<[f64; 3]>, date: &str) -> Value {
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

fn fmt_load(l: Option<[f64; 3]>) -> String {
    l.map_or("unknown".into(), |l| format!("{:.2} {:.2} {:.2}", l[0], l[1], l[2]))
}

fn print_table(machine: &Value, sections: &[Section]) {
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

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    if args.repeats == 0 {
        return Err(bad("--repeats must be at least 1".into()));
    }
    if args.threads.is_empty() || args.threads.contains(&0) {
        return Err(bad("--threads must be a list of positive thread counts, e.g. 1,2".into()));
    }
    if args.pairs == 0 {
        return Err(bad("--pairs must be at least 1".into()));
    }
    if !(args.seconds.is_finite() && args.seconds >= 0.0) {
        return Err(bad(format!("--seconds = {} must be finite and >= 0", args.seconds)));
    }
    if args.what == What::Pipeline
        && (args.realizations == 0 || !args.realizations.is_multiple_of(10))
    {
        return Err(bad(format!(
            "--realizations {}: expected a positive multiple of 10 (5 sizes x 2 cells x seeds)",
            args.realizations
        )));
    }
    if args.jobs == 0 || args.jobs > pipeline::cli::MAX_JOBS {
        return Err(bad(format!(
            "--jobs {}: expected 1 to {}",
            args.jobs,
            pipeline::cli::MAX_JOBS
        )));
    }
    if args.what == What::Pipeline && args.write_only {
        let dir = super::bench_pipeline::bench_dir(&args);
        super::bench_pipeline::write_study(&dir, args.realizations)?;
        println!("{}", dir.join("pipeline.yaml").display());
        return Ok(0);
    }
    if args.what == What::AnalysisCold {
        let (wall, cpu) = analysis_once(args.seed)?;
        println!(
            "{}",
            json!({ "wall_seconds": wall, "cpu_seconds": if cpu.is_finite() { json!(cpu) } else { Value::Null } })
        );
        return Ok(0);
    }
    let date = utc_now();
    let load_start = load_average();
    let which: Vec<What> = match args.what {
        What::All => vec![What::Overlap, What::Pairs, What::Evaluate, What::Analysis, What::Jam],
        w => vec![w],
    };
    let mut sections = Vec::new();
    for w in which {
        let s = match w {
            What::Overlap => bench_overlap(&args),
            What::Pairs => bench_pairs(&args),
            What::Evaluate => bench_evaluate(&args),
            What::Analysis => bench_analysis(&args),
            What::Jam => bench_jam(&args),
            What::Pipeline => super::bench_pipeline::bench_pipeline(&args),
            What::All | What::AnalysisCold => unreachable!("expanded above"),
        }?;
        if !args.json {
            eprintln!(
                "bench: {} done in {:.1} s (load {})",
                s.name,
                s.wall_seconds,
                fmt_load(load_average())
            );
        }
        sections.push(s);
    }
    let machine = machine_json(load_start, load_average(), &date);
    if args.json {
        let secs: serde_json::Map<String, Value> = sections
            .iter()
            .map(|s| {
                (
                    s.name.to_string(),
                    json!({
                        "notes": s.notes,
                        "wall_seconds": s.wall_seconds,
                        "rows": s.rows.iter().map(Row::to_json).collect::<Vec<_>>(),
                    }),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "schema": "jamflow.bench/1",
                "machine": machine,
                "args": { "repeats": args.repeats, "threads": args.threads, "full": args.full, "pairs": args.pairs,
                          "seconds": args.seconds, "seed": args.seed, "realizations": args.realizations, "jobs": args.jobs },
                "sections": secs,
            }))?
        );
    } else {
        print_table(&machine, &sections);
    }
    Ok(0)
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

    #[test]
    fn supercell_preserves_the_evaluation_per_grain() {
        // A small random (overlapping) packing: the supercell's energy and stress are the
        // base's energy times the copy count and the same stress, contacts scale likewise.
        let shape = Shape::new(ShapeKind::Cube).unwrap();
        let l = 3.2;
        let cell =
            cell::Cell::from_lattice_vectors(Matrix3::new(l, 0.3, 0.0, 0.0, l, 0.2, 0.0, 0.0, l))
                .unwrap();
        let s: Vec<Vector3<f64>> = (0..8)
            .map(|i| {
                Vector3::new(0.13 * i as f64, (0.37 * i as f64) % 1.0, (0.61 * i as f64) % 1.0)
            })
            .collect();
        let q: Vec<UnitQuaternion<f64>> = (0..8)
            .map(|i| {
                UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2 * i as f64, 0.1 * i as f64))
            })
            .collect();
        let p = Packing::new(shape, cell, s, q).unwrap();
        let e0 = packing::evaluate(&p).unwrap();
        assert!(e0.n_contacts > 0);
        let big = supercell(&p, [2, 1, 3]).unwrap();
        assert_eq!(big.n(), 48);
        let e1 = packing::evaluate(&big).unwrap();
        assert_eq!(e1.n_contacts, 6 * e0.n_contacts);
        assert!((e1.energy - 6.0 * e0.energy).abs() < 1e-9 * e0.energy.abs().max(1e-300));
        assert!((e1.p_int - e0.p_int).abs() < 1e-9 * e0.p_int.abs());
        assert!((big.cell.volume() - 6.0 * p.cell.volume()).abs() < 1e-9 * big.cell.volume());
    }
}
