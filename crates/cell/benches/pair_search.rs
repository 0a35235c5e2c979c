//! Pair search at N = 1600: jammed density (phi = 0.6) and the dilute start of a jam
//! (phi = 0.001), cutoff 2.5 (2 x circumradius of a unit tetrahedron), cell tilted by 35°;
//! plus a neighbour-list rebuild test.

use cell::bench_support::{random_workload, run_pair_search};
use cell::NeighborList;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for &(n, phi) in &[(1600usize, 0.6f64), (1600, 0.001), (6400, 0.6)] {
        let w = random_workload(n, phi, 0.7, 2.5, 1);
        c.bench_function(&format!("pairs_within N={n} phi={phi}"), |b| {
            b.iter(|| black_box(run_pair_search(black_box(&w))))
        });
    }
    let w = random_workload(1600, 0.6, 0.7, 2.0, 1);
    let nl = NeighborList::build(&w.cell, &w.frac, 2.0, 0.5).unwrap();
    c.bench_function("needs_rebuild N=1600", |b| {
        b.iter(|| black_box(nl.needs_rebuild(&w.cell, &w.frac)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
