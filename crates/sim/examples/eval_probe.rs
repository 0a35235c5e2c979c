//! Thread-speedup probe of one enthalpy + gradient evaluation (`sim::Enthalpy::eval`) on the
//! jammed packings the bench caches, and of its parts.
//!
//! `cargo run --release -p sim --example eval_probe -- [DIR] [SECONDS] [REPEATS]`
//! (DIR default `/tmp/jamflow-bench`, holding `{tetrahedron,cube,octahedral_0.5}-n100-*.xyz`;
//! SECONDS of one-thread work per sample, default 0.3; REPEATS default 7). N = 400 and 1600
//! are the 2x2x1 and 4x2x2 supercells, as in `jamflow bench evaluate`. Per case it prints the
//! median wall time of `eval` on 1 and 2 threads, the median of the per-repeat speedups, the
//! same for `packing::evaluate_pairs` alone, and the serial kernel-only time (the bare
//! overlap calls over the pairs within range), all interleaved within each repeat.
//! Environment: `ONLY=tet|cube|oct` one shape; `PROFILE=N` only loops `eval` on the case of N
//! grains (for perf / callgrind), on a pool of `PTHREADS` (1 or 2, default 1) threads.

use std::time::Instant;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use packing::Packing;
use sim::minimize::Objective;
use sim::{Enthalpy, EnthalpyConfig, ExternalStress};

fn supercell(p: &Packing, m: [usize; 3]) -> Packing {
    let h = *p.cell.h() * Matrix3::from_diagonal(&Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64));
    let (cell, r) = cell::Cell::from_lattice_vectors_with_rotation(h).unwrap();
    let rot = UnitQuaternion::from_matrix(&r);
    let (mut s, mut q) = (Vec::new(), Vec::new());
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
    let mut out = Packing::new(p.shape.clone(), cell, s, q).unwrap();
    out.y = p.y;
    out.vp = p.vp;
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dir = a.get(1).cloned().unwrap_or_else(|| "/tmp/jamflow-bench".into());
    let secs: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.3);
    let repeats: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(7);
    let only: Option<String> = std::env::var("ONLY").ok();
    let pools: Vec<_> = (1..=2).map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
    for shape in ["tetrahedron", "cube", "octahedral_0.5"] {
        if only.as_deref().is_some_and(|o| !shape.starts_with(o)) {
            continue;
        }
        let path = format!("{dir}/{shape}-n100-p1e-4-seed1-v0.1.0.xyz");
        let base = packing::xyz::from_xyz(&std::fs::read_to_string(&path).expect("cached jam")).unwrap();
        for m in [[1, 1, 1], [2, 2, 1], [4, 2, 2]] {
            let p = if m == [1, 1, 1] { base.clone() } else { supercell(&base, m) };
            let n = p.n();
            let rc = p.shape.circumradius();
            let cfg = EnthalpyConfig::default();
            let nl = cell::NeighborList::build(&p.cell, &p.s, 2.0 * rc, cfg.skin_factor * rc).unwrap();
            let pairs = nl.pairs().to_vec();
            let mut obj = Enthalpy::new(p.clone(), ExternalStress::hydrostatic(1e-4), cfg).unwrap();
            let x = obj.initial_x();
            let mut g = vec![0.0; x.len()];
            let h0 = obj.eval(&x, &mut g);
            let t = Instant::now();
            obj.eval(&x, &mut g);
            let reps = ((secs / t.elapsed().as_secs_f64()).ceil() as usize).clamp(1, 100_000);
            if let Some(k) = std::env::var("PROFILE").ok().and_then(|v| v.parse::<usize>().ok()) {
                // Profile mode: one case (N = PROFILE), eval only, on PTHREADS threads.
                if k != n {
                    continue;
                }
                let threads: usize = std::env::var("PTHREADS").ok().and_then(|v| v.parse().ok()).unwrap_or(1).clamp(1, 2);
                let t = Instant::now();
                pools[threads - 1].install(|| {
                    for _ in 0..reps * repeats {
                        std::hint::black_box(obj.eval(std::hint::black_box(&x), &mut g));
                    }
                });
                println!("{shape} N={n}: {} evals, {:.3} ms each", reps * repeats, t.elapsed().as_secs_f64() * 1e3 / (reps * repeats) as f64);
                continue;
            }
            let close: Vec<_> = nl.pairs_in_range(&p.cell, &p.s).collect();
            let hm = p.cell.h();
            // [eval 1T, eval 2T, evaluate_pairs 1T, evaluate_pairs 2T, kernel only, kernel only 2T]
            let mut w: Vec<Vec<f64>> = vec![Vec::new(); 7];
            let kernel_call = |(pr, d): &(cell::ImagePair, nalgebra::Vector3<f64>)| {
                let ra = hm * p.s[pr.i as usize];
                let pa = geom::Pose::new(ra, p.q[pr.i as usize]);
                let pb = geom::Pose::new(ra + d, p.q[pr.j as usize]);
                geom::overlap(&p.shape, &pa, &p.shape, &pb).unwrap().map_or(0.0, |o| o.volume)
            };
            for rep in 0..repeats {
                let order: Vec<usize> = if rep % 2 == 0 { vec![0, 1, 2, 3, 4, 5, 6] } else { vec![6, 5, 4, 3, 2, 1, 0] };
                for k in order {
                    let t = Instant::now();
                    match k {
                        0 | 1 => pools[k].install(|| {
                            for _ in 0..reps {
                                let h = obj.eval(std::hint::black_box(&x), &mut g);
                                assert_eq!(h.to_bits(), h0.to_bits());
                            }
                        }),
                        2 | 3 => pools[k - 2].install(|| {
                            for _ in 0..reps {
                                std::hint::black_box(packing::evaluate_pairs(&p, &pairs).unwrap());
                            }
                        }),
                        4 => {
                            for _ in 0..reps {
                                std::hint::black_box(close.iter().map(kernel_call).sum::<f64>());
                            }
                        }
                        // The bare kernel calls split once into two halves (rayon::join): no
                        // scheduling beyond one fork.
                        6 => pools[1].install(|| {
                            for _ in 0..reps {
                                let (a, b) = close.split_at(close.len() / 2);
                                std::hint::black_box(rayon::join(
                                    || a.iter().map(kernel_call).sum::<f64>(),
                                    || b.iter().map(kernel_call).sum::<f64>(),
                                ));
                            }
                        }),
                        // The bare kernel calls on two threads in chunks of 64 pairs, per-chunk sums
                        // (the ideal of the parallel phase: no contact lists, no accumulation).
                        _ => pools[1].install(|| {
                            use rayon::prelude::*;
                            for _ in 0..reps {
                                std::hint::black_box(
                                    close.par_chunks(64).map(|c| c.iter().map(kernel_call).sum::<f64>()).sum::<f64>(),
                                );
                            }
                        }),
                    }
                    w[k].push(t.elapsed().as_secs_f64() / reps as f64 * 1e3);
                }
            }
            let mut sp_eval: Vec<f64> = w[0].iter().zip(&w[1]).map(|(a, b)| a / b).collect();
            let mut sp_ep: Vec<f64> = w[2].iter().zip(&w[3]).map(|(a, b)| a / b).collect();
            let mut sp_k: Vec<f64> = w[4].iter().zip(&w[5]).map(|(a, b)| a / b).collect();
            let mut sp_j: Vec<f64> = w[4].iter().zip(&w[6]).map(|(a, b)| a / b).collect();
            let mut med: Vec<f64> = w.iter().map(|v| median(&mut v.clone())).collect();
            let ld = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
            println!(
                "{shape:>14} N={n:<5} reps={reps:<5} eval 1T {:.3} 2T {:.3} ms speedup {:.3} | evaluate_pairs 1T {:.3} 2T {:.3} speedup {:.3} | kernel {:.3} 2T {:.3} speedup {:.3} join2 {:.3} | serial eval-kernel {:.1}% | load {}",
                med[0],
                med[1],
                median(&mut sp_eval),
                med[2],
                med[3],
                median(&mut sp_ep),
                med[4],
                med[5],
                median(&mut sp_k),
                median(&mut sp_j),
                100.0 * (med[0] - med[4]) / med[0],
                ld.split_whitespace().next().unwrap_or("?"),
            );
            med.clear();
        }
    }
}
