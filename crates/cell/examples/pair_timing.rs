//! Wall and CPU time of the pair search (CPU from /proc/self/stat, Linux only: the machine is shared).
use cell::bench_support::{random_workload, run_pair_search};

fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = after
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(0.0))
        .collect();
    // fields 14 and 15 (utime, stime) are at 11, 12 after the ')' split; clock ticks of 10 ms
    (f.get(11).copied().unwrap_or(0.0) + f.get(12).copied().unwrap_or(0.0)) / 100.0
}

fn main() {
    for &(n, phi) in &[(1600usize, 0.6f64), (1600, 0.001), (6400, 0.6)] {
        let w = random_workload(n, phi, 0.7, 2.5, 1);
        let reps = 100;
        let (t, c) = (std::time::Instant::now(), cpu_seconds());
        let mut r = (0, Default::default());
        for _ in 0..reps {
            r = run_pair_search(&w);
        }
        let cpu = (cpu_seconds() - c) / reps as f64;
        println!(
            "N {n} phi {phi}: wall {:?}, cpu {:.3} ms per search, pairs {}, {:?}",
            t.elapsed() / reps,
            cpu * 1e3,
            r.0,
            r.1
        );
    }
}
