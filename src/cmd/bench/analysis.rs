//! `jamflow bench analysis`: the full analysis of an N = 1600 snapshot, cold and warm.

use std::time::Instant;

use anyhow::Context;
use serde_json::Value;

use pipeline::cputime::thread_cpu_seconds;

use super::harness::{pool, Row, Section, Target};
use super::Args;

/// N of the analysis benchmark (the paper's largest systems).
const ANALYSIS_N: usize = 1600;

/// One timing of the analysis on a one-thread pool: (wall seconds, thread CPU seconds).
pub(super) fn analysis_once(seed: u64) -> anyhow::Result<(f64, f64)> {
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

pub(super) fn bench_analysis(a: &Args) -> anyhow::Result<Section> {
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
