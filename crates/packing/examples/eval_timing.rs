//! How much `packing::evaluate` costs beyond the overlap kernel itself.
//!
//! Run: `cargo run --release -p packing --example eval_timing [N] [threads]`
//!
//! N random tetrahedra at φ = 0.3 in a cubic cell (seeded ChaCha8); times (a) the pair search,
//! (b) the kernel alone over the candidate pairs, serially, (c) `evaluate_pairs` on a pool of
//! the given number of threads, each the best of 25 runs, (b) and (c) interleaved (the minimum is robust to a loaded machine).

use std::time::Instant;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn best_of<T>(mut f: impl FnMut() -> T, runs: usize) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.unwrap())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
    let threads: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(1);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let l = (n as f64 / 0.3).cbrt();
    let s: Vec<Vector3<f64>> = (0..n).map(|_| Vector3::new(rng.random(), rng.random(), rng.random())).collect();
    let q: Vec<UnitQuaternion<f64>> = (0..n)
        .map(|_| UnitQuaternion::new_normalize(Quaternion::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5)))
        .collect();
    let shape = geom::Shape::new(geom::ShapeKind::Tetrahedron).unwrap();
    let p = packing::Packing::new(shape, cell::Cell::cubic(l), s, q).unwrap();

    let (t_pairs, pairs) = best_of(|| packing::candidate_pairs(&p).unwrap(), 25);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let kernel = || {
        let mut hits = 0usize;
        for pr in &pairs {
            let (i, j) = (pr.i as usize, pr.j as usize);
            let ra = p.cell.to_cartesian(&p.s[i]);
            let rb = ra + pr.separation(&p.cell, &p.s);
            let o = geom::overlap(&p.shape, &geom::Pose::new(ra, p.q[i]), &p.shape, &geom::Pose::new(rb, p.q[j]));
            // black_box: keep the optimizer from dropping the unused gradients.
            hits += std::hint::black_box(o.unwrap()).is_some() as usize;
        }
        hits
    };
    let eval = || pool.install(|| packing::evaluate_pairs(&p, &pairs).unwrap());
    // Interleaved, so that both see the same load.
    let (mut t_kernel, mut t_eval) = (f64::INFINITY, f64::INFINITY);
    let (mut hits, mut ev) = (0, None);
    for _ in 0..25 {
        // In the pool too: a pool's worker thread and the main thread see different loads.
        let (t, h) = best_of(|| pool.install(kernel), 1);
        t_kernel = t_kernel.min(t);
        hits = h;
        let (t, e) = best_of(eval, 1);
        t_eval = t_eval.min(t);
        ev = Some(e);
    }
    let ev = ev.unwrap();
    assert_eq!(ev.n_contacts, hits);
    println!(
        "N = {n}, {} candidate pairs, {} contacts\npair search {:.3} ms\nkernel alone (1 thread) {:.3} ms = {:.0} ns/pair\nevaluate_pairs ({threads} threads) {:.3} ms = {:.0} ns/pair",
        pairs.len(),
        hits,
        t_pairs * 1e3,
        t_kernel * 1e3,
        t_kernel * 1e9 / pairs.len() as f64,
        t_eval * 1e3,
        t_eval * 1e9 / pairs.len() as f64
    );
}
