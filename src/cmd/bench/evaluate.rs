//! `jamflow bench evaluate`: one enthalpy-and-gradient evaluation of jammed packings (their
//! periodic supercells for N = 400 and 1600), per pair and contact, with thread speedups.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use geom::ShapeKind;
use packing::Packing;
use pipeline::cputime::thread_cpu_seconds;
use sim::minimize::Objective;
use sim::protocol::{jam, JamSpec, RelaxOptions};
use sim::{Enthalpy, EnthalpyConfig, ExternalStress};

use super::harness::{median, nproc, pool, scaling_exponent, Row, Section, Target};
use super::Args;

/// Pressure of the benchmark packings (Y).
pub(super) const P_EXT: f64 = 1e-4;

/// Target length of one `evaluate` sample (seconds, one thread).
const EVAL_SAMPLE_SECONDS: f64 = 0.5;

fn evaluate_shapes() -> [(&'static str, ShapeKind); 3] {
    [
        ("tetrahedron", ShapeKind::Tetrahedron),
        ("cube", ShapeKind::Cube),
        ("s=0.5", ShapeKind::Octahedral { s: 0.5 }),
    ]
}

fn cache_dir(a: &Args) -> PathBuf {
    a.cache.clone().unwrap_or_else(|| std::env::temp_dir().join("jamflow-bench"))
}

/// A jammed packing of `n` grains of `kind` at [`P_EXT`] from `seed`, read from the cache or
/// jammed now (default relax options) and cached. Returns the packing and whether it was jammed
/// now (and then its status and wall time).
fn jammed_base(
    dir: &Path,
    kind: ShapeKind,
    n: usize,
    seed: u64,
) -> anyhow::Result<(Packing, String)> {
    let file = dir.join(format!(
        "{}-n{n}-p{P_EXT:e}-seed{seed}-v{}.xyz",
        kind.to_string().replace(':', "_"),
        env!("CARGO_PKG_VERSION")
    ));
    if let Ok(text) = std::fs::read_to_string(&file) {
        if let Ok(p) = packing::xyz::from_xyz(&text) {
            if p.n() == n {
                return Ok((p, format!("cached {}", file.display())));
            }
        }
    }
    let spec = JamSpec { shape: kind, n, seed, p_ext: P_EXT, ..JamSpec::default() };
    let t = Instant::now();
    let j = jam(&spec, &RelaxOptions::default(), None)
        .with_context(|| format!("jamming {n} {kind} grains"))?;
    let how = format!(
        "jammed now in {:.1} s, {} ({} iterations)",
        t.elapsed().as_secs_f64(),
        j.relaxed.report.status.as_str(),
        j.relaxed.report.iterations
    );
    let p = j.relaxed.packing;
    // The cache is a convenience: a failure to write it only costs a re-jam next time.
    if std::fs::create_dir_all(dir).is_ok() {
        if let Ok(text) = packing::xyz::to_xyz(&p) {
            let _ = std::fs::write(&file, text);
        }
    }
    Ok((p, how))
}

/// The m0 × m1 × m2 periodic supercell of `p`: lattice vectors a_k → m_k a_k, grain i's copy at
/// integer offset t has fractional coordinates (s_i + t) / m (componentwise). The new cell is
/// brought to its symmetric form h~' = R (h~ diag(m)); lab-frame orientations rotate by R.
fn supercell(p: &Packing, m: [usize; 3]) -> anyhow::Result<Packing> {
    let h =
        *p.cell.h() * Matrix3::from_diagonal(&Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64));
    let (cell, r) = cell::Cell::from_lattice_vectors_with_rotation(h).context("supercell")?;
    let rot = UnitQuaternion::from_matrix(&r);
    let mut s = Vec::with_capacity(p.n() * m[0] * m[1] * m[2]);
    let mut q = Vec::with_capacity(s.capacity());
    for a in 0..m[0] {
        for b in 0..m[1] {
            for c in 0..m[2] {
                let t = Vector3::new(a as f64, b as f64, c as f64);
                for (si, qi) in p.s.iter().zip(&p.q) {
                    let w = si.map(|v| v - v.floor()) + t;
                    s.push(Vector3::new(w.x / m[0] as f64, w.y / m[1] as f64, w.z / m[2] as f64));
                    q.push(rot * qi);
                }
            }
        }
    }
    let mut out = Packing::new(p.shape.clone(), cell, s, q)?;
    out.y = p.y;
    out.vp = p.vp;
    out.meta = p.meta.clone();
    Ok(out)
}

/// One timed evaluation setup: the enthalpy at a fixed state, its neighbour list built.
struct EvalCase {
    label: String,
    shape: &'static str,
    n: usize,
    obj: Enthalpy,
    x: Vec<f64>,
    g: Vec<f64>,
    nl_pairs: usize,
    contacts: usize,
    /// Evaluations per sample (about 50 ms of one thread each).
    reps: usize,
}

pub(super) fn bench_evaluate(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let dir = cache_dir(a);
    let threads = &a.threads;
    let pools: Vec<rayon::ThreadPool> =
        threads.iter().map(|&t| pool(t)).collect::<anyhow::Result<_>>()?;
    let mut notes = vec![
        format!(
            "sim::Enthalpy::eval (H and its full gradient: positions, rotations, 6 metric entries; neighbour list \
             built beforehand, so each call is the list's skin check + packing::evaluate_pairs + the gradient assembly) \
             at p_ext = {P_EXT:e}, variable cell; median over {} repeats, shapes, N and thread counts interleaved",
            a.repeats
        ),
        format!(
            "packings: one jam of N = 100 per shape (seed {}, default options) cached in {}; N = 400 and 1600 are its \
             2x2x1 and 4x2x2 periodic supercells (jammed too, same contacts per grain)",
            a.seed,
            dir.display()
        ),
    ];
    let mut cases = Vec::new();
    for (shape, kind) in evaluate_shapes() {
        let (base, how) = jammed_base(&dir, kind, 100, a.seed)?;
        notes.push(format!("{shape} N=100: {how}, phi = {:.4}", base.phi()));
        for (n, m) in [(100usize, [1, 1, 1]), (400, [2, 2, 1]), (1600, [4, 2, 2])] {
            let p = if m == [1, 1, 1] { base.clone() } else { supercell(&base, m)? };
            debug_assert_eq!(p.n(), n);
            let rc = p.shape.circumradius();
            let config = EnthalpyConfig::default();
            let nl = cell::NeighborList::build(&p.cell, &p.s, 2.0 * rc, config.skin_factor * rc)
                .context("neighbour list")?;
            let mut obj = Enthalpy::new(p, ExternalStress::hydrostatic(P_EXT), config)?;
            let x = obj.initial_x();
            let mut g = vec![0.0; x.len()];
            let h = obj.eval(&x, &mut g);
            if !h.is_finite() {
                anyhow::bail!("{shape} N={n}: non-finite enthalpy ({:?})", obj.last_error());
            }
            let contacts = obj.evaluation().map_or(0, |e| e.n_contacts);
            // Warm up once, then size each sample to about EVAL_SAMPLE_SECONDS on one thread:
            // a sample of a few evaluations is dominated by scheduler noise on a shared machine.
            pools[0].install(|| obj.eval(&x, &mut g));
            let t = Instant::now();
            pools[0].install(|| obj.eval(&x, &mut g));
            let reps = ((EVAL_SAMPLE_SECONDS / t.elapsed().as_secs_f64().max(1e-7)).ceil()
                as usize)
                .clamp(1, 10_000);
            cases.push(EvalCase {
                label: format!("{shape} N={n}"),
                shape,
                n,
                obj,
                x,
                g,
                nl_pairs: nl.pairs().len(),
                contacts,
                reps,
            });
        }
    }
    // wall[case][thread] and cpu[case] (first thread count only) per repeat; values at each
    // thread count, to check that they agree bit for bit.
    let mut wall = vec![vec![Vec::new(); threads.len()]; cases.len()];
    let mut cpu = vec![Vec::new(); cases.len()];
    let mut identical = vec![true; cases.len()];
    for rep in 0..a.repeats {
        for (k, c) in cases.iter_mut().enumerate() {
            let mut first = None;
            // Alternate the order of the thread counts between repeats.
            let order: Vec<usize> = if rep % 2 == 0 {
                (0..threads.len()).collect()
            } else {
                (0..threads.len()).rev().collect()
            };
            for &ti in &order {
                let (obj, x, g, reps) = (&mut c.obj, &c.x, &mut c.g, c.reps);
                let (w, cpu_t, h) = pools[ti].install(|| {
                    let c0 = thread_cpu_seconds();
                    let s = Instant::now();
                    let mut h = 0.0;
                    for _ in 0..reps {
                        h = obj.eval(std::hint::black_box(x), g);
                    }
                    let w = s.elapsed().as_secs_f64() / reps as f64;
                    let cpu_t = match (c0, thread_cpu_seconds()) {
                        (Some(a), Some(b)) => (b - a) / reps as f64,
                        _ => f64::NAN,
                    };
                    (w, cpu_t, h)
                });
                wall[k][ti].push(w);
                if ti == 0 {
                    cpu[k].push(cpu_t);
                }
                match first {
                    None => first = Some(h.to_bits()),
                    Some(b) => identical[k] &= b == h.to_bits(),
                }
            }
        }
    }
    let mut rows = Vec::new();
    let t1 = threads[0];
    for (k, c) in cases.iter().enumerate() {
        let ms: Vec<f64> = wall[k][0].iter().map(|v| v * 1e3).collect();
        let per_pair: Vec<f64> =
            wall[k][0].iter().map(|v| v * 1e9 / c.nl_pairs.max(1) as f64).collect();
        let per_contact: Vec<f64> =
            wall[k][0].iter().map(|v| v * 1e9 / c.contacts.max(1) as f64).collect();
        let cpu_ms: Vec<f64> = cpu[k].iter().map(|v| v * 1e3).collect();
        rows.push(Row::new(&c.label, format!("eval, {t1} thread(s)"), &ms, "ms").note(format!(
            "{} list pairs, {} contacts, {} evals/sample",
            c.nl_pairs, c.contacts, c.reps
        )));
        rows.push(
            Row::new(&c.label, "CPU time (1st thread count)", &cpu_ms, "ms")
                .note("CLOCK_THREAD_CPUTIME_ID"),
        );
        let cpu_pair: Vec<f64> =
            cpu[k].iter().map(|v| v * 1e9 / c.nl_pairs.max(1) as f64).collect();
        let cpu_contact: Vec<f64> =
            cpu[k].iter().map(|v| v * 1e9 / c.contacts.max(1) as f64).collect();
        rows.push(Row::new(&c.label, "per list pair", &per_pair, "ns"));
        rows.push(Row::new(&c.label, "per list pair, CPU", &cpu_pair, "ns"));
        rows.push(Row::new(&c.label, "per contact", &per_contact, "ns"));
        rows.push(Row::new(&c.label, "per contact, CPU", &cpu_contact, "ns"));
        for ti in 1..threads.len() {
            let sp: Vec<f64> = wall[k][0].iter().zip(&wall[k][ti]).map(|(a, b)| a / b).collect();
            let mut r =
                Row::new(&c.label, format!("speedup {} vs {} threads", threads[ti], t1), &sp, "x")
                    .note(if identical[k] {
                        "H bit-identical across thread counts"
                    } else {
                        "H DIFFERS across thread counts"
                    });
            if t1 == 1 && threads[ti] == 2 {
                r = r.target(Target::AtLeast(1.7));
            }
            rows.push(r);
        }
    }
    for (shape, _) in evaluate_shapes() {
        let pts = |times: &Vec<Vec<f64>>| -> Vec<(f64, f64)> {
            cases
                .iter()
                .zip(times)
                .filter(|(c, _)| c.shape == shape)
                .map(|(c, t)| (c.n as f64, median(t)))
                .collect()
        };
        let wall1: Vec<Vec<f64>> = wall.iter().map(|w| w[0].clone()).collect();
        rows.push(
            Row::value(
                format!("{shape} N=100..1600"),
                format!("exponent b (t ~ N^b), {t1} thread(s)"),
                scaling_exponent(&pts(&wall1)),
                "",
            )
            .target(Target::AtMost(1.1)),
        );
        rows.push(
            Row::value(
                format!("{shape} N=100..1600"),
                "exponent b from CPU time",
                scaling_exponent(&pts(&cpu)),
                "",
            )
            .target(Target::AtMost(1.1)),
        );
    }
    notes.push(format!(
        "load average during this section: see the machine facts; nproc = {}",
        nproc()
    ));
    Ok(Section { name: "evaluate", notes, rows, wall_seconds: t0.elapsed().as_secs_f64() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use geom::Shape;

    #[test]
    fn supercell_preserves_the_evaluation_per_grain() {
        // A small random (overlapping) packing: the supercell's energy and stress are the
        // base's energy times the copy count and the same stress, contacts scale likewise.
        let shape = Shape::new(ShapeKind::Cube).unwrap();
        let l = 3.2;
        let cell =
            cell::Cell::from_lattice_vectors(Matrix3::new(l, 0.3, 0.0, 0.0, l, 0.2, 0.0, 0.0, l))
                .unwrap();
        let s: Vec<Vector3<f64>> = (0..8)
            .map(|i| {
                Vector3::new(0.13 * i as f64, (0.37 * i as f64) % 1.0, (0.61 * i as f64) % 1.0)
            })
            .collect();
        let q: Vec<UnitQuaternion<f64>> = (0..8)
            .map(|i| {
                UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2 * i as f64, 0.1 * i as f64))
            })
            .collect();
        let p = Packing::new(shape, cell, s, q).unwrap();
        let e0 = packing::evaluate(&p).unwrap();
        assert!(e0.n_contacts > 0);
        let big = supercell(&p, [2, 1, 3]).unwrap();
        assert_eq!(big.n(), 48);
        let e1 = packing::evaluate(&big).unwrap();
        assert_eq!(e1.n_contacts, 6 * e0.n_contacts);
        assert!((e1.energy - 6.0 * e0.energy).abs() < 1e-9 * e0.energy.abs().max(1e-300));
        assert!((e1.p_int - e0.p_int).abs() < 1e-9 * e0.p_int.abs());
        assert!((big.cell.volume() - 6.0 * p.cell.volume()).abs() < 1e-9 * big.cell.volume());
    }
}
