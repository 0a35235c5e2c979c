//! Fixed-work driver of the overlap kernel for instruction counting and timing.
//!
//! `kernel_calls SHAPE CLASS CALLS` runs [`geom::overlap`] CALLS times over the seeded sample of
//! `bench_support::sample_pairs` (500 pairs per class) inside the non-inlined function
//! `kernel_loop`, so that `valgrind --tool=callgrind --toggle-collect='*kernel_loop*'` counts
//! only kernel work: instructions per call = collected Ir / CALLS.
//! SHAPE: tetra, cube, oct<s> (e.g. oct0.5), or a mixed pair A-B (e.g. tetra-cube);
//! CLASS: overlapping, contact, rejected.
//! `kernel_calls time [SECONDS] [SHAPES]` prints `time_pairs` (best-of-chunks ns per call) for
//! every same-shape pair and for tetrahedron–cube, or for the comma-separated SHAPES only
//! (e.g. `tetra,cube,tetra-cube`).
//! `kernel_calls hash` prints, per shape and class (and for tetrahedron–cube), a hash of the
//! bits of every output field (volume, the three gradient vectors, both face masks) over the
//! 500-pair samples: a kernel change is bit-identical when the hashes agree.
//! `kernel_calls dump FILE` writes those outputs, and `kernel_calls compare FILE` prints the
//! largest relative difference of volume and gradients against such a dump (for changes that
//! alter rounding; the samples must still come out the same).

use std::hint::black_box;

use geom::overlap::bench_support::{sample_pairs, time_pairs};
use geom::{Pose, Shape, ShapeKind};

/// `println!` that ends the program quietly when stdout is closed (e.g. piped into `head`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

fn kind(name: &str) -> ShapeKind {
    match name {
        "tetra" => ShapeKind::Tetrahedron,
        "cube" => ShapeKind::Cube,
        "sphere" => ShapeKind::Sphere,
        s => ShapeKind::Octahedral { s: s.trim_start_matches("oct").parse().expect("shape: tetra, cube, sphere, oct<s>") },
    }
}

#[inline(never)]
fn kernel_loop(a: &Shape, b: &Shape, pairs: &[(Pose, Pose)], calls: usize) -> (f64, usize) {
    let mut acc = 0.0;
    let mut hits = 0;
    for k in 0..calls {
        let (pa, pb) = &pairs[k % pairs.len()];
        if let Some(o) = geom::overlap(black_box(a), black_box(pa), black_box(b), black_box(pb)).expect("pair") {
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
        let all = ["tetra", "cube", "oct0", "oct0.25", "oct0.5", "oct0.75", "sphere", "tetra-cube"];
        let only: Option<Vec<&str>> = args.get(3).map(|s| s.split(',').collect());
        for name in all.into_iter().filter(|n| only.as_ref().is_none_or(|o| o.contains(n))) {
            let (na, nb) = name.split_once('-').unwrap_or((name, name));
            let a = Shape::new(kind(na)).expect("shape");
            let b = Shape::new(kind(nb)).expect("shape");
            let t = time_pairs(&a, &b, 1000, 0xBE7C, secs).expect("timing");
            out!(
                "{name:8} overlapping {:7.0} ns  contact {:7.0} ns  rejected {:5.0} ns",
                t.overlapping_ns, t.contact_ns, t.rejected_ns
            );
        }
        return;
    }
    if args.get(1).map(String::as_str) == Some("hash") {
        hash();
        return;
    }
    if args.get(1).map(String::as_str) == Some("dump") {
        dump(args.get(2).expect("dump FILE"));
        return;
    }
    if args.get(1).map(String::as_str) == Some("compare") {
        compare(args.get(2).expect("compare FILE"));
        return;
    }
    if args.get(1).map(String::as_str) == Some("classify") {
        classify();
        return;
    }
    let shape = args.get(1).map(String::as_str).unwrap_or("cube");
    let class = args.get(2).map(String::as_str).unwrap_or("overlapping");
    let calls: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let (na, nb) = shape.split_once('-').unwrap_or((shape, shape));
    let a = Shape::new(kind(na)).expect("shape");
    let b = Shape::new(kind(nb)).expect("shape");
    let s = sample_pairs(&a, &b, 500, 0xBE7C).expect("sample");
    let pairs = match class {
        "overlapping" => &s.overlapping,
        "contact" => &s.contact,
        _ => &s.rejected,
    };
    let (acc, hits) = kernel_loop(&a, &b, pairs, calls);
    out!("{shape} {class}: {calls} calls over {} pairs, {hits} overlapping, checksum {acc:.17e}", pairs.len());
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
        out!("{name:8} rejected {}: quick {quick} other face {face} centre line {line} edge-edge {edge}", s.rejected.len());
    }
}

const HASH_SHAPES: [&str; 7] = ["tetra", "cube", "oct0", "oct0.25", "oct0.5", "oct1", "tetra-cube"];

/// Every output of the kernel on the 500-pair samples of every shape and class, in a fixed
/// order: (name, class, per-pair outputs as f64 bits of volume, dV/dr_A, dV/dθ_A, dV/dθ_B
/// and the two face masks; an empty list for V = 0).
fn outputs() -> Vec<(String, &'static str, Vec<Vec<u64>>)> {
    let mut res = Vec::new();
    for name in HASH_SHAPES {
        let (na, nb) = name.split_once('-').unwrap_or((name, name));
        let a = Shape::new(kind(na)).expect("shape");
        let b = Shape::new(kind(nb)).expect("shape");
        let s = sample_pairs(&a, &b, 500, 0xBE7C).expect("sample");
        for (class, pairs) in [("overlapping", &s.overlapping), ("contact", &s.contact), ("rejected", &s.rejected)] {
            let mut v = Vec::new();
            for (pa, pb) in pairs {
                let o = geom::overlap(&a, pa, &b, pb).expect("pair");
                v.push(match o {
                    None => Vec::new(),
                    Some(o) => {
                        let mut w = vec![o.volume.to_bits()];
                        for g in [o.dv_dr_a, o.dv_dtheta_a, o.dv_dtheta_b] {
                            w.extend(g.iter().map(|x| x.to_bits()));
                        }
                        w.push(o.faces_a);
                        w.push(o.faces_b);
                        w
                    }
                });
            }
            res.push((name.to_string(), class, v));
        }
    }
    res
}

/// FNV-1a over the output bits of each shape and class.
fn hash() {
    for (name, class, v) in outputs() {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for w in &v {
            for x in w.iter().chain(std::iter::once(&(w.len() as u64))) {
                for b in x.to_le_bytes() {
                    h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
                }
            }
        }
        out!("{name:10} {class:12} {} pairs  hash {h:016x}", v.len());
    }
}

/// Write the outputs as text, one pair a line (hex bits).
fn dump(file: &str) {
    let mut s = String::new();
    for (name, class, v) in outputs() {
        for w in v {
            s.push_str(&format!("{name} {class}"));
            for x in w {
                s.push_str(&format!(" {x:x}"));
            }
            s.push('\n');
        }
    }
    std::fs::write(file, s).expect("write dump");
}

/// Largest relative difference of volume and of the gradients (relative to the norm of all
/// three gradient vectors) against a dump, and face-mask or V = 0 disagreements.
fn compare(file: &str) {
    let text = std::fs::read_to_string(file).expect("read dump");
    let mut lines = text.lines();
    let (mut dv, mut dg, mut masks, mut zero, mut differ) = (0.0f64, 0.0f64, 0, 0, 0);
    for (name, class, v) in outputs() {
        for w in v {
            let line = lines.next().expect("dump too short");
            let f: Vec<&str> = line.split(' ').collect();
            assert_eq!((f[0], f[1]), (name.as_str(), class), "dump out of step");
            let old: Vec<u64> = f[2..].iter().map(|x| u64::from_str_radix(x, 16).unwrap()).collect();
            if old != w {
                differ += 1;
            }
            if old.is_empty() != w.is_empty() {
                zero += 1;
                continue;
            }
            if w.is_empty() {
                continue;
            }
            let fl = |u: &[u64]| u[..10].iter().map(|&x| f64::from_bits(x)).collect::<Vec<f64>>();
            let (a, b) = (fl(&old), fl(&w));
            dv = dv.max((a[0] - b[0]).abs() / a[0].abs());
            let gn = a[1..10].iter().map(|x| x * x).sum::<f64>().sqrt();
            for k in 1..10 {
                dg = dg.max((a[k] - b[k]).abs() / gn);
            }
            masks += (old[10..] != w[10..]) as usize;
        }
    }
    out!("pairs differing {differ}; max rel dV {dv:.3e}, max rel gradient {dg:.3e}; face masks differ {masks}; V=0 differs {zero}");
}
