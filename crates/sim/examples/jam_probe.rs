//! Jam one packing and print the report: `cargo run --release -p sim --example jam_probe --
//! SHAPE N METHOD MODE [P_EXT] [SEED] [CELL_WEIGHT]` (SHAPE tetrahedron|cube|sphere|cuboct,
//! METHOD lbfgs|lbfgs-nopre|fire|cg, MODE variable|fixed).

use geom::ShapeKind;
use packing::CellMode;
use sim::minimize::{Criterion, Method};
use sim::protocol::{jam, JamSpec, RelaxOptions};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = match a.get(1).map(String::as_str).unwrap_or("tetrahedron") {
        "cube" => ShapeKind::Cube,
        "sphere" => ShapeKind::Sphere,
        "cuboct" => ShapeKind::Octahedral { s: 0.5 },
        _ => ShapeKind::Tetrahedron,
    };
    let n: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let mut method = Method::from_name(a.get(3).map(String::as_str).unwrap_or("lbfgs")).expect("method");
    // LBFGS_M: L-BFGS memory (number of stored pairs).
    if let (Method::Lbfgs(l), Some(m)) = (&mut method, std::env::var("LBFGS_M").ok().and_then(|v| v.parse().ok())) {
        l.memory = m;
    }
    let mode = CellMode::from_name(a.get(4).map(String::as_str).unwrap_or("variable")).expect("mode");
    let p_ext: f64 = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(1e-4);
    let seed: u64 = a.get(6).and_then(|s| s.parse().ok()).unwrap_or(1);
    let w: f64 = a.get(7).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let pre: f64 = std::env::var("PRE").ok().and_then(|v| v.parse().ok()).unwrap_or(0.1);
    let spec = JamSpec { shape, n, seed, p_ext, mode, precompress: pre, ..JamSpec::default() };
    let mut opts = RelaxOptions { method, criterion: Criterion { max_iterations: std::env::var("MAXIT").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000), ..Criterion::default() }, trace_every: 100, ..RelaxOptions::default() };
    opts.enthalpy.cell_weight = w;
    // GN_EVERY: refresh interval of the Gauss-Newton preconditioner (0: geometric only).
    if let Some(k) = std::env::var("GN_EVERY").ok().and_then(|v| v.parse().ok()) {
        opts.enthalpy.gauss_newton_every = k;
    }
    let mut mon = |p: &sim::minimize::Progress| {
        if p.iteration.is_multiple_of(500) {
            eprintln!("it {} ev {} H {:.6e} {:?}", p.iteration, p.evaluations, p.value, p.residuals);
        }
        true
    };
    // INSTALL=1: run the minimization on a thread of a 2-thread pool (`ThreadPool::install`)
    // rather than injecting every evaluation's parallel region from the main thread.
    let j = if std::env::var("INSTALL").is_ok_and(|v| v == "1") {
        let pool = rayon::ThreadPoolBuilder::new().build().expect("pool");
        pool.install(|| jam(&spec, &opts, Some(&mut mon))).expect("jam")
    } else {
        jam(&spec, &opts, Some(&mut mon)).expect("jam")
    };
    if let Some(p) = &j.precompression {
        println!("  precompression: {} it {} ev {} wall {:.2}s", p.status.as_str(), p.iterations, p.evaluations, p.wall_seconds);
    }
    let r = j.relaxed;
    let rep = &r.report;
    println!(
        "{:?} N={n} {} {:?}: status {} it {} ev {} restarts {} rebases {} capped {} wall {:.2}s cpu {:?}",
        shape, rep.method, mode, rep.status.as_str(), rep.iterations, rep.evaluations, rep.restarts, rep.rebases, rep.capped_steps, rep.wall_seconds, rep.cpu_seconds
    );
    println!("  residuals {:?}", rep.residuals);
    let s = &r.summary;
    println!("  phi {:.5} p_int/p_ext {:.6} Z {:.3} <delta> {:.4e} tau_max/p {:.3e} H {:.6e} U {:.3e} builds {}", s.phi, s.p_int / s.p_ext, s.z, s.mean_depth, s.tau_max / s.p_ext, s.enthalpy, s.energy, r.stats.list_builds);
    println!("  metric eigenvalues {:?} widths {:?}", r.packing.cell.metric_eigenvalues().as_slice(), r.packing.cell.perpendicular_widths().as_slice());
    if let Some(t) = &rep.trace {
        for row in t.rows.iter().step_by((t.rows.len() / 10).max(1)) {
            println!("  trace it {} {:?}", row.iteration, row.observables);
        }
    }
}
