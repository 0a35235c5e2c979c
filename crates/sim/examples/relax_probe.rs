//! Relax one packing at one pressure and print the convergence history:
//! `cargo run --release -p sim --example relax_probe -- FILE P_EXT [TOL]`.
//! Env: LBFGS_M (memory), GN_EVERY / GN_FLOOR (Gauss-Newton preconditioner), EVERY (print
//! interval, default 500), MAXIT.

use packing::xyz::from_xyz;
use sim::minimize::{Criterion, Method};
use sim::protocol::{relax, RelaxOptions};
use sim::ExternalStress;

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let p = from_xyz(&std::fs::read_to_string(&a[1]).expect("read")).expect("parse");
    let p_ext: f64 = a[2].parse().expect("p_ext");
    let tol: f64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1e-3);
    let mut method = Method::from_name("lbfgs").unwrap();
    if let (Method::Lbfgs(l), Some(m)) = (&mut method, env("LBFGS_M")) {
        l.memory = m;
    }
    let criterion = Criterion { force: tol, torque: tol, pressure: tol, stress: tol, max_iterations: env("MAXIT").unwrap_or(200_000), ..Criterion::default() };
    let mut opts = RelaxOptions { method, criterion, trace_every: 0, ..RelaxOptions::default() };
    opts.enthalpy.mode = p.meta.cell_mode;
    if let Some(k) = env("GN_EVERY") {
        opts.enthalpy.gauss_newton_every = k;
    }
    if let Some(f) = env("GN_FLOOR") {
        opts.enthalpy.gauss_newton_floor = f;
    }
    let every: usize = env("EVERY").unwrap_or(500);
    let mut mon = |pr: &sim::minimize::Progress| {
        if pr.iteration.is_multiple_of(every) {
            let r = &pr.residuals;
            eprintln!("it {:6} H {:.10e} F {:.2e} T {:.2e} P {:.2e} S {:.2e}", pr.iteration, pr.value, r.force.unwrap_or(0.0), r.torque.unwrap_or(0.0), r.pressure.unwrap_or(0.0), r.stress.unwrap_or(0.0));
        }
        true
    };
    let r = relax(p, ExternalStress::hydrostatic(p_ext), &opts, Some(&mut mon)).expect("relax");
    let rep = &r.report;
    println!("status {} it {} ev {} cpu {:?} phi {:.6} Z {:.3}", rep.status.as_str(), rep.iterations, rep.evaluations, rep.cpu_seconds, r.summary.phi, r.summary.z);
}
