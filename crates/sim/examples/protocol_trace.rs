//! Trace a whole realization (jam from φ_0, then the pressure ladder) every `EVERY` iterations:
//! `cargo run --release -p sim --example protocol_trace -- SHAPE N SEED CELL [TOL] [PRESSURES]`
//! (SHAPE tetrahedron|cube|sphere|s=<0..1>, CELL variable|fixed, TOL the residual tolerance,
//! default 1e-4, PRESSURES comma-separated, default the paper ladder 5e-5,...,1e-6).
//! Prints one row per traced iteration to stdout:
//! `stage it phi p_over_p H U Z V delta F T P S` (stage 0 = precompression, 1 = jam, k+1 = rung k).
//! Env: EVERY (default 10), LBFGS_M (default 120), MAXIT (default 200000).

use geom::ShapeKind;
use packing::CellMode;
use sim::minimize::{Criterion, Lbfgs, Method, Progress};
use sim::protocol::{relax, JamSpec, RelaxOptions};
use sim::ExternalStress;

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = match a[1].as_str() {
        "cube" => ShapeKind::Cube,
        "sphere" => ShapeKind::Sphere,
        "tetrahedron" => ShapeKind::Tetrahedron,
        s => ShapeKind::Octahedral { s: s.trim_start_matches("s=").parse().expect("s") },
    };
    let n: usize = a[2].parse().expect("N");
    let seed: u64 = a[3].parse().expect("seed");
    let mode = CellMode::from_name(&a[4]).expect("cell");
    let tol: f64 = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(1e-4);
    let pressures: Vec<f64> = a
        .get(6)
        .map(|s| s.split(',').map(|p| p.parse().expect("pressure")).collect())
        .unwrap_or_else(|| vec![5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6]);
    let every: usize = env("EVERY").unwrap_or(10);
    let method = Method::Lbfgs(Lbfgs { memory: env("LBFGS_M").unwrap_or(120), ..Lbfgs::default() });
    let criterion = Criterion { force: tol, torque: tol, pressure: tol, stress: tol, max_iterations: env("MAXIT").unwrap_or(200_000), ..Criterion::default() };
    let opts = RelaxOptions { method, criterion, ..RelaxOptions::default() };
    let spec = JamSpec { shape, n, seed, mode, ..JamSpec::default() };

    let row = |stage: usize, pr: &Progress| {
        if pr.iteration.is_multiple_of(every) {
            let o = pr.observables;
            let r = &pr.residuals;
            let g = |v: Option<f64>| v.unwrap_or(f64::NAN);
            println!(
                "{stage} {} {:.9} {:.6e} {:.12e} {:.6e} {:.4} {:.6} {:.6e} {:.3e} {:.3e} {:.3e} {:.3e}",
                pr.iteration, o[0], o[1], o[2], o[3], o[4], o[5], o[6], g(r.force), g(r.torque), g(r.pressure), g(r.stress)
            );
        }
        true
    };
    let mut p = sim::protocol::initial_state(&spec).expect("initial state");
    let stress = ExternalStress::hydrostatic(spec.p_ext);
    if mode == CellMode::Variable {
        let mut o = opts.clone();
        o.enthalpy.mode = CellMode::FixedShape;
        o.criterion.force = f64::INFINITY;
        o.criterion.torque = f64::INFINITY;
        o.criterion.pressure = 1.0 - spec.precompress;
        let mut m = |pr: &Progress| row(0, pr);
        let r = relax(p, stress.clone(), &o, Some(&mut m)).expect("precompression");
        eprintln!("stage 0 {} it {} phi {:.6}", r.report.status.as_str(), r.report.iterations, r.summary.phi);
        p = r.packing;
    }
    let mut o = opts.clone();
    o.enthalpy.mode = mode;
    for (k, p_ext) in std::iter::once(spec.p_ext).chain(pressures).enumerate() {
        let s = k + 1;
        let mut m = |pr: &Progress| row(s, pr);
        let r = relax(p, ExternalStress::hydrostatic(p_ext), &o, Some(&mut m)).expect("relax");
        eprintln!(
            "stage {s} p {p_ext:e} {} it {} cpu {:?} phi {:.7} delta {:.6e} Z {:.4}",
            r.report.status.as_str(),
            r.report.iterations,
            r.report.cpu_seconds,
            r.summary.phi,
            r.summary.mean_depth,
            r.summary.z
        );
        p = r.packing;
    }
}
