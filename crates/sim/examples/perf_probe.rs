//! Engine performance probe: jam one packing and report iterations, evaluations, wall and CPU
//! time and the final observables on one line; optionally time one evaluation of the jammed
//! state with 1 and 2 threads.
//!
//! `cargo run --release -p sim --example perf_probe -- SHAPE N SEED [P_EXT] [MAXIT]`
//! (SHAPE tetrahedron|cube|sphere|cuboct). Environment: `EVAL=1` also times evaluations of the
//! jammed packing (`EVAL_RUNS` calls, default 100, per variant); `MEM=m` L-BFGS memory;
//! `PRE_GN=0|1` Gauss–Newton preconditioner off/on (default: the engine's default);
//! `BLOCK=0|1` block preconditioner; `C2=c` line-search curvature constant; `MAXDISP=d` step cap;
//! `SKIN=f` neighbour-list skin factor; `PRE=f` precompression fraction; `FLOOR=f` its floor; `THREADS=t` runs the jam in a pool of t threads.

use std::time::Instant;

use geom::ShapeKind;
use sim::minimize::{Criterion, Lbfgs, Method};
use sim::protocol::{jam, JamSpec, RelaxOptions};

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = match a.get(1).map(String::as_str).unwrap_or("tetrahedron") {
        "cube" => ShapeKind::Cube,
        "sphere" => ShapeKind::Sphere,
        "cuboct" => ShapeKind::Octahedral { s: 0.5 },
        _ => ShapeKind::Tetrahedron,
    };
    let n: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let seed: u64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let p_ext: f64 = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(1e-4);
    let maxit: usize = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let mut lb = Lbfgs::default();
    if let Some(m) = env("MEM") {
        lb.memory = m;
    }
    if let Some(c2) = env("C2") {
        lb.line_search.c2 = c2;
    }
    let mut opts = RelaxOptions {
        method: Method::Lbfgs(lb),
        criterion: Criterion { max_iterations: maxit, ..Criterion::default() },
        ..RelaxOptions::default()
    };
    if let Some(v) = env::<u8>("PRE_GN") {
        opts.enthalpy.gauss_newton_every = if v == 0 { 0 } else { opts.enthalpy.gauss_newton_every.max(1) };
    }
    if let Some(b) = env::<u8>("BLOCK") {
        opts.enthalpy.gauss_newton_blocks = b == 1;
    }
    if let Some(f) = env::<f64>("FLOOR") {
        opts.enthalpy.gauss_newton_floor = f;
    }
    if let Some(k) = env::<usize>("GN_EVERY") {
        opts.enthalpy.gauss_newton_every = k;
    }
    if let Some(v) = env("MAXDISP") {
        opts.enthalpy.max_displacement = v;
    }
    if let Some(v) = env("SKIN") {
        opts.enthalpy.skin_factor = v;
    }
    let mut spec = JamSpec { shape, n, seed, p_ext, ..JamSpec::default() };
    if let Some(v) = env("PRE") {
        spec.precompress = v;
    }
    let threads: usize = env("THREADS").unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let t0 = Instant::now();
    let cpu0 = sim::minimize::cpu_seconds();
    let j = pool.install(|| jam(&spec, &opts, None)).expect("jam");
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (cpu0, sim::minimize::cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let pre = j.precompression.as_ref().map_or(0, |r| r.iterations);
    let r = &j.relaxed;
    let rep = &r.report;
    let s = &r.summary;
    let res = rep.residuals;
    println!(
        "{shape:?} N={n} seed={seed} p={p_ext:e} status={} it={} capped={} pre_it={pre} ev={} builds={} wall={wall:.2} cpu={cpu:.2} ms/ev={:.3} phi={:.5} Z={:.3} p/p={:.6} F={:.2e} T={:.2e} P={:.2e} S={:.2e}",
        rep.status.as_str(),
        rep.iterations,
        rep.capped_steps,
        rep.evaluations,
        r.stats.list_builds,
        1e3 * cpu / r.stats.evaluations as f64,
        s.phi,
        s.z,
        s.p_int / s.p_ext,
        res.force.unwrap_or(f64::NAN),
        res.torque.unwrap_or(f64::NAN),
        res.pressure.unwrap_or(f64::NAN),
        res.stress.unwrap_or(f64::NAN),
    );
    if env::<u8>("EVAL").unwrap_or(0) == 1 {
        let p = &r.packing;
        let rc = p.shape.circumradius();
        let nl = cell::NeighborList::build(&p.cell, &p.s, 2.0 * rc, opts.enthalpy.skin_factor * rc).unwrap();
        let pairs = nl.pairs();
        let within = nl.pairs_in_range(&p.cell, &p.s).count();
        let runs: usize = env("EVAL_RUNS").unwrap_or(100);
        let pools: Vec<_> = (1..=2).map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
        let h = p.cell.h();
        let close: Vec<_> = nl.pairs_in_range(&p.cell, &p.s).collect();
        let pose = |i: usize, r: nalgebra::Vector3<f64>| geom::Pose::new(r, p.q[i]);
        let kernel_only = || {
            let mut c = 0usize;
            for (pr, d) in &close {
                let ra = h * p.s[pr.i as usize];
                let o = geom::overlap(&p.shape, &pose(pr.i as usize, ra), &p.shape, &pose(pr.j as usize, ra + d)).unwrap();
                c += std::hint::black_box(o).is_some() as usize;
            }
            c
        };
        // Interleaved blocks of 10; CPU time (10 ms clock) and wall per call, totals over runs.
        let mut cpu = [0.0f64; 3];
        let mut wall = [0.0f64; 3];
        let mut nc = 0;
        let cpu_now = || sim::minimize::cpu_seconds().unwrap_or(f64::NAN);
        for _ in 0..runs.div_ceil(10) {
            for k in 0..3 {
                let (c0, t) = (cpu_now(), Instant::now());
                for _ in 0..10 {
                    if k == 0 {
                        nc = pools[0].install(kernel_only);
                    } else {
                        let ev = pools[k - 1].install(|| packing::evaluate_pairs(p, pairs).unwrap());
                        assert_eq!(ev.n_contacts, nc);
                    }
                }
                cpu[k] += cpu_now() - c0;
                wall[k] += t.elapsed().as_secs_f64();
            }
        }
        let calls = (10 * runs.div_ceil(10)) as f64;
        let ms = |v: f64| 1e3 * v / calls;
        println!(
            "  eval: listed={} within_2Rc={within} contacts={nc} kernel-only cpu {:.3}ms | evaluate 1T cpu {:.3}ms wall {:.3}ms | 2T cpu {:.3}ms wall {:.3}ms | overhead(1T cpu) {:.0}%",
            pairs.len(),
            ms(cpu[0]),
            ms(cpu[1]),
            ms(wall[1]),
            ms(cpu[2]),
            ms(wall[2]),
            100.0 * (cpu[1] / cpu[0] - 1.0)
        );
    }
}
