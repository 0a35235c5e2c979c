//! Fixed-work driver of the overlap kernel for instruction counting and timing.
//!
//! `kernel_calls SHAPE CLASS CALLS` runs [`geom::overlap`] CALLS times over the seeded sample of
//! `bench_support::sample_pairs` (500 pairs per class) inside the non-inlined function
//! `kernel_loop`, so that `valgrind --tool=callgrind --toggle-collect='*kernel_loop*'` counts
//! only kernel work: instructions per call = collected Ir / CALLS.
//! SHAPE: tetra, cube, oct<s> (e.g. oct0.5); CLASS: overlapping, contact, rejected.
//! `kernel_calls time [SECONDS]` prints `time_pairs` (best-of-chunks ns per call) for every
//! same-shape pair and for tetrahedron–cube.

use std::hint::black_box;

use geom::overlap::bench_support::{sample_pairs, time_pairs};
use geom::{Pose, Shape, ShapeKind};

fn kind(name: &str) -> ShapeKind {
    match name {
        "tetra" => ShapeKind::Tetrahedron,
        "cube" => ShapeKind::Cube,
        "sphere" => ShapeKind::Sphere,
        s => ShapeKind::Octahedral { s: s.trim_start_matches("oct").parse().expect("shape: tetra, cube, sphere, oct<s>") },
    }
}

#[inline(never)]
fn kernel_loop(a: &Shape, pairs: &[(Pose, Pose)], calls: usize) -> (f64, usize) {
    let mut acc = 0.0;
    let mut hits = 0;
    for k in 0..calls {
        let (pa, pb) = &pairs[k % pairs.len()];
        if let Some(o) = geom::overlap(black_box(a), black_box(pa), black_box(a), black_box(pb)).expect("pair") {
            acc += o.volume + o.dv_dr_a.x + o.dv_dtheta_a.y + o.dv_dtheta_b.z;
            hits += 1;
        }
    }
    (acc, hits)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("time") {
        let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.5);
        for name in ["tetra", "cube", "oct0", "oct0.25", "oct0.5", "oct0.75", "sphere", "tetra-cube"] {
            let (na, nb) = name.split_once('-').unwrap_or((name, name));
            let a = Shape::new(kind(na)).expect("shape");
            let b = Shape::new(kind(nb)).expect("shape");
            let t = time_pairs(&a, &b, 1000, 0xBE7C, secs).expect("timing");
            println!(
                "{name:8} overlapping {:7.0} ns  contact {:7.0} ns  rejected {:5.0} ns",
                t.overlapping_ns, t.contact_ns, t.rejected_ns
            );
        }
        return;
    }
    if args.get(1).map(String::as_str) == Some("classify") {
        classify();
        return;
    }
    let shape = args.get(1).map(String::as_str).unwrap_or("cube");
    let class = args.get(2).map(String::as_str).unwrap_or("overlapping");
    let calls: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let a = Shape::new(kind(shape)).expect("shape");
    let s = sample_pairs(&a, &a, 500, 0xBE7C).expect("sample");
    let pairs = match class {
        "overlapping" => &s.overlapping,
        "contact" => &s.contact,
        _ => &s.rejected,
    };
    let (acc, hits) = kernel_loop(&a, pairs, calls);
    println!("{shape} {class}: {calls} calls over {} pairs, {hits} overlapping, checksum {acc:.17e}", pairs.len());
}

/// How the rejected pairs of the sample are separated: by the quick two-plane test, by some
/// other face plane, by the centre-line axis only, or by an edge-edge plane only.
fn classify() {
    use nalgebra::Vector3;
    for name in ["tetra", "cube", "oct0", "oct0.25", "oct0.5", "oct0.75"] {
        let a = Shape::new(kind(name)).expect("shape");
        let p = a.polyhedron().expect("polyhedron");
        let s = sample_pairs(&a, &a, 1000, 0xBE7C).expect("sample");
        let (mut quick, mut face, mut line, mut edge) = (0, 0, 0, 0);
        for (pa, pb) in &s.rejected {
            // B's vertices in A's frame and A's in B's frame.
            let qi = pa.q.inverse();
            let vb: Vec<Vector3<f64>> = p.vertices.iter().map(|v| qi * (pb.r + pb.q * v - pa.r)).collect();
            let qbi = pb.q.inverse();
            let va: Vec<Vector3<f64>> = p.vertices.iter().map(|v| qbi * (pa.r + pa.q * v - pb.r)).collect();
            let t = qi * (pb.r - pa.r);
            let tb = qbi * (pa.r - pb.r);
            let sep = |n: &Vector3<f64>, d: f64, vs: &[Vector3<f64>]| vs.iter().all(|v| n.dot(v) > d);
            let ia = (0..p.planes.len()).max_by(|&i, &j| (p.planes[i].n.dot(&t) - p.planes[i].d).total_cmp(&(p.planes[j].n.dot(&t) - p.planes[j].d))).unwrap();
            let ib = (0..p.planes.len()).max_by(|&i, &j| (p.planes[i].n.dot(&tb) - p.planes[i].d).total_cmp(&(p.planes[j].n.dot(&tb) - p.planes[j].d))).unwrap();
            if sep(&p.planes[ia].n, p.planes[ia].d, &vb) || sep(&p.planes[ib].n, p.planes[ib].d, &va) {
                quick += 1;
                continue;
            }
            if p.planes.iter().any(|pl| sep(&pl.n, pl.d, &vb) || sep(&pl.n, pl.d, &va)) {
                face += 1;
                continue;
            }
            let u = t.normalize();
            let ha = p.vertices.iter().map(|v| u.dot(v)).fold(f64::MIN, f64::max);
            let lb = vb.iter().map(|v| u.dot(v)).fold(f64::MAX, f64::min);
            if lb > ha {
                line += 1;
            } else {
                edge += 1;
            }
        }
        println!("{name:8} rejected {}: quick {quick} other face {face} centre line {line} edge-edge {edge}", s.rejected.len());
    }
}
