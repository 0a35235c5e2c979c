//! Timing probe (ignored by default): `cargo test --release -p geom --test overlap timing --
//! --ignored --nocapture` prints ns per call for every shape pair, measured side by side.

use geom::overlap::bench_support::time_pairs;
use geom::{Shape, ShapeKind};

#[test]
#[ignore]
fn timing() {
    let secs: f64 = std::env::var("TIMING_SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let k = |kind| Shape::new(kind).unwrap();
    let oct = |s| ShapeKind::Octahedral { s };
    for (name, kind) in [
        ("tetra", ShapeKind::Tetrahedron),
        ("cube", ShapeKind::Cube),
        ("oct0", oct(0.0)),
        ("oct0.25", oct(0.25)),
        ("oct0.5", oct(0.5)),
        ("oct0.75", oct(0.75)),
        ("sphere", ShapeKind::Sphere),
    ] {
        let a = k(kind);
        let t = time_pairs(&a, &a, 1000, 0xBE7C, secs).unwrap();
        eprintln!(
            "{name:8} overlapping {:8.0} ns  contact {:8.0} ns  rejected {:6.0} ns",
            t.overlapping_ns, t.contact_ns, t.rejected_ns
        );
    }
}

/// Fixed-work probe for instruction counting (`valgrind --tool=callgrind`): PROBE_SHAPE
/// (tetra, cube, oct<s>), PROBE_CLASS (overlapping, contact, rejected), PROBE_CALLS.
#[test]
#[ignore]
fn probe() {
    use geom::overlap::bench_support::sample_pairs;
    let shape = std::env::var("PROBE_SHAPE").unwrap_or_else(|_| "cube".into());
    let class = std::env::var("PROBE_CLASS").unwrap_or_else(|_| "overlapping".into());
    let calls: usize = std::env::var("PROBE_CALLS").ok().and_then(|s| s.parse().ok()).unwrap_or(10000);
    let kind = match shape.as_str() {
        "tetra" => ShapeKind::Tetrahedron,
        "cube" => ShapeKind::Cube,
        s => ShapeKind::Octahedral { s: s.trim_start_matches("oct").parse().unwrap() },
    };
    let a = Shape::new(kind).unwrap();
    let s = sample_pairs(&a, &a, 500, 0xBE7C).unwrap();
    let pairs = match class.as_str() {
        "overlapping" => &s.overlapping,
        "contact" => &s.contact,
        _ => &s.rejected,
    };
    let mut acc = 0.0;
    for k in 0..calls {
        let (pa, pb) = &pairs[k % pairs.len()];
        if let Some(o) = geom::overlap(&a, pa, &a, pb).unwrap() {
            acc += o.volume;
        }
    }
    eprintln!("probe {shape} {class}: {calls} calls, sum V {acc}");
}

/// How many rejected pairs of the timing sample a face plane separates (the rest need the
/// full clipping to find V = 0).
#[test]
#[ignore]
fn rejection_kinds() {
    use geom::overlap::bench_support::sample_pairs;
    use geom::Body;
    let oct = |s| ShapeKind::Octahedral { s };
    for kind in [ShapeKind::Tetrahedron, ShapeKind::Cube, oct(0.0), oct(0.25), oct(0.5), oct(0.75)] {
        let a = Shape::new(kind).unwrap();
        let Body::Polyhedron(p) = &a.body else { unreachable!() };
        let s = sample_pairs(&a, &a, 1000, 0xBE7C).unwrap();
        let sep = |pa: &geom::Pose, pb: &geom::Pose| {
            p.planes.iter().any(|pl| {
                let n = pa.q * pl.n;
                p.vertices.iter().all(|v| n.dot(&(pb.r + pb.q * v - pa.r)) > pl.d)
            })
        };
        let face = s.rejected.iter().filter(|(pa, pb)| sep(pa, pb) || sep(pb, pa)).count();
        eprintln!("{kind:?}: {face} of {} rejected pairs separated by a face plane", s.rejected.len());
    }
}
