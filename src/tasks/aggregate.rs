//! The `aggregate` task kind: one study's task outputs gathered into the tables of issue 5
//! item 5 (`packings`, `ladder`, `shear_history`, `rdf`, `theta_ff`, `clusters`, `trace`,
//! `methods`; declared in `report::tables`), plus what the figures need beyond the tables.
//!
//! Outputs: `<table>.parquet` for each table (rows sorted by the table's keys, so the bytes
//! depend on the inputs only), `thumbnails.json` (lab-frame grains of one packing per
//! shape, s, N and cell, with each grain's face-face cluster size, for the cluster-coloured
//! thumbnails) and `shear.json` (per shear history: G, the yield step, the loop areas).
//!
//! No machine time enters these tables (they feed every figure, whose bytes and cache keys
//! must be the same on every machine): the cost of a method is its energy evaluations, and
//! the CPU seconds are the `timings` table's, joined by cache key (`super::timings`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use serde_json::{json, Value};

use pipeline::study::{CellMode, Minimizer, Shape};
use pipeline::task::{AnalyzeParams, AnalyzeShearParams, JamParams, PhiJParams, Realization, RelaxParams};
use pipeline::{InputArtifact, TaskKind, TaskSpec};
use report::tables::{ClusterRow, LadderRow, MethodRow, PackingRow, RdfRow, ShearRow, ThetaFfRow, TraceRow};
use report::Table;

use super::util::{cache_key, read_json, read_packing, write_json};

/// Labels shared by the rows of one realization.
struct Labels {
    shape: String,
    s: Option<f64>,
    n: u64,
    seed: u64,
    cell: String,
}

fn labels(r: &Realization) -> Labels {
    let (shape, s) = match r.shape {
        Shape::Tetrahedron => ("tetrahedron", None),
        Shape::Cube => ("cube", None),
        Shape::Sphere => ("sphere", None),
        Shape::Octahedral { s } => ("octahedral", Some(s)),
    };
    let cell = match r.cell {
        CellMode::Variable => "variable",
        CellMode::Fixed => "fixed-shape",
    };
    Labels { shape: shape.into(), s, n: r.n, seed: r.seed, cell: cell.into() }
}

/// The realization as a canonical string (serde_json maps are sorted), for matching tasks.
fn rkey(r: &Realization) -> String {
    serde_json::to_string(r).unwrap_or_default()
}

fn bits(h: &[f64]) -> Vec<u64> {
    h.iter().map(|p| p.to_bits()).collect()
}

/// A packing: a jam or relax output.
struct State<'a> {
    real: Realization,
    history: Vec<f64>,
    state: Value,
    input: &'a InputArtifact,
}

struct PhiJ {
    real: Realization,
    pressures: Vec<f64>,
    fit: Value,
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

fn s_of(v: &Value) -> String {
    v.as_str().unwrap_or("").to_string()
}

/// Run the aggregate of `study` over its tasks' outputs.
pub fn aggregate(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let study: pipeline::task::AggregateParams = task.params_as()?;
    let study = study.study;
    let engine_fp = env!("JAMFLOW_FP_ENGINE");
    let mut states: Vec<State> = Vec::new();
    let mut analyses: BTreeMap<(String, Vec<u64>), Value> = BTreeMap::new();
    let mut phijs: Vec<PhiJ> = Vec::new();
    let mut shears: Vec<(AnalyzeShearParams, Value, String)> = Vec::new();
    for i in inputs {
        let spec = TaskSpec { name: i.name.clone(), kind: i.kind, params: i.params.clone(), identity: String::new(), threads: 1, publish: None, studies: Vec::new() };
        match i.kind {
            TaskKind::Jam => {
                let p: JamParams = spec.params_as()?;
                states.push(State { real: p.realization, history: vec![p.p_ext], state: read_json(&i.file("state.json"))?, input: i });
            }
            TaskKind::Relax => {
                let p: RelaxParams = spec.params_as()?;
                let mut h = p.history.clone();
                h.push(p.p_ext);
                states.push(State { real: p.realization, history: h, state: read_json(&i.file("state.json"))?, input: i });
            }
            TaskKind::Analyze => {
                let p: AnalyzeParams = spec.params_as()?;
                analyses.insert((rkey(&p.realization), bits(&p.history)), read_json(&i.file("analysis.json"))?);
            }
            TaskKind::PhiJ => {
                let p: PhiJParams = spec.params_as()?;
                phijs.push(PhiJ { real: p.realization, pressures: p.pressures, fit: read_json(&i.file("phi_j.json"))? });
            }
            TaskKind::AnalyzeShear => {
                let p: AnalyzeShearParams = spec.params_as()?;
                shears.push((p, read_json(&i.file("shear_analysis.json"))?, cache_key(i)));
            }
            _ => {}
        }
    }
    // The best φ_J of a packing: the longest ladder through its history.
    let best_phi_j = |r: &Realization, h: &[f64]| -> Option<&PhiJ> {
        phijs
            .iter()
            .filter(|p| rkey(&p.real) == rkey(r) && p.pressures.len() >= h.len() && bits(&p.pressures[..h.len()]) == bits(h))
            .max_by_key(|p| p.pressures.len())
    };

    let mut packings = Vec::new();
    let mut ladder = Vec::new();
    let mut rdf = Vec::new();
    let mut theta = Vec::new();
    let mut clusters = Vec::new();
    let mut trace = Vec::new();
    let mut thumbs: BTreeMap<(String, String, u64, String), (u64, Value)> = BTreeMap::new();
    for st in &states {
        let l = labels(&st.real);
        let sum = &st.state["summary"];
        let rep = &st.state["report"];
        let p_ext = *st.history.last().unwrap_or(&f64::NAN);
        let pj = best_phi_j(&st.real, &st.history);
        let an = analyses.get(&(rkey(&st.real), bits(&st.history)));
        let key = cache_key(st.input);
        let iterations = u(&rep["iterations"]) + u(&st.state["precompression"]["iterations"]);
        let nem = an.map(|a| &a["nematic"]).filter(|n| !n.is_null());
        packings.push(PackingRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            p_ext,
            phi: f(&sum["phi"]),
            phi_j: pj.and_then(|p| p.fit["phi_j"].as_f64()),
            phi_j_err: pj.and_then(|p| p.fit["phi_j_stderr"].as_f64()),
            t_order: an.and_then(|a| a["translational_order"]["t"].as_f64()),
            t_order_literal: an.and_then(|a| a["translational_order"]["t_literal"].as_f64()),
            t_order_random: an.and_then(|a| a["translational_order"]["t_random"].as_f64()),
            t_bin_width: an.and_then(|a| a["translational_order"]["bin_width"].as_f64()),
            z: f(&sum["z"]),
            z_no_rattlers: an.map_or(f64::NAN, |a| f(&a["contacts"]["z_no_rattlers"])),
            z_ff: an.map_or(f64::NAN, |a| f(&a["contacts"]["z_ff"])),
            s2: nem.and_then(|n| n["order"]["s2"].as_f64()),
            s2_prime: nem.and_then(|n| n["order"]["s2_prime"].as_f64()),
            s2_random: nem.and_then(|n| n["baseline"]["s2_mean"].as_f64()),
            tau_max: f(&sum["tau_max"]),
            p_ratio: f(&sum["p_int_over_p_ext"]),
            enthalpy: f(&sum["enthalpy"]),
            iterations,
            status: s_of(&rep["status"]),
            code_fingerprint: engine_fp.to_string(),
            cache_key: key.clone(),
        });
        let used: Vec<u64> = pj.map(|p| p.fit["pressures_used"].as_array().cloned().unwrap_or_default().iter().map(|v| f(v).to_bits()).collect()).unwrap_or_default();
        ladder.push(LadderRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            step: st.history.len() as u64 - 1,
            p_ext,
            phi: f(&sum["phi"]),
            mean_depth: f(&sum["mean_depth"]),
            z: f(&sum["z"]),
            p_ratio: f(&sum["p_int_over_p_ext"]),
            in_fit: used.contains(&p_ext.to_bits()),
            iterations,
            status: s_of(&rep["status"]),
            cache_key: key.clone(),
        });
        if let Some(tr) = st.state.get("trace").filter(|t| !t.is_null() && st.history.len() == 1) {
            let names: Vec<String> = tr["names"].as_array().cloned().unwrap_or_default().iter().map(s_of).collect();
            let col = |n: &str| names.iter().position(|x| x == n);
            let (ip, ir, ih) = (col("phi"), col("p_int/p_ext"), col("H"));
            let obs = tr["observables"].as_array().cloned().unwrap_or_default();
            for (k, it) in tr["iteration"].as_array().cloned().unwrap_or_default().iter().enumerate() {
                let o = &obs[k];
                let get = |c: Option<usize>| c.map_or(f64::NAN, |c| f(&o[c]));
                trace.push(TraceRow {
                    study: study.clone(),
                    shape: l.shape.clone(),
                    s: l.s,
                    n: l.n,
                    seed: l.seed,
                    cell: l.cell.clone(),
                    p_ext,
                    iteration: u(it),
                    phi: get(ip),
                    p_ratio: get(ir),
                    enthalpy: get(ih),
                    grad_norm: f(&tr["residual"][k]),
                });
            }
        }
        let Some(a) = an else { continue };
        let rmin = f(&a["rdf"]["r_min_length"]);
        let g = a["rdf"]["g"].as_array().cloned().unwrap_or_default();
        for (k, r) in a["rdf"]["r"].as_array().cloned().unwrap_or_default().iter().enumerate() {
            rdf.push(RdfRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                p_ext,
                r: f(r) * rmin,
                r_over_rmin: f(r),
                g: f(&g[k]),
            });
        }
        let pdf = &a["theta_ff_pdf"];
        let dens = pdf["density"].as_array().cloned().unwrap_or_default();
        for (k, x) in pdf["x"].as_array().cloned().unwrap_or_default().iter().enumerate() {
            theta.push(ThetaFfRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                theta_deg: f(x),
                pdf: f(&dens[k]),
                bandwidth_deg: f(&pdf["bandwidth"]),
            });
        }
        for (k, c) in a["clusters"]["clusters"].as_array().cloned().unwrap_or_default().iter().enumerate() {
            clusters.push(ClusterRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                cluster: k as u64,
                size: u(&c["size"]),
                face_contacts: u(&c["n_edges"]),
                winding_rank: u(&c["winding_rank"]),
                percolating: u(&c["winding_rank"]) > 0,
            });
        }
        // One thumbnail per (shape, s, N, cell): the jammed packing of the smallest seed.
        if st.history.len() == 1 {
            let tk = (l.shape.clone(), format!("{:?}", l.s), l.n, l.cell.clone());
            if thumbs.get(&tk).is_none_or(|(seed, _)| l.seed < *seed) {
                let p = read_packing(&st.input.file("packing.xyz"))?;
                let h = p.cell.h();
                // Centroids wrapped into the cell (r = h~ (s - floor s)) so the thumbnail is the cell.
                let r: Vec<[f64; 3]> = p.s.iter().map(|s| h * s.map(|x| x - x.floor())).map(|v| [v.x, v.y, v.z]).collect();
                let q: Vec<[f64; 4]> = p.q.iter().map(|q| [q.w, q.i, q.j, q.k]).collect();
                let lattice: Vec<[f64; 3]> = (0..3).map(|c| [h[(0, c)], h[(1, c)], h[(2, c)]]).collect();
                thumbs.insert(
                    tk,
                    (
                        l.seed,
                        json!({
                            "shape": st.real.shape, "n": l.n, "seed": l.seed, "cell": l.cell, "s": l.s,
                            "phi_j": pj.and_then(|p| p.fit["phi_j"].as_f64()),
                            "lattice": lattice, "positions": r, "orientations": q,
                            "cluster_size": a["clusters"]["size_of_grain"],
                        }),
                    ),
                );
            }
        }
    }

    // Methods: one row per φ_J estimate (a run of a minimizer and its settings down a ladder).
    let mut methods = Vec::new();
    for p in &phijs {
        let l = labels(&p.real);
        let chain: Vec<&State> = states.iter().filter(|s| rkey(&s.real) == rkey(&p.real) && bits(&p.pressures[..s.history.len().min(p.pressures.len())]) == bits(&s.history)).collect();
        let iterations: u64 = chain.iter().map(|s| u(&s.state["report"]["iterations"]) + u(&s.state["precompression"]["iterations"])).sum();
        let evaluations: u64 = chain.iter().map(|s| u(&s.state["report"]["evaluations"]) + u(&s.state["precompression"]["evaluations"])).sum();
        let mut ordered = chain.clone();
        ordered.sort_by_key(|s| s.history.len());
        let task_keys = ordered.iter().map(|s| cache_key(s.input)).collect::<Vec<_>>().join(";");
        let converged = chain.len() == p.pressures.len() && chain.iter().all(|s| s.state["report"]["status"] == "converged");
        let last = chain.iter().max_by_key(|s| s.history.len());
        let pr = &p.real.protocol;
        let minimizer = match pr.minimizer {
            Minimizer::Lbfgs => "lbfgs",
            Minimizer::Fire => "fire",
            Minimizer::Cg => "cg",
        };
        methods.push((
            p,
            MethodRow {
                study: study.clone(),
                shape: l.shape.clone(),
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                minimizer: minimizer.into(),
                settings: format!(
                    "gradient={:e};stress={:e};ladder={};fit_points={};max_iterations={};preconditioning={};lbfgs_memory={}",
                    pr.tolerances.gradient,
                    pr.tolerances.stress,
                    p.pressures.len(),
                    p.fit["fit_points"],
                    pr.max_iterations,
                    pr.preconditioning,
                    pr.lbfgs_memory
                ),
                lbfgs_memory: (pr.minimizer == Minimizer::Lbfgs).then_some(pr.lbfgs_memory),
                tolerance: pr.tolerances.gradient,
                ladder_len: p.pressures.len() as u64,
                p_ext: p.pressures.iter().copied().fold(f64::INFINITY, f64::min),
                iterations,
                evaluations,
                task_keys,
                converged,
                status: last.map(|s| s_of(&s.state["report"]["status"])).unwrap_or_default(),
                phi_j: p.fit["phi_j"].as_f64(),
                phi_j_error: None,
            },
        ));
    }
    // Reference of each packing (shape, s, N, seed, cell): its tightest run — smallest
    // gradient tolerance, then the longest ladder, then L-BFGS first, then the smallest L-BFGS
    // memory (a fixed choice among memories, which reach different jammed states: the table's
    // φ_J errors between memories measure that protocol dependence, not an inaccuracy).
    let refs: BTreeMap<String, f64> = {
        let mut best: BTreeMap<String, (f64, i64, u8, u64, f64)> = BTreeMap::new();
        for (p, m) in &methods {
            let Some(phi) = m.phi_j else { continue };
            let k = packing_key(&p.real);
            let rank = (m.tolerance, -(m.ladder_len as i64), u8::from(m.minimizer != "lbfgs"), m.lbfgs_memory.unwrap_or(0), phi);
            let e = best.entry(k).or_insert(rank);
            if (rank.0, rank.1, rank.2, rank.3) < (e.0, e.1, e.2, e.3) {
                *e = rank;
            }
        }
        best.into_iter().map(|(k, v)| (k, v.4)).collect()
    };
    let methods: Vec<MethodRow> = methods
        .into_iter()
        .map(|(p, mut m)| {
            m.phi_j_error = match (m.phi_j, refs.get(&packing_key(&p.real))) {
                (Some(a), Some(b)) => Some((a - b).abs()),
                _ => None,
            };
            m
        })
        .collect();

    let mut shear_rows = Vec::new();
    let mut shear_extra = Vec::new();
    for (p, a, key) in &shears {
        let l = labels(&p.realization);
        let protocol = match p.schedule {
            pipeline::study::ShearSchedule::Oscillatory { .. } => "oscillatory",
            pipeline::study::ShearSchedule::Ramp { .. } => "ramp",
        };
        for (k, st) in a["steps"].as_array().cloned().unwrap_or_default().iter().enumerate() {
            shear_rows.push(ShearRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                protocol: protocol.into(),
                step: k as u64,
                t: f(&st["pseudo_time"]),
                p_ext: p.p_ext,
                dtau_xy: f(&st["dtau_xy"]),
                tau_xy: f(&st["tau_xy"]),
                eps_xy: f(&st["eps_xy"]),
                eps_v: f(&st["eps_v"]),
                sigma_int_xy: f(&st["sigma_int_xy"]),
                phi: f(&st["phi"]),
                z_ff: f(&st["z_ff"]),
                s2: st["s2"].as_f64(),
                iterations: u(&st["iterations"]),
                status: s_of(&st["status"]),
                cache_key: key.clone(),
            });
        }
        shear_extra.push(json!({
            "shape": l.shape, "s": l.s, "n": l.n, "seed": l.seed, "cell": l.cell, "protocol": protocol,
            "schedule": p.schedule.name(), "p_ext": p.p_ext,
            "modulus": a["modulus"], "yield_index": a["yield_index"], "yield_dtau_over_p": a["yield_dtau_over_p"], "loops": a["loops"],
        }));
    }

    let tables = [
        Table::from_rows(&packings),
        Table::from_rows(&ladder),
        Table::from_rows(&shear_rows),
        Table::from_rows(&rdf),
        Table::from_rows(&theta),
        Table::from_rows(&clusters),
        Table::from_rows(&trace),
        Table::from_rows(&methods),
    ];
    for t in &tables {
        t.sorted().write_parquet(out)?;
    }
    let thumbs: Vec<Value> = thumbs.into_values().map(|(_, v)| v).collect();
    write_json(&out.join("thumbnails.json"), &Value::Array(thumbs))?;
    write_json(&out.join("shear.json"), &Value::Array(shear_extra))
}

/// A realization without its protocol: the physical packing a method comparison varies the
/// method of.
fn packing_key(r: &Realization) -> String {
    serde_json::to_string(&json!({ "shape": r.shape, "n": r.n, "seed": r.seed, "cell": r.cell })).unwrap_or_default()
}
