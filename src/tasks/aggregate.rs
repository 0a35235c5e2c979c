//! The `aggregate` task kind: one study's task outputs gathered into the result tables
//! (`packings`, `ladder`, `shear_history`, `shear_summary`, `rdf`, `theta_ff`,
//! `clusters`, `trace`, `methods`; declared in `report::result_tables`), plus what the figures need
//! beyond the tables.
//!
//! Outputs: `<table>.parquet` for each table (rows sorted by the table's keys, so the bytes
//! depend on the inputs only), `thumbnails.json` (lab-frame grains of one packing per
//! shape, s, N and cell, with each grain's face-face cluster size, for the cluster-coloured
//! thumbnails) and `shear.json` (per shear history: G, the yield bracket, the loop areas; the
//! figures read G and the yield from the typed `shear_summary` table).
//!
//! No machine time enters these tables (they feed every figure, whose bytes and cache keys
//! must be the same on every machine): the cost of a method is its energy evaluations, and
//! the CPU seconds are the `timings` table's, joined by cache key (`super::timings`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use serde_json::{json, Value};

use pipeline::study::{CellMode, Minimizer, Shape, StopRule};
use pipeline::task::{
    AnalyzeParams, AnalyzeShearParams, JamParams, PhiJParams, Realization, RelaxParams,
};
use pipeline::{InputArtifact, TaskKind, TaskSpec};
use report::result_tables::{
    ClusterRow, LadderRow, MethodRow, PackingRow, RdfRow, ShearRow, ShearSummaryRow, ThetaFfRow,
    TraceRow,
};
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
/// The stop rule is left out: a jam's parameters carry the residual rule whatever its
/// ladder's rule (the plan normalizes it, so protocols differing only there share jams), and
/// the jam must still match its own ladder, fits and analyses.
fn realization_key(r: &Realization) -> String {
    let mut r = r.clone();
    r.protocol.stop = pipeline::study::StopRule::Residuals;
    serde_json::to_string(&r).unwrap_or_default()
}

/// Whether the packing `s` belongs to the run of `r`: the same realization, and, for a ladder
/// rung, the same stop rule (a jam's history is its one pressure; it serves every stop rule).
fn in_run(s: &StepOutput, r: &Realization) -> bool {
    realization_key(&s.real) == realization_key(r)
        && (s.history.len() == 1 || s.real.protocol.stop == r.protocol.stop)
}

fn bits(h: &[f64]) -> Vec<u64> {
    h.iter().map(|p| p.to_bits()).collect()
}

/// One step of a ladder (step 0 the jam, step k its k-th relax): the task's realization,
/// its pressures so far, its `state.json` and the task input it came from.
struct StepOutput<'a> {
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
    let mut steps: Vec<StepOutput> = Vec::new();
    let mut analyses: BTreeMap<(String, Vec<u64>), Value> = BTreeMap::new();
    let mut phijs: Vec<PhiJ> = Vec::new();
    let mut shears: Vec<(AnalyzeShearParams, Value, String)> = Vec::new();
    for i in inputs {
        let spec = TaskSpec {
            name: i.name.clone(),
            kind: i.kind,
            params: i.params.clone(),
            identity: String::new(),
            threads: 1,
            publish: None,
            studies: Vec::new(),
        };
        match i.kind {
            TaskKind::Jam => {
                let p: JamParams = spec.params_as()?;
                steps.push(StepOutput {
                    real: p.realization,
                    history: vec![p.p_ext],
                    state: read_json(&i.file("state.json"))?,
                    input: i,
                });
            }
            TaskKind::Relax => {
                let p: RelaxParams = spec.params_as()?;
                let mut h = p.history.clone();
                h.push(p.p_ext);
                steps.push(StepOutput {
                    real: p.realization,
                    history: h,
                    state: read_json(&i.file("state.json"))?,
                    input: i,
                });
            }
            TaskKind::Analyze => {
                let p: AnalyzeParams = spec.params_as()?;
                analyses.insert(
                    (realization_key(&p.realization), bits(&p.history)),
                    read_json(&i.file("analysis.json"))?,
                );
            }
            TaskKind::PhiJ => {
                let p: PhiJParams = spec.params_as()?;
                phijs.push(PhiJ {
                    real: p.realization,
                    pressures: p.pressures,
                    fit: read_json(&i.file("phi_j.json"))?,
                });
            }
            TaskKind::AnalyzeShear => {
                let p: AnalyzeShearParams = spec.params_as()?;
                shears.push((p, read_json(&i.file("shear_analysis.json"))?, cache_key(i)));
            }
            _ => {}
        }
    }
    // The best φ_J of a packing: the longest ladder through its history, run by the rung's
    // own stop rule; a jam that several stop rules share takes the residual rule's.
    let best_phi_j = |step: &StepOutput| -> Option<&PhiJ> {
        let h = &step.history;
        phijs
            .iter()
            .filter(|p| {
                in_run(step, &p.real)
                    && p.pressures.len() >= h.len()
                    && bits(&p.pressures[..h.len()]) == bits(h)
            })
            .max_by_key(|p| (p.pressures.len(), p.real.protocol.stop == StopRule::Residuals))
    };

    let mut packings = Vec::new();
    let mut ladder = Vec::new();
    let mut rdf = Vec::new();
    let mut theta = Vec::new();
    let mut clusters = Vec::new();
    let mut trace = Vec::new();
    let mut thumbs: BTreeMap<(String, String, u64, String), (u64, Value)> = BTreeMap::new();
    for step in &steps {
        let l = labels(&step.real);
        let sum = &step.state["summary"];
        let rep = &step.state["report"];
        let p_ext = *step.history.last().unwrap_or(&f64::NAN);
        let phi_j_fit = best_phi_j(step);
        let analysis = analyses.get(&(realization_key(&step.real), bits(&step.history)));
        let key = cache_key(step.input);
        let iterations = u(&rep["iterations"]) + u(&step.state["precompression"]["iterations"]);
        let fit = phi_j_fit.map(|p| FitRungs::read(&p.fit));
        let freed = CellFreedJson::read(&step.state["cell_freed"]);
        let nematic = analysis.map(|a| NematicJson::read(&a["nematic"])).unwrap_or_default();
        packings.push(PackingRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            p_ext,
            phi: f(&sum["phi"]),
            phi_j: phi_j_fit.and_then(|p| p.fit["phi_j"].as_f64()),
            phi_j_err: phi_j_fit.and_then(|p| p.fit["phi_j_stderr"].as_f64()),
            phi_j_reliable: fit.as_ref().and_then(|r| r.reliable),
            phi_j_rungs_used: fit.as_ref().map(|r| r.used.len() as u64),
            phi_j_pressures_used: fit.as_ref().map(FitRungs::pressures_text),
            t_order: analysis.and_then(|a| a["translational_order"]["t"].as_f64()),
            t_order_literal: analysis.and_then(|a| a["translational_order"]["t_literal"].as_f64()),
            t_order_random: analysis.and_then(|a| a["translational_order"]["t_random"].as_f64()),
            t_bin_width: analysis.and_then(|a| a["translational_order"]["bin_width"].as_f64()),
            z: f(&sum["z"]),
            z_no_rattlers: analysis.map_or(f64::NAN, |a| f(&a["contacts"]["z_no_rattlers"])),
            z_ff: analysis.map_or(f64::NAN, |a| f(&a["contacts"]["z_ff"])),
            s2_lambda_q: nematic.order.lambda_q,
            s2_prime: nematic.order.prime,
            s2_literal: nematic.order.literal,
            s2_lambda_q_random: nematic.random.lambda_q,
            s2_lambda_q_random_sd: nematic.random_sd.lambda_q,
            s2_prime_random: nematic.random.prime,
            s2_prime_random_sd: nematic.random_sd.prime,
            s2_literal_random: nematic.random.literal,
            s2_literal_random_sd: nematic.random_sd.literal,
            tau_max: f(&sum["tau_max"]),
            p_ratio: f(&sum["p_int_over_p_ext"]),
            cell_freed_iteration: freed.as_ref().and_then(|c| c.iteration),
            cell_freed_phi: freed.as_ref().and_then(|c| c.phi),
            cell_freed_z: freed.as_ref().and_then(|c| c.z),
            cell_freed_p_ratio: freed.as_ref().and_then(|c| c.p_ratio),
            cell_freed_reason: freed.as_ref().and_then(|c| c.reason.clone()),
            enthalpy: f(&sum["enthalpy"]),
            iterations,
            status: s_of(&rep["status"]),
            code_fingerprint: engine_fp.to_string(),
            cache_key: key.clone(),
        });
        ladder.push(LadderRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            step: step.history.len() as u64 - 1,
            p_ext,
            phi: f(&sum["phi"]),
            mean_depth: f(&sum["mean_depth"]),
            z: f(&sum["z"]),
            p_ratio: f(&sum["p_int_over_p_ext"]),
            in_fit: fit.as_ref().is_some_and(|r| r.uses(p_ext)),
            iterations,
            status: s_of(&rep["status"]),
            cache_key: key.clone(),
        });
        if let Some(tr) =
            step.state.get("trace").filter(|t| !t.is_null() && step.history.len() == 1)
        {
            trace.extend(trace_rows(&study, &l, p_ext, tr));
        }
        let Some(a) = analysis else { continue };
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
        for (k, c) in
            a["clusters"]["clusters"].as_array().cloned().unwrap_or_default().iter().enumerate()
        {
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
        if step.history.len() == 1 {
            let tk = (l.shape.clone(), format!("{:?}", l.s), l.n, l.cell.clone());
            if thumbs.get(&tk).is_none_or(|(seed, _)| l.seed < *seed) {
                let p = read_packing(&step.input.file("packing.xyz"))?;
                let h = p.cell.h();
                // Centroids wrapped into the cell (r = h~ (s - floor s)) so the thumbnail is the cell.
                let r: Vec<[f64; 3]> =
                    p.s.iter()
                        .map(|s| h * s.map(|x| x - x.floor()))
                        .map(|v| [v.x, v.y, v.z])
                        .collect();
                let q: Vec<[f64; 4]> = p.q.iter().map(|q| [q.w, q.i, q.j, q.k]).collect();
                let lattice: Vec<[f64; 3]> =
                    (0..3).map(|c| [h[(0, c)], h[(1, c)], h[(2, c)]]).collect();
                thumbs.insert(
                    tk,
                    (
                        l.seed,
                        json!({
                            "shape": step.real.shape, "n": l.n, "seed": l.seed, "cell": l.cell, "s": l.s,
                            "phi_j": phi_j_fit.and_then(|p| p.fit["phi_j"].as_f64()),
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
        let chain: Vec<&StepOutput> = steps
            .iter()
            .filter(|s| {
                in_run(s, &p.real)
                    && bits(&p.pressures[..s.history.len().min(p.pressures.len())])
                        == bits(&s.history)
            })
            .collect();
        let iterations: u64 = chain
            .iter()
            .map(|s| {
                u(&s.state["report"]["iterations"]) + u(&s.state["precompression"]["iterations"])
            })
            .sum();
        let evaluations: u64 = chain
            .iter()
            .map(|s| {
                u(&s.state["report"]["evaluations"]) + u(&s.state["precompression"]["evaluations"])
            })
            .sum();
        let mut ordered = chain.clone();
        ordered.sort_by_key(|s| s.history.len());
        let task_keys = ordered.iter().map(|s| cache_key(s.input)).collect::<Vec<_>>().join(";");
        let converged = chain.len() == p.pressures.len()
            && chain.iter().all(|s| {
                matches!(s.state["report"]["status"].as_str(), Some("converged" | "settled"))
            });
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
                    "gradient={:e};stress={:e};ladder={};fit_points={};max_iterations={};preconditioning={};lbfgs_memory={};stop={}",
                    pr.tolerances.gradient,
                    pr.tolerances.stress,
                    p.pressures.len(),
                    p.fit["fit_points"],
                    pr.max_iterations,
                    pr.preconditioning,
                    pr.lbfgs_memory,
                    pr.stop.as_str()
                ),
                stop: pr.stop.as_str().into(),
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
    // gradient tolerance, then the longest ladder, then rungs stopped on residuals (the
    // settle rule stops earlier), then L-BFGS first, then the smallest L-BFGS memory (a fixed
    // choice among memories, which reach different jammed states: the table's φ_J errors
    // between memories measure that protocol dependence, not an inaccuracy).
    let refs: BTreeMap<String, f64> = {
        // (tolerance, −ladder length, not residuals, not L-BFGS, memory): smallest is tightest.
        type Rank = (f64, i64, u8, u8, u64);
        let mut best: BTreeMap<String, (Rank, f64)> = BTreeMap::new();
        for (p, m) in &methods {
            let Some(phi) = m.phi_j else { continue };
            let k = packing_key(&p.real);
            let rank = (
                m.tolerance,
                -(m.ladder_len as i64),
                u8::from(p.real.protocol.stop != StopRule::Residuals),
                u8::from(m.minimizer != "lbfgs"),
                m.lbfgs_memory.unwrap_or(0),
            );
            let e = best.entry(k).or_insert((rank, phi));
            if rank < e.0 {
                *e = (rank, phi);
            }
        }
        best.into_iter().map(|(k, v)| (k, v.1)).collect()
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
    let mut shear_summaries = Vec::new();
    for (p, a, key) in &shears {
        let l = labels(&p.realization);
        let protocol = protocol_name(&p.schedule);
        for (k, shear_step) in a["steps"].as_array().cloned().unwrap_or_default().iter().enumerate()
        {
            shear_rows.push(ShearRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                protocol: protocol.into(),
                step: k as u64,
                t: f(&shear_step["pseudo_time"]),
                p_ext: p.p_ext,
                dtau_xy: f(&shear_step["dtau_xy"]),
                tau_xy: f(&shear_step["tau_xy"]),
                eps_xy: f(&shear_step["eps_xy"]),
                eps_v: f(&shear_step["eps_v"]),
                sigma_int_xy: f(&shear_step["sigma_int_xy"]),
                phi: f(&shear_step["phi"]),
                z_ff: f(&shear_step["z_ff"]),
                s2_lambda_q: shear_step["s2"].as_f64(),
                s2_prime: shear_step["s2"]
                    .as_f64()
                    .and_then(|x| S2Conventions::from_lambda_q(x).prime),
                s2_literal: shear_step["s2"]
                    .as_f64()
                    .and_then(|x| S2Conventions::from_lambda_q(x).literal),
                iterations: u(&shear_step["iterations"]),
                status: s_of(&shear_step["status"]),
                stable: shear_step["stable"].as_bool().unwrap_or(false),
                strain_jump: shear_step["strain_jump"].as_f64(),
                cache_key: key.clone(),
            });
        }
        shear_summaries.push(shear_summary(&study, p, a, key));
        shear_extra.push(json!({
            "shape": l.shape, "s": l.s, "n": l.n, "seed": l.seed, "cell": l.cell, "protocol": protocol,
            "schedule": p.schedule.name(), "p_ext": p.p_ext,
            "modulus": a["modulus"], "yield": a["yield"], "loops": a["loops"],
            // The first unstable step and its stress: the upper end of the bracket in `yield`.
            "yield_index": a["yield"]["index"], "yield_dtau_over_p": a["yield"]["first_unstable_over_p"],
        }));
    }

    let tables = [
        Table::from_rows(&packings),
        Table::from_rows(&ladder),
        Table::from_rows(&shear_rows),
        Table::from_rows(&shear_summaries),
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

/// `oscillatory` or `ramp`: the `protocol` label of the shear tables.
fn protocol_name(s: &pipeline::study::ShearSchedule) -> &'static str {
    match s {
        pipeline::study::ShearSchedule::Oscillatory { .. } => "oscillatory",
        pipeline::study::ShearSchedule::Ramp { .. } => "ramp",
    }
}

/// The `shear_summary` row of one analysed shear history (`a`: its `shear_analysis.json`).
fn shear_summary(study: &str, p: &AnalyzeShearParams, a: &Value, key: &str) -> ShearSummaryRow {
    let l = labels(&p.realization);
    let steps = a["steps"].as_array().map_or(&[][..], Vec::as_slice);
    let y = &a["yield"];
    ShearSummaryRow {
        study: study.to_string(),
        shape: l.shape,
        s: l.s,
        n: l.n,
        seed: l.seed,
        cell: l.cell,
        protocol: protocol_name(&p.schedule).into(),
        schedule: p.schedule.name().into(),
        p_ext: p.p_ext,
        steps: steps.len() as u64,
        max_dtau_over_p: steps
            .iter()
            .map(|step| f(&step["dtau_xy"]).abs() / p.p_ext)
            .fold(0.0, f64::max),
        modulus: a["modulus"]["slope"].as_f64(),
        yielded: y.is_object(),
        yield_reason: y["reason"].as_str().map(String::from),
        yield_step: y["index"].as_u64(),
        yield_t: y["index"]
            .as_u64()
            .and_then(|k| steps.get(k as usize))
            .and_then(|step| step["pseudo_time"].as_f64()),
        tau_y_last_stable_over_p: y["last_stable_over_p"].as_f64(),
        tau_y_first_unstable_over_p: y["first_unstable_over_p"].as_f64(),
        tau_y_bracketed: y["bracketed"].as_bool(),
        yield_strain_jump: y["strain_jump"].as_f64(),
        cache_key: key.to_string(),
    }
}

/// What a φ_J fit says of its rungs: the pressures that entered the fit and whether the fit is
/// reliable. `phi_j.json` lists `rungs` (`p_ext`, `used`, ...) and `reliable` (false when fewer
/// than 3 converged rungs entered); files without them give the pressures from
/// `pressures_used` and no flag.
#[derive(Debug, Clone, PartialEq)]
struct FitRungs {
    used: Vec<f64>,
    reliable: Option<bool>,
}

impl FitRungs {
    fn read(fit: &Value) -> Self {
        let used = match fit["rungs"].as_array() {
            Some(rungs) => rungs
                .iter()
                .filter(|r| r["used"].as_bool() == Some(true))
                .map(|r| f(&r["p_ext"]))
                .collect(),
            None => fit["pressures_used"]
                .as_array()
                .map(|v| v.iter().map(f).collect())
                .unwrap_or_default(),
        };
        FitRungs { used, reliable: fit["reliable"].as_bool() }
    }
    fn uses(&self, p_ext: f64) -> bool {
        self.used.iter().any(|p| p.to_bits() == p_ext.to_bits())
    }
    /// The used pressures joined by ';' in ladder order (`{:e}`: 1e-4;5e-5).
    fn pressures_text(&self) -> String {
        self.used.iter().map(|p| format!("{p:e}")).collect::<Vec<_>>().join(";")
    }
}

/// The state of the cell when a variable-cell jam freed its shape (`state.json`'s
/// `cell_freed`: iteration, phi, z, p_int_over_p_ext, reason); `None` when null or absent.
#[derive(Debug, Clone, PartialEq)]
struct CellFreedJson {
    iteration: Option<u64>,
    phi: Option<f64>,
    z: Option<f64>,
    p_ratio: Option<f64>,
    reason: Option<String>,
}

impl CellFreedJson {
    fn read(v: &Value) -> Option<Self> {
        let o = v.as_object()?;
        let reason = o
            .get("reason")
            .filter(|r| !r.is_null())
            .map(|r| r.as_str().map_or_else(|| r.to_string(), str::to_string));
        Some(CellFreedJson {
            iteration: o.get("iteration").and_then(Value::as_u64),
            phi: o.get("phi").and_then(Value::as_f64),
            z: o.get("z").and_then(Value::as_f64),
            p_ratio: o.get("p_int_over_p_ext").and_then(Value::as_f64),
            reason,
        })
    }
}

/// One value of S2 in the three conventions of `analysis::nematic`: λ_max(Q) (standard
/// uniaxial, `s2`), 2 λ_max(Q′) − 1 (`s2_prime`) and 2 λ_max(Q) − 1 (the paper's formula taken
/// literally, `s2_literal`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct S2Conventions {
    lambda_q: Option<f64>,
    prime: Option<f64>,
    literal: Option<f64>,
}

impl S2Conventions {
    /// The three from λ_max(Q): with Q = (3/2) Q′ − I/2, λ_max(Q′) = (2 λ + 1)/3, so
    /// S2′ = (4 λ − 1)/3 and S2_literal = 2 λ − 1 (`analysis::nematic`'s definitions). Used
    /// where only λ_max(Q) is recorded (the shear analysis' per-step `s2`).
    fn from_lambda_q(l: f64) -> Self {
        S2Conventions {
            lambda_q: Some(l),
            prime: Some((4.0 * l - 1.0) / 3.0),
            literal: Some(2.0 * l - 1.0),
        }
    }
    /// The three read from `o` under the keys `<stem>`, `<stem>_prime`, `<stem>_literal` plus
    /// `suffix` (the analysis' order: "s2", ""; its baseline: "s2", "_mean" or "_std").
    fn read(o: &Value, suffix: &str) -> Self {
        let g = |k: &str| o[format!("{k}{suffix}")].as_f64();
        S2Conventions { lambda_q: g("s2"), prime: g("s2_prime"), literal: g("s2_literal") }
    }
}

/// A packing's nematic order and the random baseline at its N (mean and sample sd over the
/// draws), each in the three conventions; all `None` for shapes without cubic symmetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct NematicJson {
    order: S2Conventions,
    random: S2Conventions,
    random_sd: S2Conventions,
}

impl NematicJson {
    /// From `analysis.json`'s `nematic` (`order`, `baseline`; null when absent).
    fn read(n: &Value) -> Self {
        NematicJson {
            order: S2Conventions::read(&n["order"], ""),
            random: S2Conventions::read(&n["baseline"], "_mean"),
            random_sd: S2Conventions::read(&n["baseline"], "_std"),
        }
    }
}

/// The rows of a jam's minimization trace (Fig. 1c). `tr` is `state.json`'s `trace`: parallel
/// arrays `iteration`, `residual`, `observables` (rows of values named by `names`: "phi",
/// "p_int/p_ext", "H" and, when recorded, "delta") and `stage` (0 = fixed-shape
/// precompression, 1 = final minimization); a trace without `stage` is all stage 1.
fn trace_rows(study: &str, l: &Labels, p_ext: f64, tr: &Value) -> Vec<TraceRow> {
    let names: Vec<String> =
        tr["names"].as_array().map(|v| v.iter().map(s_of).collect()).unwrap_or_default();
    let col = |n: &str| names.iter().position(|x| x == n);
    let (ip, ir, ih, id) = (col("phi"), col("p_int/p_ext"), col("H"), col("delta"));
    let empty = Vec::new();
    let obs = tr["observables"].as_array().unwrap_or(&empty);
    let iterations = tr["iteration"].as_array().unwrap_or(&empty);
    iterations
        .iter()
        .enumerate()
        .map(|(k, it)| {
            let o = obs.get(k).unwrap_or(&Value::Null);
            let get = |c: Option<usize>| c.map_or(f64::NAN, |c| f(&o[c]));
            TraceRow {
                study: study.to_string(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                p_ext,
                iteration: u(it),
                stage: tr["stage"][k].as_u64().unwrap_or(1),
                phi: get(ip),
                p_ratio: get(ir),
                enthalpy: get(ih),
                mean_depth: id.and_then(|c| o[c].as_f64()),
                grad_norm: f(&tr["residual"][k]),
            }
        })
        .collect()
}

/// A realization without its protocol: the physical packing a method comparison varies the
/// method of.
fn packing_key(r: &Realization) -> String {
    serde_json::to_string(&json!({ "shape": r.shape, "n": r.n, "seed": r.seed, "cell": r.cell }))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels() -> Labels {
        Labels { shape: "tetrahedron".into(), s: None, n: 1600, seed: 1, cell: "variable".into() }
    }

    #[test]
    fn a_jam_matches_its_ladder_whatever_the_stop_rule() {
        // The plan gives jams the residual rule (their keys leave the ladder's rule out); the
        // jam must still find the analyses and fits made under its ladder's `settled` rule.
        let r: Realization = serde_json::from_value(json!({
            "shape": {"kind": "tetrahedron"}, "n": 100, "seed": 1, "cell": "variable",
            "protocol": {"phi_init": 0.001, "minimizer": "lbfgs", "lbfgs_memory": 120, "preconditioning": true,
                         "tolerances": {"gradient": 1e-4, "stress": 1e-4, "energy": 1e-15},
                         "max_iterations": 1000, "trace_every": 0, "stop": "settled"}
        }))
        .unwrap();
        let mut jam = r.clone();
        jam.protocol.stop = pipeline::study::StopRule::Residuals;
        assert_eq!(realization_key(&jam), realization_key(&r));
        let mut other = r.clone();
        other.seed = 2;
        assert_ne!(realization_key(&other), realization_key(&r));
        // A jam serves the ladders of every stop rule; a rung only its own rule's run (a stop
        // sweep runs both ladders from the one jam).
        let input = InputArtifact {
            name: String::new(),
            kind: TaskKind::Jam,
            params: Value::Null,
            dir: Default::default(),
            output_hash: String::new(),
            files: Vec::new(),
        };
        let state = |real: &Realization, history: Vec<f64>| StepOutput {
            real: real.clone(),
            history,
            state: Value::Null,
            input: &input,
        };
        let mut residual = r.clone();
        residual.protocol.stop = pipeline::study::StopRule::Residuals;
        assert!(
            in_run(&state(&jam, vec![1e-4]), &r) && in_run(&state(&jam, vec![1e-4]), &residual)
        );
        assert!(in_run(&state(&r, vec![1e-4, 5e-5]), &r));
        assert!(!in_run(&state(&r, vec![1e-4, 5e-5]), &residual));
        assert!(!in_run(&state(&residual, vec![1e-4, 5e-5]), &r));
    }

    #[test]
    fn fit_rungs_from_rungs_or_from_pressures_used() {
        let new = json!({
            "pressures_used": [1e-4, 5e-5, 2e-5],
            "rungs": [
                {"p_ext": 1e-4, "phi": 0.64, "mean_depth": 0.017, "status": "converged", "used": true},
                {"p_ext": 5e-5, "phi": 0.637, "mean_depth": 0.012, "status": "iteration_cap", "used": false},
                {"p_ext": 2e-5, "phi": 0.634, "mean_depth": 0.008, "status": "converged", "used": true}
            ],
            "reliable": false
        });
        let r = FitRungs::read(&new);
        assert_eq!(r, FitRungs { used: vec![1e-4, 2e-5], reliable: Some(false) });
        assert_eq!(r.pressures_text(), "1e-4;2e-5");
        assert!(r.uses(2e-5) && !r.uses(5e-5));
        // A file written before the rungs were kept: the used pressures, no flag.
        let old = FitRungs::read(&json!({ "pressures_used": [1e-4, 5e-5] }));
        assert_eq!(old, FitRungs { used: vec![1e-4, 5e-5], reliable: None });
        assert_eq!(FitRungs::read(&json!({})).pressures_text(), "");
    }

    #[test]
    fn cell_freed_is_read_or_none() {
        let c = CellFreedJson::read(&json!({"iteration": 52, "phi": 0.081, "z": 1.02, "p_int_over_p_ext": 0.1, "reason": "p_int >= 0.1 p_ext"})).unwrap();
        assert_eq!(
            (c.iteration, c.phi, c.z, c.p_ratio),
            (Some(52), Some(0.081), Some(1.02), Some(0.1))
        );
        assert_eq!(c.reason.as_deref(), Some("p_int >= 0.1 p_ext"));
        assert_eq!(CellFreedJson::read(&Value::Null), None);
        assert_eq!(
            CellFreedJson::read(&json!({"iteration": 3, "reason": {"phi": 0.2}}))
                .unwrap()
                .reason
                .as_deref(),
            Some(r#"{"phi":0.2}"#)
        );
    }

    #[test]
    fn trace_rows_carry_the_stage_and_the_depth() {
        let tr = json!({
            "names": ["phi", "p_int/p_ext", "H", "U", "Z", "V", "delta"],
            "iteration": [0, 40, 50],
            "value": [160.0, 1.0, 0.3],
            "residual": [1.0, 0.5, 1e-5],
            "observables": [[0.001, 0.0, 160.0, 0.0, 0.0, 1.6e6, 0.0], [0.08, 0.1, 2.0, 1e-3, 1.0, 2e4, 0.003], [0.63, 1.0, 0.25, 1e-5, 6.0, 2540.0, 0.015]],
            "stage": [0, 0, 1]
        });
        let rows = trace_rows("tet", &labels(), 1e-4, &tr);
        assert_eq!(
            rows.iter().map(|r| (r.iteration, r.stage)).collect::<Vec<_>>(),
            [(0, 0), (40, 0), (50, 1)]
        );
        assert_eq!(
            (rows[0].phi, rows[1].p_ratio, rows[2].enthalpy, rows[2].mean_depth),
            (0.001, 0.1, 0.25, Some(0.015))
        );
        assert_eq!(rows[2].grad_norm, 1e-5);
        // A trace without stages or depth (written before they were kept): stage 1, no depth.
        let old = json!({"names": ["phi", "p_int/p_ext", "H"], "iteration": [0, 10], "residual": [1.0, 0.1], "observables": [[0.08, 0.1, 2.0], [0.6, 1.0, 0.3]]});
        let rows = trace_rows("tet", &labels(), 1e-4, &old);
        assert!(rows.iter().all(|r| r.stage == 1 && r.mean_depth.is_none()));
        assert_eq!(rows[1].phi, 0.6);
    }

    /// The conversions from λ_max(Q) agree with the analysis crate's own three conventions.
    #[test]
    fn s2_conventions_match_the_analysis_crate() {
        let settings =
            analysis::nematic::NematicSettings { baseline_draws: 4, ..Default::default() };
        let b = analysis::nematic::random_baseline(30, &settings).unwrap();
        let c = S2Conventions::from_lambda_q(b.s2_mean);
        assert!((c.prime.unwrap() - b.s2_prime_mean).abs() < 1e-12, "{c:?} {b:?}");
        assert!((c.literal.unwrap() - b.s2_literal_mean).abs() < 1e-12, "{c:?} {b:?}");
        let v = serde_json::to_value(&b).unwrap();
        let (m, sd) = (S2Conventions::read(&v, "_mean"), S2Conventions::read(&v, "_std"));
        assert_eq!(
            (m.lambda_q, m.prime, m.literal),
            (Some(b.s2_mean), Some(b.s2_prime_mean), Some(b.s2_literal_mean))
        );
        assert_eq!(sd.literal, Some(b.s2_literal_std));
        assert_eq!(NematicJson::read(&Value::Null), NematicJson::default());
    }
}
