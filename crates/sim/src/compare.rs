//! Where the methods fail: the four minimizers on the same jams and the same pressure ladder.
//!
//! For one shape, N, seed, cell mode and a pressure list `p_0 > p_1 > … > p_K` (Y), every
//! method is run in three scenarios, one [`Row`] per run:
//!
//! - [`Scenario::Jam`] (when [`CompareSpec::jam`] or [`CompareSpec::chain`]; always for the
//!   reference): jam from the common dilute random state ([`protocol::initial_state`],
//!   φ_0 = 0.001) at `p_0` with that method (the variable cell's fixed-shape precompression
//!   stage uses the same method; its counts are in [`Row::precompression`] and included in the
//!   row's totals).
//! - [`Scenario::Chain`]: continue down the ladder `p_1 … p_K`, each step from the method's
//!   *own* previous packing (what a user of that method would get). The starts differ after the
//!   jam, so a difference in cost mixes the method with the state it reached; a method that
//!   failed upstream (capped, unconverged) carries its failure along. The row says whether its
//!   start had converged ([`Row::start_converged`]).
//! - [`Scenario::Common`]: relax to `p_k` from the *reference* packing at `p_{k-1}`, the same
//!   for every method. The reference is the preconditioned L-BFGS chain (the paper's method),
//!   so for `lbfgs` the common rows would repeat its chain rows and are not run twice. This
//!   isolates the method's behaviour: same state, same target, same cap.
//!
//! Both are kept because they answer different questions: the common start measures the
//! method, the chain measures what the method leaves behind (for example FIRE drifting the
//! variable cell's shape, which then changes every later step).
//!
//! Cost and caps: every run has the same explicit budget ([`Caps`]): an evaluation cap (one
//! evaluation = H and its gradient, the cost unit that dominates every method) and an iteration
//! cap, both written into each row. A capped run is data: [`Status::IterationCap`],
//! `converged = false`.
//!
//! Convergence is the engine's jam criterion (docs/design.md §3.7) for every method: net force and torque on
//! every grain below `tol · p_ext d²` (resp. `d³`), `|p_int/p_ext − 1| ≤ tol` and, for the
//! variable cell, every component of `σ_int − σ_ext` below `tol · p_ext` (see
//! [`crate::minimize::Residuals`]).
//!
//! Units: Y = 1, V_p = 1; pressures and stresses in Y (compression positive), lengths in
//! V_p^(1/3), times in seconds.

use cell::Cell;
use geom::ShapeKind;
use nalgebra::Matrix3;
use packing::{CellMode, Packing};

use crate::minimize::{Cg, Criterion, Fire, Lbfgs, Method, Residuals, Status};
use crate::protocol::{self, JamSpec, RelaxOptions, Relaxed};
use crate::{EnthalpyConfig, ExternalStress, SimError};

/// One of the compared methods (settings: the minimizers' documented defaults).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MethodId {
    /// L-BFGS with the enthalpy's diagonal preconditioner (the paper's method; the reference).
    Lbfgs,
    /// L-BFGS with `H_0 = γ I` (no preconditioner).
    LbfgsNoPre,
    /// FIRE 2.0 with the preconditioner as inverse mass.
    Fire,
    /// FIRE 2.0 with unit masses.
    FireNoPre,
    /// Preconditioned Polak–Ribière+ CG.
    Cg,
    /// Polak–Ribière+ CG without preconditioner.
    CgNoPre,
}

impl MethodId {
    /// Every method, in table order.
    pub const ALL: [MethodId; 6] =
        [MethodId::Lbfgs, MethodId::LbfgsNoPre, MethodId::Fire, MethodId::FireNoPre, MethodId::Cg, MethodId::CgNoPre];
    /// The default comparison: the paper's method, its unpreconditioned variant, FIRE and CG.
    pub const DEFAULT: [MethodId; 4] = [MethodId::Lbfgs, MethodId::LbfgsNoPre, MethodId::Fire, MethodId::Cg];

    /// Report name (the minimizer's own [`crate::minimize::Minimizer::name`]).
    pub fn name(self) -> &'static str {
        match self {
            MethodId::Lbfgs => "lbfgs",
            MethodId::LbfgsNoPre => "lbfgs-nopre",
            MethodId::Fire => "fire",
            MethodId::FireNoPre => "fire-nopre",
            MethodId::Cg => "cg",
            MethodId::CgNoPre => "cg-nopre",
        }
    }

    /// Parse a [`MethodId::name`].
    pub fn from_name(name: &str) -> Option<MethodId> {
        MethodId::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The minimizer with its default settings.
    pub fn method(self) -> Method {
        match self {
            MethodId::Lbfgs => Method::Lbfgs(Lbfgs::default()),
            MethodId::LbfgsNoPre => Method::Lbfgs(Lbfgs { precondition: false, ..Lbfgs::default() }),
            MethodId::Fire => Method::Fire(Fire::default()),
            MethodId::FireNoPre => Method::Fire(Fire { precondition: false, ..Fire::default() }),
            MethodId::Cg => Method::Cg(Cg::default()),
            MethodId::CgNoPre => Method::Cg(Cg { precondition: false, ..Cg::default() }),
        }
    }
}

/// The budget of one run, the same for every method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Caps {
    /// Iteration cap of the jam (each stage; accepted steps). Default 20 000.
    pub jam_iterations: usize,
    /// Evaluation cap of the jam (each stage; calls of H + gradient). Default 40 000.
    pub jam_evaluations: usize,
    /// Iteration cap of one ladder step (chain or common). Default 20 000.
    pub relax_iterations: usize,
    /// Evaluation cap of one ladder step. Default 40 000.
    pub relax_evaluations: usize,
}

impl Default for Caps {
    fn default() -> Self {
        Caps { jam_iterations: 20_000, jam_evaluations: 40_000, relax_iterations: 20_000, relax_evaluations: 40_000 }
    }
}

/// What to compare.
#[derive(Clone, Debug, PartialEq)]
pub struct CompareSpec {
    /// Grain shape.
    pub shape: ShapeKind,
    /// Number of grains N.
    pub n: usize,
    /// Seed of the initial state (ChaCha8, [`protocol::initial_state`]).
    pub seed: u64,
    /// Cell mode of every run.
    pub mode: CellMode,
    /// Pressures (Y, each > 0, strictly decreasing): jam at the first, then the ladder.
    pub pressures: Vec<f64>,
    /// Methods to compare (the reference, preconditioned L-BFGS, always runs).
    pub methods: Vec<MethodId>,
    /// Jam every method from the dilute state (the reference jam always runs; the chain
    /// scenario needs each method's jam and runs it regardless). Default true.
    pub jam: bool,
    /// Run the chain scenario. Default true.
    pub chain: bool,
    /// Run the common-start scenario. Default true.
    pub common: bool,
    /// Budgets.
    pub caps: Caps,
    /// Tolerance of the force, torque, pressure and stress residuals (each relative to p_ext,
    /// dimensionless). Default 1e-3 (the engine's jam criterion, docs/design.md §3.7).
    pub tol: f64,
    /// Initial packing fraction φ_0 (dimensionless). Default 0.001.
    pub phi0: f64,
    /// Variable cell: fixed-shape precompression to `p_int ≥ precompress · p_ext`
    /// (see [`JamSpec::precompress`]). Default 0.1.
    pub precompress: f64,
    /// Enthalpy settings other than the mode (skin, step caps). Default [`EnthalpyConfig`].
    pub enthalpy: EnthalpyConfig,
}

impl Default for CompareSpec {
    fn default() -> Self {
        CompareSpec {
            shape: ShapeKind::Tetrahedron,
            n: 100,
            seed: 1,
            mode: CellMode::Variable,
            pressures: vec![1e-3, 1e-4, 1e-5, 1e-6, 1e-7],
            methods: MethodId::DEFAULT.to_vec(),
            jam: true,
            chain: true,
            common: true,
            caps: Caps::default(),
            tol: 1e-3,
            phi0: 1e-3,
            precompress: 0.1,
            enthalpy: EnthalpyConfig::default(),
        }
    }
}

/// Which comparison a row belongs to (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// Jam from the common dilute state at the first pressure.
    Jam,
    /// Ladder step from the method's own previous packing.
    Chain,
    /// Ladder step from the reference (preconditioned L-BFGS) packing at the previous pressure.
    Common,
}

impl Scenario {
    /// Lower-case name for tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Scenario::Jam => "jam",
            Scenario::Chain => "chain",
            Scenario::Common => "common",
        }
    }
}

/// Counts of the variable cell's fixed-shape precompression stage of a jam.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageCounts {
    /// Why the stage stopped.
    pub status: Status,
    /// Its iterations.
    pub iterations: usize,
    /// Its evaluations.
    pub evaluations: usize,
}

/// One run of one method.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Method name ([`MethodId::name`]).
    pub method: &'static str,
    /// Scenario.
    pub scenario: Scenario,
    /// Shape ([`ShapeKind`]'s text form).
    pub shape: String,
    /// N.
    pub n: usize,
    /// Seed of the initial state.
    pub seed: u64,
    /// Cell mode.
    pub cell: CellMode,
    /// Target external pressure p_ext (Y).
    pub p_ext: f64,
    /// Pressure of the starting packing (Y); `None` for the dilute start of a jam.
    pub p_start: Option<f64>,
    /// Whether the starting packing had converged (`None` for the dilute start).
    pub start_converged: Option<bool>,
    /// Why the (main stage of the) run stopped; [`Status::NonFinite`] with [`Row::error`] set
    /// when the run ended in an error.
    pub status: Status,
    /// The engine error, when the run could not produce a state.
    pub error: Option<String>,
    /// `status == Converged`: met the criterion within the caps.
    pub converged: bool,
    /// Iterations (jam: both stages).
    pub iterations: usize,
    /// Evaluations of H and its gradient (jam: both stages).
    pub evaluations: usize,
    /// Restarts of the method (history or direction resets).
    pub restarts: usize,
    /// Iteration cap of each stage.
    pub max_iterations: usize,
    /// Evaluation cap of each stage.
    pub max_evaluations: usize,
    /// Wall-clock seconds (jam: both stages).
    pub wall_seconds: f64,
    /// CPU seconds of the process (all threads) during the run, `None` where unknown.
    pub cpu_seconds: Option<f64>,
    /// Final packing fraction φ.
    pub phi: f64,
    /// Final p_int / p_ext.
    pub p_ratio: f64,
    /// Final contact number Z = 2 N_c / N (rattlers included).
    pub z: f64,
    /// Final enthalpy H (Y V_p).
    pub enthalpy: f64,
    /// Final residuals (each relative to p_ext; see [`Residuals`]).
    pub residuals: Residuals,
    /// Shape drift of the cell during the run: the largest |component| of the Green–Lagrange
    /// strain `½(h_s⁻ᵀ g h_s⁻¹ − I)` of the final metric `g` relative to the starting cell
    /// `h_s` rescaled to the final volume (dimensionless; 0 for the fixed-shape cell, the
    /// shape change without the volume change otherwise).
    pub shape_drift: f64,
    /// Final cell anisotropy `sqrt(λ_max/λ_min)` of the metric's eigenvalues (1 = no
    /// stretching; the ratio of the cell's principal lengths).
    pub anisotropy: f64,
    /// The precompression stage of a variable-cell jam.
    pub precompression: Option<StageCounts>,
}

/// The shape change of `end` relative to `start` at equal volume (see [`Row::shape_drift`]).
pub fn shape_drift(start: &Cell, end: &Cell) -> f64 {
    let scale = (end.volume() / start.volume()).cbrt();
    let h0: Matrix3<f64> = start.h() * scale;
    end.strain(&h0).amax()
}

/// `sqrt(λ_max / λ_min)` of the cell's metric (see [`Row::anisotropy`]).
pub fn anisotropy(c: &Cell) -> f64 {
    let ev = c.metric_eigenvalues();
    (ev.max() / ev.min()).sqrt()
}

/// Check a spec (every problem that makes it unrunnable).
pub fn validate(spec: &CompareSpec) -> Result<(), SimError> {
    let mut problems = Vec::new();
    if spec.pressures.is_empty() {
        problems.push("the pressure list is empty".to_string());
    }
    if let Some(p) = spec.pressures.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        problems.push(format!("pressure {p} must be finite and > 0"));
    }
    if spec.pressures.windows(2).any(|w| !(w[1] < w[0])) {
        problems.push(format!("pressures {:?} must be strictly decreasing", spec.pressures));
    }
    if !(spec.tol.is_finite() && spec.tol > 0.0) {
        problems.push(format!("tolerance {} must be > 0", spec.tol));
    }
    let c = spec.caps;
    if c.jam_iterations == 0 || c.jam_evaluations == 0 || c.relax_iterations == 0 || c.relax_evaluations == 0 {
        problems.push(format!("caps {c:?} must be positive"));
    }
    if let Err(e) = protocol::initial_state(&jam_spec(spec)) {
        problems.push(e.to_string());
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(SimError::InvalidInput(problems.join("; ")))
    }
}

fn jam_spec(spec: &CompareSpec) -> JamSpec {
    JamSpec {
        shape: spec.shape,
        n: spec.n,
        seed: spec.seed,
        p_ext: spec.pressures.first().copied().unwrap_or(f64::NAN),
        mode: spec.mode,
        phi0: spec.phi0,
        precompress: spec.precompress,
        ..JamSpec::default()
    }
}

fn options(spec: &CompareSpec, m: MethodId, iterations: usize, evaluations: usize) -> RelaxOptions {
    let t = spec.tol;
    RelaxOptions {
        method: m.method(),
        criterion: Criterion { force: t, torque: t, pressure: t, stress: t, max_iterations: iterations, max_evaluations: evaluations, ..Criterion::default() },
        enthalpy: EnthalpyConfig { mode: spec.mode, ..spec.enthalpy },
        trace_every: 0,
        settle: None,
    }
}

/// A finished run: its row and (unless it errored) its final packing.
struct Run {
    row: Row,
    packing: Option<Packing>,
}

impl Run {
    fn converged(&self) -> bool {
        self.row.converged
    }
}

fn base_row(spec: &CompareSpec, m: MethodId, scenario: Scenario, p_ext: f64, start: Option<(f64, bool)>, it: usize, ev: usize) -> Row {
    Row {
        method: m.name(),
        scenario,
        shape: spec.shape.to_string(),
        n: spec.n,
        seed: spec.seed,
        cell: spec.mode,
        p_ext,
        p_start: start.map(|s| s.0),
        start_converged: start.map(|s| s.1),
        status: Status::NonFinite,
        error: None,
        converged: false,
        iterations: 0,
        evaluations: 0,
        restarts: 0,
        max_iterations: it,
        max_evaluations: ev,
        wall_seconds: 0.0,
        cpu_seconds: Some(0.0),
        phi: f64::NAN,
        p_ratio: f64::NAN,
        z: f64::NAN,
        enthalpy: f64::NAN,
        residuals: Residuals::default(),
        shape_drift: f64::NAN,
        anisotropy: f64::NAN,
        precompression: None,
    }
}

fn fill(row: &mut Row, r: &Relaxed, start: &Cell) {
    let rep = &r.report;
    row.status = rep.status;
    row.converged = rep.status == Status::Converged;
    row.iterations += rep.iterations;
    row.evaluations += rep.evaluations;
    row.restarts += rep.restarts;
    row.wall_seconds += rep.wall_seconds;
    row.cpu_seconds = row.cpu_seconds.zip(rep.cpu_seconds).map(|(a, b)| a + b);
    row.phi = r.summary.phi;
    row.p_ratio = r.summary.p_int / r.summary.p_ext;
    row.z = r.summary.z;
    row.enthalpy = r.summary.enthalpy;
    row.residuals = rep.residuals;
    row.shape_drift = shape_drift(start, &r.packing.cell);
    row.anisotropy = anisotropy(&r.packing.cell);
}

fn run_jam(spec: &CompareSpec, m: MethodId) -> Run {
    let c = spec.caps;
    let p0 = spec.pressures[0];
    let mut row = base_row(spec, m, Scenario::Jam, p0, None, c.jam_iterations, c.jam_evaluations);
    let js = jam_spec(spec);
    let start = match protocol::initial_state(&js) {
        Ok(p) => p.cell.clone(),
        Err(e) => {
            row.error = Some(e.to_string());
            return Run { row, packing: None };
        }
    };
    match protocol::jam(&js, &options(spec, m, c.jam_iterations, c.jam_evaluations), None) {
        Ok(j) => {
            if let Some(pre) = &j.precompression {
                row.precompression = Some(StageCounts { status: pre.status, iterations: pre.iterations, evaluations: pre.evaluations });
                row.iterations = pre.iterations;
                row.evaluations = pre.evaluations;
                row.restarts = pre.restarts;
                row.wall_seconds = pre.wall_seconds;
                row.cpu_seconds = pre.cpu_seconds;
                // `fill` adds the main stage's counts to these.
            }
            fill(&mut row, &j.relaxed, &start);
            Run { row, packing: Some(j.relaxed.packing) }
        }
        Err(e) => {
            row.error = Some(e.to_string());
            Run { row, packing: None }
        }
    }
}

fn run_relax(spec: &CompareSpec, m: MethodId, scenario: Scenario, from: &Run, p_ext: f64) -> Run {
    let c = spec.caps;
    let start = Some((from.row.p_ext, from.converged()));
    let mut row = base_row(spec, m, scenario, p_ext, start, c.relax_iterations, c.relax_evaluations);
    let Some(packing) = &from.packing else {
        row.error = Some("no starting packing (the previous run failed)".into());
        return Run { row, packing: None };
    };
    let cell = packing.cell.clone();
    match protocol::relax(packing.clone(), ExternalStress::hydrostatic(p_ext), &options(spec, m, c.relax_iterations, c.relax_evaluations), None) {
        Ok(r) => {
            fill(&mut row, &r, &cell);
            Run { row, packing: Some(r.packing) }
        }
        Err(e) => {
            row.error = Some(e.to_string());
            Run { row, packing: None }
        }
    }
}

/// Run the comparison of `spec` (module doc); `on_row` sees each row as it finishes (the runs
/// take minutes). Order: the reference (preconditioned L-BFGS) jam and chain, then for each
/// other method its jam and chain (as `spec.jam` and `spec.chain` ask), then the common-start
/// rows pressure by pressure. Rows with
/// a failed run are data (status, error), not errors; only an invalid spec is an error.
pub fn compare(spec: &CompareSpec, mut on_row: impl FnMut(&Row)) -> Result<Vec<Row>, SimError> {
    validate(spec)?;
    let mut rows = Vec::new();
    let mut emit = |run: &Run, rows: &mut Vec<Row>| {
        on_row(&run.row);
        rows.push(run.row.clone());
    };
    let ladder = &spec.pressures[1..];
    // The reference chain (its packings are the common starts). The lbfgs jam always runs and
    // the lbfgs chain whenever either scenario needs it.
    let mut reference = vec![run_jam(spec, MethodId::Lbfgs)];
    emit(&reference[0], &mut rows);
    if spec.chain || spec.common {
        for &p in ladder {
            let next = run_relax(spec, MethodId::Lbfgs, Scenario::Chain, reference.last().expect("jam ran"), p);
            emit(&next, &mut rows);
            reference.push(next);
        }
    }
    let mut others: Vec<MethodId> = Vec::new();
    for &m in &spec.methods {
        if m != MethodId::Lbfgs && !others.contains(&m) {
            others.push(m);
        }
    }
    for &m in others.iter().filter(|_| spec.jam || spec.chain) {
        let mut prev = run_jam(spec, m);
        emit(&prev, &mut rows);
        if spec.chain {
            for &p in ladder {
                let next = run_relax(spec, m, Scenario::Chain, &prev, p);
                emit(&next, &mut rows);
                prev = next;
            }
        }
    }
    if spec.common {
        for (k, &p) in ladder.iter().enumerate() {
            for &m in &others {
                let r = run_relax(spec, m, Scenario::Common, &reference[k], p);
                emit(&r, &mut rows);
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_round_trip_and_match_the_minimizers() {
        use crate::minimize::Minimizer;
        for m in MethodId::ALL {
            assert_eq!(MethodId::from_name(m.name()), Some(m));
            assert_eq!(m.method().name(), m.name(), "row name is the minimizer's report name");
        }
        assert_eq!(MethodId::from_name("bfgs"), None);
    }

    #[test]
    fn shape_drift_ignores_volume_and_sees_shear() {
        let a = Cell::cubic(10.0);
        assert!(shape_drift(&a, &Cell::cubic(3.0)) < 1e-12, "pure compression is no drift");
        assert!((anisotropy(&Cell::cubic(3.0)) - 1.0).abs() < 1e-12);
        // A simple shear h = [[1, γ, 0], [0, 1, 0], [0, 0, 1]] has Green strain with ε_xy = γ/2
        // and ε_yy = γ²/2 relative to the cube (same volume); the largest component is γ/2 for
        // small γ.
        let gamma = 0.02;
        let h = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) * 3.0;
        let b = Cell::from_lattice_vectors(h).unwrap();
        let d = shape_drift(&a, &b);
        assert!((d - gamma / 2.0).abs() < 1e-10, "drift {d}");
        assert!(anisotropy(&b) > 1.0 + gamma * 0.9);
    }

    #[test]
    fn invalid_specs_list_every_problem() {
        let spec = CompareSpec { pressures: vec![1e-4, 1e-3], tol: 0.0, ..CompareSpec::default() };
        let e = validate(&spec).unwrap_err().to_string();
        assert!(e.contains("strictly decreasing") && e.contains("tolerance"), "{e}");
        assert!(validate(&CompareSpec { pressures: vec![], ..CompareSpec::default() }).is_err());
        assert!(validate(&CompareSpec { n: 0, ..CompareSpec::default() }).is_err());
        assert!(compare(&CompareSpec { pressures: vec![-1.0], ..CompareSpec::default() }, |_| {}).is_err());
    }
}
