//! Criterion benchmark of the overlap kernel: per shape pair, ns per call on overlapping pairs
//! (volume and all gradients), on shallow contacts, and on rejected pairs (bounding spheres
//! overlap, grains do not). One thread; the pose sets are those of
//! `geom::overlap::bench_support::sample_pairs` (seeded). Run: `cargo bench -p geom`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use geom::overlap::bench_support::sample_pairs;
use geom::{overlap, Pose, Shape, ShapeKind};

fn shapes() -> Vec<(&'static str, Shape, Shape)> {
    let k = |kind| Shape::new(kind).expect("shape");
    let oct = |s| ShapeKind::Octahedral { s };
    vec![
        ("tetra", k(ShapeKind::Tetrahedron), k(ShapeKind::Tetrahedron)),
        ("cube", k(ShapeKind::Cube), k(ShapeKind::Cube)),
        ("oct0", k(oct(0.0)), k(oct(0.0))),
        ("oct0.25", k(oct(0.25)), k(oct(0.25))),
        ("oct0.5", k(oct(0.5)), k(oct(0.5))),
        ("oct0.75", k(oct(0.75)), k(oct(0.75))),
        ("sphere", k(ShapeKind::Sphere), k(ShapeKind::Sphere)),
        ("tetra-cube", k(ShapeKind::Tetrahedron), k(ShapeKind::Cube)),
    ]
}

fn cycle(c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, id: String, a: &Shape, b: &Shape, pairs: &[(Pose, Pose)]) {
    if pairs.is_empty() {
        return;
    }
    let mut k = 0usize;
    c.bench_function(id, |bch| {
        bch.iter(|| {
            k += 1;
            if k == pairs.len() {
                k = 0;
            }
            let (pa, pb) = &pairs[k];
            black_box(overlap(black_box(a), pa, black_box(b), pb))
        })
    });
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("overlap");
    g.warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(1)).sample_size(30);
    for (name, a, b) in shapes() {
        let s = sample_pairs(&a, &b, 2000, 0xBE7C).expect("sample");
        cycle(&mut g, format!("{name}/overlapping"), &a, &b, &s.overlapping);
        cycle(&mut g, format!("{name}/contact"), &a, &b, &s.contact);
        cycle(&mut g, format!("{name}/rejected"), &a, &b, &s.rejected);
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
