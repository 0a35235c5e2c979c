//! The overlap kernel on the pairs of a real packing, split by class, for instruction counts
//! and timing: `contact_calls FILE.xyz [CLASS CALLS]`.
//!
//! Without CLASS it prints the pair counts (within 2 R_c, overlapping, rejected) and the best
//! ns per call of each class. With CLASS (`contacts` or `rejected`) and CALLS it runs the kernel
//! CALLS times over that class in the non-inlined `contact_loop`, so that
//! `valgrind --tool=callgrind --toggle-collect='*contact_loop*'` counts only kernel work.
//! Why: the bench's random overlapping pairs (`geom::overlap::bench_support`) are not the
//! contacts of a jammed packing (near-parallel faces, shallow vertex contacts), and the
//! jam's time is spent on the latter.

use std::hint::black_box;
use std::time::Instant;

use geom::{Pose, Shape};

/// `println!` that ends the program quietly when stdout is closed (e.g. piped into `head`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

#[inline(never)]
fn contact_loop(s: &Shape, pairs: &[(Pose, Pose)], calls: usize) -> (f64, usize) {
    let mut acc = 0.0;
    let mut hits = 0;
    for k in 0..calls {
        let (pa, pb) = &pairs[k % pairs.len()];
        if let Some(o) = geom::overlap(black_box(s), black_box(pa), black_box(s), black_box(pb)).expect("pair") {
            acc += o.volume + o.dv_dr_a.x + o.dv_dtheta_a.y + o.dv_dtheta_b.z;
            hits += 1;
        }
    }
    (acc, hits)
}

/// Best-of-chunks ns per call over `pairs` (chunks of one pass each, ~0.5 s in all).
fn best_ns(s: &Shape, pairs: &[(Pose, Pose)]) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    let t0 = Instant::now();
    let mut best = f64::INFINITY;
    while t0.elapsed().as_secs_f64() < 0.5 {
        let t = Instant::now();
        black_box(contact_loop(s, pairs, pairs.len()));
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / pairs.len() as f64);
    }
    best
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[1]).expect("read the packing");
    let p = packing::xyz::from_xyz(&text).expect("parse the packing");
    let pairs = packing::candidate_pairs(&p).expect("pairs");
    let h = p.cell.h();
    let (mut contacts, mut rejected) = (Vec::new(), Vec::new());
    for pr in &pairs {
        let d = h * pr.fractional_separation(&p.s);
        let ri = h * p.s[pr.i as usize];
        let pa = Pose::new(ri, p.q[pr.i as usize]);
        let pb = Pose::new(ri + d, p.q[pr.j as usize]);
        match geom::overlap(&p.shape, &pa, &p.shape, &pb).expect("pair") {
            Some(_) => contacts.push((pa, pb)),
            None => rejected.push((pa, pb)),
        }
    }
    match a.get(2).map(String::as_str) {
        None => {
            out!("{}: N {} pairs within 2 R_c {} contacts {} rejected {}", a[1], p.n(), pairs.len(), contacts.len(), rejected.len());
            out!("best ns per call: contacts {:.0}  rejected {:.0}", best_ns(&p.shape, &contacts), best_ns(&p.shape, &rejected));
        }
        Some(class) => {
            let calls: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(10_000);
            let set = if class == "contacts" { &contacts } else { &rejected };
            let (acc, hits) = contact_loop(&p.shape, set, calls);
            out!("{class}: {calls} calls, {hits} overlapping, checksum {acc:e}");
        }
    }
}
