//! The protocols of the paper (Sec. III) on top of the enthalpy and the minimizers:
//! [`jam`] (dilute random state to a jammed packing at `p_ext`), [`ladder`] (a pressure ladder
//! and the φ_J extrapolation) and [`shear`] (oscillatory or ramped shear stress).
//!
//! Each step is a [`relax`]: minimize the enthalpy of a packing under an external stress and
//! return the new packing, the minimizer's [`Report`] and a [`Summary`] of the final state.
//! Non-convergence is data (the report's status), not an error.

pub mod jam;
pub mod ladder;
pub mod settle;
pub mod shear;

use nalgebra::Matrix3;
use packing::Packing;

use crate::minimize::{Criterion, Lbfgs, Method, Minimizer, Monitor, Objective, Report, RunOptions};
use crate::{Enthalpy, EnthalpyConfig, EnthalpyStats, ExternalStress, SimError};

pub use jam::{initial_state, jam, CellFreed, FreeReason, JamSpec, Jammed, FREE_PHI};
pub use ladder::{fit_phi_j, ladder, Ladder, LadderStep, PhiJFit};
pub use settle::Settle;
pub use shear::{shear, Schedule, ShearHistory, ShearStep};

/// How to relax: the minimizer, its stopping criterion, the enthalpy's settings, the trace.
#[derive(Clone, Debug, PartialEq)]
pub struct RelaxOptions {
    /// The minimizer. Default preconditioned L-BFGS.
    pub method: Method,
    /// The stopping criterion (default: force, torque, pressure, stress residuals ≤ 1e-3).
    pub criterion: Criterion,
    /// The enthalpy's settings (cell mode, skin, step caps).
    pub enthalpy: EnthalpyConfig,
    /// Trace every this many iterations (0: none).
    pub trace_every: usize,
    /// Also stop once the observables the figures use have settled ([`Settle`]; the report's
    /// status is then `Settled`). `None` (the default): stop on the residuals alone.
    pub settle: Option<Settle>,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        RelaxOptions {
            method: Method::Lbfgs(Lbfgs::default()),
            criterion: Criterion::default(),
            enthalpy: EnthalpyConfig::default(),
            trace_every: 0,
            settle: None,
        }
    }
}

/// Observables of a relaxed state (lab frame; Y = 1, V_p = 1, lengths V_p^(1/3)).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Packing fraction φ = N V_p / V.
    pub phi: f64,
    /// Cell volume V (V_p).
    pub volume: f64,
    /// External pressure p_ext (Y).
    pub p_ext: f64,
    /// Internal pressure p_int = tr(σ_int)/3 (Y, compression positive).
    pub p_int: f64,
    /// Symmetric part of σ_int (Y).
    pub stress_sym: Matrix3<f64>,
    /// Frobenius norm of σ_int's antisymmetric part (Y).
    pub stress_antisym_norm: f64,
    /// τ_max, half the spread of the principal stresses (Y).
    pub tau_max: f64,
    /// Energy U (Y V_p).
    pub energy: f64,
    /// Enthalpy H = U + p_ext V + ½ tr(Σ g) (Y V_p).
    pub enthalpy: f64,
    /// Number of contacts N_c.
    pub n_contacts: usize,
    /// Z = 2 N_c / N (rattlers included).
    pub z: f64,
    /// ⟨δ⟩, mean contact depth V_ab/|S_ab| (V_p^(1/3)).
    pub mean_depth: f64,
}

/// The outcome of one relaxation.
#[derive(Clone, Debug)]
pub struct Relaxed {
    /// The final packing (metadata: `p_ext` and `cell_mode` set to this run's).
    pub packing: Packing,
    /// The minimizer's report.
    pub report: Report,
    /// Observables of the final state.
    pub summary: Summary,
    /// Enthalpy counters (evaluations, list builds, re-basings).
    pub stats: EnthalpyStats,
}

/// Reborrow an optional monitor for one call (shortening the trait object's lifetime).
pub(crate) fn reborrow<'s>(m: &'s mut Option<Monitor<'_>>) -> Option<Monitor<'s>> {
    match m {
        Some(f) => Some(&mut **f),
        None => None,
    }
}

/// Minimize the enthalpy of `packing` under `stress` with `opts`; `monitor` sees every iteration.
pub fn relax(packing: Packing, stress: ExternalStress, opts: &RelaxOptions, monitor: Option<Monitor<'_>>) -> Result<Relaxed, SimError> {
    let mut obj = Enthalpy::new(packing, stress, opts.enthalpy)?;
    let mut x = obj.initial_x();
    let run = RunOptions { trace_every: opts.trace_every };
    let report = match &opts.settle {
        None => opts.method.minimize(&mut obj, &mut x, &opts.criterion, &run, monitor),
        Some(rule) => settle::minimize(rule, &opts.method, &mut obj, &mut x, &opts.criterion, &run, monitor),
    };
    let mut g = vec![0.0; x.len()];
    let h = obj.eval(&x, &mut g);
    if !h.is_finite() {
        return Err(obj.last_error().cloned().unwrap_or_else(|| SimError::InvalidInput("final state is not finite".into())));
    }
    let mut packing = obj.packing_at(&x)?;
    packing.meta.p_ext = obj.stress().p_ext;
    packing.meta.cell_mode = obj.mode();
    let ev = obj.evaluation().expect("finite evaluation is cached");
    let summary = Summary {
        phi: packing.phi(),
        volume: packing.cell.volume(),
        p_ext: obj.stress().p_ext,
        p_int: ev.p_int,
        stress_sym: ev.stress_sym,
        stress_antisym_norm: ev.stress_antisym_norm,
        tau_max: ev.tau_max,
        energy: ev.energy,
        enthalpy: h,
        n_contacts: ev.n_contacts,
        z: ev.z,
        mean_depth: ev.mean_depth,
    };
    Ok(Relaxed { packing, report, summary, stats: obj.stats() })
}
