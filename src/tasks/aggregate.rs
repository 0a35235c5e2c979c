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

use super::records::{
    self, PhiJFile, ShearAnalysisFile, ShearHistoryRecord, StateFile, ThumbnailRecord, TraceRecord,
};
use super::util::{cache_key, read_packing};

/// Labels shared by the rows of one realization.
struct Labels {
    shape: String,
    s: Option<f64>,
    n: u64,
    seed: u64,
    cell: String,
}

fn labels(r: &Realization) -> Labels {
    let s = match r.shape {
        Shape::Octahedral { s } => Some(s),
        Shape::Tetrahedron | Shape::Cube | Shape::Sphere => None,
    };
    let cell = match r.cell {
        CellMode::Variable => "variable",
        CellMode::Fixed => "fixed-shape",
    };
    Labels { shape: r.shape.kind().into(), s, n: r.n, seed: r.seed, cell: cell.into() }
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
    state: StateFile,
    input: &'a InputArtifact,
}

struct PhiJ {
    real: Realization,
    pressures: Vec<f64>,
    fit: PhiJFile,
}

/// One analysed shear history: its parameters, its analysis (typed, and raw for the parts
/// passed on to `shear.json`) and its cache key.
struct ShearHistory {
    params: AnalyzeShearParams,
    analysis: ShearAnalysisFile,
    raw: Value,
    key: String,
}

/// Run the aggregate of `study` over its tasks' outputs.
pub fn aggregate(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let study = task.params_as::<pipeline::task::AggregateParams>()?.study;
    let g = Gathered::read(inputs)?;
    let st = structure_tables(&study, &g)?;
    let methods = method_rows(&study, &g);
    let sh = shear_tables(&study, &g);
    let tables = [
        Table::from_rows(&st.packings),
        Table::from_rows(&st.ladder),
        Table::from_rows(&sh.history),
        Table::from_rows(&sh.summaries),
        Table::from_rows(&st.rdf),
        Table::from_rows(&st.theta),
        Table::from_rows(&st.clusters),
        Table::from_rows(&st.trace),
        Table::from_rows(&methods),
    ];
    for t in &tables {
        t.sorted().write_parquet(out)?;
    }
    let thumbs: Vec<ThumbnailRecord> = st.thumbs.into_values().map(|(_, v)| v).collect();
    records::write_list(&out.join("thumbnails.json"), &thumbs)?;
    records::write_list(&out.join("shear.json"), &sh.extra)
}

/// A study's upstream outputs, read through their records: the ladder steps (jams and rungs),
/// the analyses by realization and history, the φ_J fits and the shear histories.
struct Gathered<'a> {
    steps: Vec<StepOutput<'a>>,
    analyses: BTreeMap<(String, Vec<u64>), analysis::Analysis>,
    phijs: Vec<PhiJ>,
    shears: Vec<ShearHistory>,
}

impl<'a> Gathered<'a> {
    fn read(inputs: &'a [InputArtifact]) -> Result<Self> {
        let mut steps: Vec<StepOutput> = Vec::new();
        let mut analyses = BTreeMap::new();
        let mut phijs: Vec<PhiJ> = Vec::new();
        let mut shears: Vec<ShearHistory> = Vec::new();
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
                        state: records::read(&i.file("state.json"))?,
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
                        state: records::read(&i.file("state.json"))?,
                        input: i,
                    });
                }
                TaskKind::Analyze => {
                    let p: AnalyzeParams = spec.params_as()?;
                    analyses.insert(
                        (realization_key(&p.realization), bits(&p.history)),
                        records::read_analysis(&i.file("analysis.json"))?,
                    );
                }
                TaskKind::PhiJ => {
                    let p: PhiJParams = spec.params_as()?;
                    phijs.push(PhiJ {
                        real: p.realization,
                        pressures: p.pressures,
                        fit: records::read(&i.file("phi_j.json"))?,
                    });
                }
                TaskKind::AnalyzeShear => {
                    let p: AnalyzeShearParams = spec.params_as()?;
                    let path = i.file("shear_analysis.json");
                    shears.push(ShearHistory {
                        params: p,
                        analysis: records::read(&path)?,
                        raw: records::read_raw(&path)?,
                        key: cache_key(i),
                    });
                }
                _ => {}
            }
        }
        Ok(Gathered { steps, analyses, phijs, shears })
    }

    /// The best φ_J of a packing: the longest ladder through its history, run by the rung's
    /// own stop rule; a jam that several stop rules share takes the residual rule's.
    fn best_phi_j(&self, step: &StepOutput) -> Option<&PhiJ> {
        let h = &step.history;
        self.phijs
            .iter()
            .filter(|p| {
                in_run(step, &p.real)
                    && p.pressures.len() >= h.len()
                    && bits(&p.pressures[..h.len()]) == bits(h)
            })
            .max_by_key(|p| (p.pressures.len(), p.real.protocol.stop == StopRule::Residuals))
    }

    /// The analysis of a step's packing, if the study analysed it.
    fn analysis(&self, step: &StepOutput) -> Option<&analysis::Analysis> {
        self.analyses.get(&(realization_key(&step.real), bits(&step.history)))
    }
}

/// The tables with one row (or several) per packing, and the thumbnails: per (shape, s, N,
/// cell) the jammed packing of the smallest seed.
#[derive(Default)]
struct StructureTables {
    packings: Vec<PackingRow>,
    ladder: Vec<LadderRow>,
    rdf: Vec<RdfRow>,
    theta: Vec<ThetaFfRow>,
    clusters: Vec<ClusterRow>,
    trace: Vec<TraceRow>,
    thumbs: BTreeMap<(String, String, u64, String), (u64, ThumbnailRecord)>,
}

fn structure_tables(study: &str, g: &Gathered) -> Result<StructureTables> {
    let mut t = StructureTables::default();
    for step in &g.steps {
        let l = labels(&step.real);
        let p_ext = *step.history.last().unwrap_or(&f64::NAN);
        let phi_j_fit = g.best_phi_j(step);
        let analysis = g.analysis(step);
        let fit = phi_j_fit.map(|p| FitRungs::read(&p.fit));
        t.packings.push(packing_row(study, step, &l, phi_j_fit, fit.as_ref(), analysis));
        t.ladder.push(ladder_row(study, step, &l, fit.as_ref()));
        if let Some(tr) = step.state.trace.as_ref().filter(|_| step.history.len() == 1) {
            t.trace.extend(trace_rows(study, &l, p_ext, tr));
        }
        let Some(a) = analysis else { continue };
        analysis_rows(study, &l, p_ext, a, &mut t);
        if step.history.len() == 1 {
            let tk = (l.shape.clone(), format!("{:?}", l.s), l.n, l.cell.clone());
            if t.thumbs.get(&tk).is_none_or(|(seed, _)| l.seed < *seed) {
                let thumb = thumbnail(step, &l, phi_j_fit.and_then(|p| p.fit.phi_j), a)?;
                t.thumbs.insert(tk, (l.seed, thumb));
            }
        }
    }
    Ok(t)
}

/// The `packings` row of one ladder step.
fn packing_row(
    study: &str,
    step: &StepOutput,
    l: &Labels,
    phi_j_fit: Option<&PhiJ>,
    fit: Option<&FitRungs>,
    analysis: Option<&analysis::Analysis>,
) -> PackingRow {
    let sum = &step.state.summary;
    let p_ext = *step.history.last().unwrap_or(&f64::NAN);
    let freed = step.state.cell_freed.as_ref();
    let nematic = NematicJson::read(analysis.and_then(|a| a.nematic.as_ref()));
    let (study, key, iterations) =
        (study.to_string(), cache_key(step.input), step.state.iterations());
    let engine_fp = env!("JAMFLOW_FP_ENGINE");
    PackingRow {
        study: study.clone(),
        shape: l.shape.clone(),
        s: l.s,
        n: l.n,
        seed: l.seed,
        cell: l.cell.clone(),
        p_ext,
        phi: sum.phi,
        phi_j: phi_j_fit.and_then(|p| p.fit.phi_j),
        phi_j_err: phi_j_fit.and_then(|p| p.fit.phi_j_stderr),
        phi_j_reliable: fit.map(|r| r.reliable),
        phi_j_rungs_used: fit.map(|r| r.used.len() as u64),
        phi_j_pressures_used: fit.map(FitRungs::pressures_text),
        t_order: analysis.map(|a| a.translational_order.t),
        t_order_literal: analysis.map(|a| a.translational_order.t_literal),
        t_order_random: analysis.map(|a| a.translational_order.t_random),
        t_bin_width: analysis.map(|a| a.translational_order.bin_width),
        z: sum.z,
        z_no_rattlers: analysis.map_or(f64::NAN, |a| a.contacts.z_no_rattlers),
        z_ff: analysis.map_or(f64::NAN, |a| a.contacts.z_ff),
        s2_lambda_q: nematic.order.lambda_q,
        s2_prime: nematic.order.prime,
        s2_literal: nematic.order.literal,
        s2_lambda_q_random: nematic.random.lambda_q,
        s2_lambda_q_random_sd: nematic.random_sd.lambda_q,
        s2_prime_random: nematic.random.prime,
        s2_prime_random_sd: nematic.random_sd.prime,
        s2_literal_random: nematic.random.literal,
        s2_literal_random_sd: nematic.random_sd.literal,
        tau_max: sum.tau_max,
        p_ratio: sum.p_int_over_p_ext,
        cell_freed_iteration: freed.map(|c| c.iteration),
        cell_freed_phi: freed.map(|c| c.phi),
        cell_freed_z: freed.map(|c| c.z),
        cell_freed_p_ratio: freed.map(|c| c.p_int_over_p_ext),
        cell_freed_reason: freed.map(|c| c.reason.clone()),
        enthalpy: sum.enthalpy,
        iterations,
        status: step.state.report.status.clone(),
        code_fingerprint: engine_fp.to_string(),
        cache_key: key.clone(),
    }
}

/// The `ladder` row of one ladder step; `in_fit` when its pressure entered the φ_J fit.
fn ladder_row(study: &str, step: &StepOutput, l: &Labels, fit: Option<&FitRungs>) -> LadderRow {
    let sum = &step.state.summary;
    let p_ext = *step.history.last().unwrap_or(&f64::NAN);
    let (study, key, iterations) =
        (study.to_string(), cache_key(step.input), step.state.iterations());
    LadderRow {
        study: study.clone(),
        shape: l.shape.clone(),
        s: l.s,
        n: l.n,
        seed: l.seed,
        cell: l.cell.clone(),
        step: step.history.len() as u64 - 1,
        p_ext,
        phi: sum.phi,
        mean_depth: sum.mean_depth,
        z: sum.z,
        p_ratio: sum.p_int_over_p_ext,
        in_fit: fit.is_some_and(|r| r.uses(p_ext)),
        iterations,
        status: step.state.report.status.clone(),
        cache_key: key.clone(),
    }
}

/// The `rdf`, `theta_ff` and `clusters` rows of one analysed packing.
fn analysis_rows(
    study: &str,
    l: &Labels,
    p_ext: f64,
    a: &analysis::Analysis,
    t: &mut StructureTables,
) {
    let study = study.to_string();
    let rmin = a.rdf.r_min_length;
    for (&r, &g) in a.rdf.r.iter().zip(&a.rdf.g) {
        t.rdf.push(RdfRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            p_ext,
            r: r * rmin,
            r_over_rmin: r,
            g,
        });
    }
    let pdf = &a.theta_ff_pdf;
    for (&x, &density) in pdf.x.iter().zip(&pdf.density) {
        t.theta.push(ThetaFfRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            theta_deg: x,
            pdf: density,
            bandwidth_deg: pdf.bandwidth,
        });
    }
    for (k, c) in a.clusters.clusters.iter().enumerate() {
        t.clusters.push(ClusterRow {
            study: study.clone(),
            shape: l.shape.clone(),
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell.clone(),
            cluster: k as u64,
            size: c.size as u64,
            face_contacts: c.n_edges as u64,
            winding_rank: c.winding_rank as u64,
            percolating: c.winding_rank > 0,
        });
    }
}

/// The thumbnail of a jammed packing, lab frame, each grain with its face-face cluster size.
fn thumbnail(
    step: &StepOutput,
    l: &Labels,
    phi_j: Option<f64>,
    a: &analysis::Analysis,
) -> Result<ThumbnailRecord> {
    let p = read_packing(&step.input.file("packing.xyz"))?;
    let h = p.cell.h();
    // Centroids wrapped into the cell (r = h~ (s - floor s)) so the thumbnail is the cell.
    let r: Vec<[f64; 3]> =
        p.s.iter().map(|s| h * s.map(|x| x - x.floor())).map(|v| [v.x, v.y, v.z]).collect();
    let q: Vec<[f64; 4]> = p.q.iter().map(|q| [q.w, q.i, q.j, q.k]).collect();
    let lattice: Vec<[f64; 3]> = (0..3).map(|c| [h[(0, c)], h[(1, c)], h[(2, c)]]).collect();
    Ok(ThumbnailRecord {
        shape: step.real.shape,
        s: l.s,
        n: l.n,
        seed: l.seed,
        cell: l.cell.clone(),
        phi_j,
        lattice,
        positions: r,
        orientations: q,
        cluster_size: a.clusters.size_of_grain.clone(),
    })
}

/// The `methods` rows: one per φ_J estimate (a run of a minimizer and its settings down a
/// ladder), each with its φ_J error against its packing's reference run.
fn method_rows(study: &str, g: &Gathered) -> Vec<MethodRow> {
    let study = study.to_string();
    let mut methods = Vec::new();
    for p in &g.phijs {
        let l = labels(&p.real);
        let chain: Vec<&StepOutput> = g
            .steps
            .iter()
            .filter(|s| {
                in_run(s, &p.real)
                    && bits(&p.pressures[..s.history.len().min(p.pressures.len())])
                        == bits(&s.history)
            })
            .collect();
        let iterations: u64 = chain.iter().map(|s| s.state.iterations()).sum();
        let evaluations: u64 = chain.iter().map(|s| s.state.evaluations()).sum();
        let mut ordered = chain.clone();
        ordered.sort_by_key(|s| s.history.len());
        let task_keys = ordered.iter().map(|s| cache_key(s.input)).collect::<Vec<_>>().join(";");
        let converged =
            chain.len() == p.pressures.len() && chain.iter().all(|s| s.state.accepted());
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
                    p.fit.fit_points,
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
                status: last.map(|s| s.state.report.status.clone()).unwrap_or_default(),
                phi_j: p.fit.phi_j,
                phi_j_error: None,
            },
        ));
    }
    let refs = reference_phi_j(&methods);
    methods
        .into_iter()
        .map(|(p, mut m)| {
            m.phi_j_error = match (m.phi_j, refs.get(&packing_key(&p.real))) {
                (Some(a), Some(b)) => Some((a - b).abs()),
                _ => None,
            };
            m
        })
        .collect()
}

/// Reference of each packing (shape, s, N, seed, cell): its tightest run — smallest
/// gradient tolerance, then the longest ladder, then rungs stopped on residuals (the
/// settle rule stops earlier), then L-BFGS first, then the smallest L-BFGS memory (a fixed
/// choice among memories, which reach different jammed states: the table's φ_J errors
/// between memories measure that protocol dependence, not an inaccuracy).
fn reference_phi_j(methods: &[(&PhiJ, MethodRow)]) -> BTreeMap<String, f64> {
    // (tolerance, −ladder length, not residuals, not L-BFGS, memory): smallest is tightest.
    type Rank = (f64, i64, u8, u8, u64);
    let mut best: BTreeMap<String, (Rank, f64)> = BTreeMap::new();
    for (p, m) in methods {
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
}

/// The shear tables of a study and the entries of the aggregate's `shear.json`.
struct ShearTables {
    history: Vec<ShearRow>,
    summaries: Vec<ShearSummaryRow>,
    extra: Vec<ShearHistoryRecord>,
}

fn shear_tables(study: &str, g: &Gathered) -> ShearTables {
    let study = study.to_string();
    let mut shear_rows = Vec::new();
    let mut shear_extra = Vec::new();
    let mut shear_summaries = Vec::new();
    for h in &g.shears {
        let (p, a, key) = (&h.params, &h.analysis, &h.key);
        let l = labels(&p.realization);
        let protocol = protocol_name(&p.schedule);
        for (k, st) in a.steps.iter().enumerate() {
            let s2 = st.s2.map(S2Conventions::from_lambda_q);
            shear_rows.push(ShearRow {
                study: study.clone(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                protocol: protocol.into(),
                step: k as u64,
                t: st.pseudo_time,
                p_ext: p.p_ext,
                dtau_xy: st.dtau_xy,
                tau_xy: st.tau_xy,
                eps_xy: st.eps_xy,
                eps_v: st.eps_v,
                sigma_int_xy: st.sigma_int_xy,
                phi: st.phi,
                z_ff: st.z_ff,
                s2_lambda_q: st.s2,
                s2_prime: s2.and_then(|c| c.prime),
                s2_literal: s2.and_then(|c| c.literal),
                iterations: st.iterations,
                status: st.status.clone(),
                stable: st.stable,
                strain_jump: st.strain_jump,
                cache_key: key.clone(),
            });
        }
        shear_summaries.push(shear_summary(&study, p, a, key));
        let raw = &h.raw;
        shear_extra.push(ShearHistoryRecord {
            shape: l.shape,
            s: l.s,
            n: l.n,
            seed: l.seed,
            cell: l.cell,
            protocol: protocol.into(),
            schedule: p.schedule.name().into(),
            p_ext: p.p_ext,
            modulus: raw["modulus"].clone(),
            yielded: raw["yield"].clone(),
            loops: raw["loops"].clone(),
            yield_index: a.yielded.as_ref().map(|y| y.index),
            yield_dtau_over_p: a.yielded.as_ref().map(|y| y.first_unstable_over_p),
        });
    }
    ShearTables { history: shear_rows, summaries: shear_summaries, extra: shear_extra }
}

/// `oscillatory` or `ramp`: the `protocol` label of the shear tables.
fn protocol_name(s: &pipeline::study::ShearSchedule) -> &'static str {
    match s {
        pipeline::study::ShearSchedule::Oscillatory { .. } => "oscillatory",
        pipeline::study::ShearSchedule::Ramp { .. } => "ramp",
    }
}

/// The `shear_summary` row of one analysed shear history.
fn shear_summary(
    study: &str,
    p: &AnalyzeShearParams,
    a: &ShearAnalysisFile,
    key: &str,
) -> ShearSummaryRow {
    let l = labels(&p.realization);
    let y = a.yielded.as_ref();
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
        steps: a.steps.len() as u64,
        max_dtau_over_p: a.steps.iter().map(|st| st.dtau_xy.abs() / p.p_ext).fold(0.0, f64::max),
        modulus: a.modulus.as_ref().map(|m| m.slope),
        yielded: y.is_some(),
        yield_reason: y.map(|y| y.reason.clone()),
        yield_step: y.map(|y| y.index),
        yield_t: y.and_then(|y| a.steps.get(y.index as usize)).map(|st| st.pseudo_time),
        tau_y_last_stable_over_p: y.map(|y| y.last_stable_over_p),
        tau_y_first_unstable_over_p: y.map(|y| y.first_unstable_over_p),
        tau_y_bracketed: y.map(|y| y.bracketed),
        yield_strain_jump: y.and_then(|y| y.strain_jump),
        cache_key: key.to_string(),
    }
}

/// What a φ_J fit says of its rungs: the pressures that entered the fit and whether the fit is
/// reliable (false when fewer than 3 converged rungs entered).
#[derive(Debug, Clone, PartialEq)]
struct FitRungs {
    used: Vec<f64>,
    reliable: bool,
}

impl FitRungs {
    fn read(fit: &PhiJFile) -> Self {
        let used = fit.rungs.iter().filter(|r| r.used).map(|r| r.p_ext).collect();
        FitRungs { used, reliable: fit.reliable }
    }
    fn uses(&self, p_ext: f64) -> bool {
        self.used.iter().any(|p| p.to_bits() == p_ext.to_bits())
    }
    /// The used pressures joined by ';' in ladder order (`{:e}`: 1e-4;5e-5).
    fn pressures_text(&self) -> String {
        self.used.iter().map(|p| format!("{p:e}")).collect::<Vec<_>>().join(";")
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
    fn of(lambda_q: f64, prime: f64, literal: f64) -> Self {
        S2Conventions { lambda_q: Some(lambda_q), prime: Some(prime), literal: Some(literal) }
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
    /// From the analysis' nematic order and its baseline (either absent: `None`s).
    fn read(n: Option<&analysis::nematic::Nematic>) -> Self {
        let Some(n) = n else { return NematicJson::default() };
        let o = &n.order;
        let b = n.baseline.as_ref();
        NematicJson {
            order: S2Conventions::of(o.s2, o.s2_prime, o.s2_literal),
            random: b.map_or_else(S2Conventions::default, |b| {
                S2Conventions::of(b.s2_mean, b.s2_prime_mean, b.s2_literal_mean)
            }),
            random_sd: b.map_or_else(S2Conventions::default, |b| {
                S2Conventions::of(b.s2_std, b.s2_prime_std, b.s2_literal_std)
            }),
        }
    }
}

/// The rows of a jam's minimization trace (Fig. 1c): one per traced iteration, the
/// observables "phi", "p_int/p_ext", "H" and, when recorded, "delta" picked by name (NaN when
/// a column is missing), the stage (0 = fixed-shape precompression, 1 = final minimization).
fn trace_rows(study: &str, l: &Labels, p_ext: f64, tr: &TraceRecord) -> Vec<TraceRow> {
    let col = |n: &str| tr.names.iter().position(|x| x == n);
    let (ip, ir, ih, id) = (col("phi"), col("p_int/p_ext"), col("H"), col("delta"));
    tr.iteration
        .iter()
        .enumerate()
        .map(|(k, &iteration)| {
            let o = tr.observables.get(k).map_or(&[][..], Vec::as_slice);
            let get = |c: Option<usize>| c.and_then(|c| o.get(c).copied());
            TraceRow {
                study: study.to_string(),
                shape: l.shape.clone(),
                s: l.s,
                n: l.n,
                seed: l.seed,
                cell: l.cell.clone(),
                p_ext,
                iteration,
                stage: tr.stage.get(k).map_or(1, |&s| u64::from(s)),
                phi: get(ip).unwrap_or(f64::NAN),
                p_ratio: get(ir).unwrap_or(f64::NAN),
                enthalpy: get(ih).unwrap_or(f64::NAN),
                mean_depth: get(id).filter(|d| !d.is_nan()),
                grad_norm: tr.residual.get(k).copied().unwrap_or(f64::NAN),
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
        let state = |real: &Realization, history: Vec<f64>| {
            StepOutput {
            real: real.clone(),
            history,
            state: serde_json::from_value(json!({
                "schema": "jamflow.state/2",
                "summary": {"phi": 0.6, "z": 6.0, "tau_max": 0.0, "p_int_over_p_ext": 1.0, "enthalpy": 0.0, "mean_depth": 0.01},
                "report": {"status": "converged", "iterations": 1, "evaluations": 1},
                "precompression": null, "cell_freed": null, "trace": null
            }))
            .unwrap(),
            input: &input,
        }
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
    fn fit_rungs_are_the_used_rungs() {
        let fit: PhiJFile = serde_json::from_value(json!({
            "schema": "jamflow.phi_j/2", "fit_points": 3, "phi_j": 0.63, "phi_j_stderr": null,
            "rungs": [
                {"p_ext": 1e-4, "phi": 0.64, "mean_depth": 0.017, "status": "converged", "used": true},
                {"p_ext": 5e-5, "phi": 0.637, "mean_depth": 0.012, "status": "iteration_cap", "used": false},
                {"p_ext": 2e-5, "phi": 0.634, "mean_depth": 0.008, "status": "converged", "used": true}
            ],
            "reliable": false
        }))
        .unwrap();
        let r = FitRungs::read(&fit);
        assert_eq!(r, FitRungs { used: vec![1e-4, 2e-5], reliable: false });
        assert_eq!(r.pressures_text(), "1e-4;2e-5");
        assert!(r.uses(2e-5) && !r.uses(5e-5));
    }

    fn trace(v: Value) -> TraceRecord {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn trace_rows_carry_the_stage_and_the_depth() {
        let tr = trace(json!({
            "names": ["phi", "p_int/p_ext", "H", "U", "Z", "V", "delta"],
            "iteration": [0, 40, 50],
            "value": [160.0, 1.0, 0.3],
            "residual": [1.0, 0.5, 1e-5],
            "observables": [[0.001, 0.0, 160.0, 0.0, 0.0, 1.6e6, 0.0], [0.08, 0.1, 2.0, 1e-3, 1.0, 2e4, 0.003], [0.63, 1.0, 0.25, 1e-5, 6.0, 2540.0, 0.015]],
            "stage": [0, 0, 1]
        }));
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
        // A trace without the depth column, and a non-finite value (written as null): no
        // depth, NaN.
        let tr = trace(
            json!({"names": ["phi", "p_int/p_ext", "H"], "stage": [1, 1], "iteration": [0, 10], "residual": [1.0, null], "observables": [[0.08, 0.1, 2.0], [0.6, null, 0.3]]}),
        );
        let rows = trace_rows("tet", &labels(), 1e-4, &tr);
        assert!(rows.iter().all(|r| r.stage == 1 && r.mean_depth.is_none()));
        assert_eq!(rows[1].phi, 0.6);
        assert!(rows[1].p_ratio.is_nan() && rows[1].grad_norm.is_nan());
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
        assert_eq!(NematicJson::read(None), NematicJson::default());
    }
}
