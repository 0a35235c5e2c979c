//! `jamflow bench pairs`: the cell-list pair search at N = 400, 1600, 6400.

use std::time::Instant;

use super::harness::{median, scaling_exponent, Row, Section};
use super::Args;

pub(super) fn bench_pairs(a: &Args) -> anyhow::Result<Section> {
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
