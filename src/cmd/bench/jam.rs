//! `jamflow bench jam`: whole jams of tetrahedra at p_ext = 1e-4.

use std::time::Instant;

use anyhow::Context;

use geom::ShapeKind;
use sim::protocol::{jam, JamSpec, RelaxOptions};

use super::evaluate::P_EXT;
use super::harness::{Row, Section, Target};
use super::Args;

pub(super) fn bench_jam(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let mut ns = vec![100usize, 400];
    if a.full {
        ns.push(1600);
    }
    let mut rows = Vec::new();
    for &n in &ns {
        let runs = if n <= 100 { a.repeats.clamp(1, 3) } else { 1 };
        let spec = JamSpec {
            shape: ShapeKind::Tetrahedron,
            n,
            seed: a.seed,
            p_ext: P_EXT,
            ..JamSpec::default()
        };
        let (mut wall, mut cpu) = (Vec::new(), Vec::new());
        let mut last = None;
        for _ in 0..runs {
            let s = Instant::now();
            let j = jam(&spec, &RelaxOptions::default(), None)
                .with_context(|| format!("jamming {n} tetrahedra"))?;
            wall.push(s.elapsed().as_secs_f64());
            let pre = j.precompression.as_ref().and_then(|r| r.cpu_seconds).unwrap_or(0.0);
            cpu.push(j.relaxed.report.cpu_seconds.map_or(f64::NAN, |c| c + pre));
            last = Some(j);
        }
        let j = last.expect("at least one run");
        let r = &j.relaxed.report;
        let pre_it = j.precompression.as_ref().map_or(0, |p| p.iterations);
        let mut w = Row::new(format!("N={n} tetrahedra"), "jam, wall", &wall, "s").note(format!(
            "{}, phi = {:.4}, Z = {:.2}",
            r.status.as_str(),
            j.relaxed.summary.phi,
            j.relaxed.summary.z
        ));
        if n == 1600 {
            w = w.target(Target::Below(300.0));
        }
        rows.push(w);
        rows.push(Row::new(format!("N={n} tetrahedra"), "jam, CPU (all threads)", &cpu, "s"));
        rows.push(
            Row::value(format!("N={n} tetrahedra"), "iterations", r.iterations as f64, "")
                .note(format!("+ {pre_it} precompression; {} evaluations", r.evaluations)),
        );
    }
    if !a.full {
        rows.push(
            Row::value("N=1600 tetrahedra", "jam, wall", f64::NAN, "s")
                .target(Target::Below(300.0))
                .note("not run: needs --full"),
        );
    }
    Ok(Section {
        name: "jam",
        notes: vec![format!(
            "sim::protocol::jam: tetrahedra, seed {}, p_ext = {P_EXT:e}, default options (preconditioned L-BFGS, \
             residuals <= 1e-3, variable cell, fixed-shape precompression to 0.1 p_ext), rayon's global pool ({} threads); \
             N = 100 median over min(repeats, 3) runs, larger N one run",
            a.seed,
            rayon::current_num_threads()
        )],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}
