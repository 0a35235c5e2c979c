//! Shear under stress control (paper Sec. III.A.2, III.B).
//!
//! From a jammed packing with cell matrix `h_0` and symmetric internal stress `σ⁰` (its
//! pressure `p = tr σ⁰ / 3`, deviator `τ⁰ = σ⁰ - p I`), the external stress follows
//! `σ_ext,xy(t) = σ⁰_xy + Δτ_xy(t)` (and `yx` alike), every other component held at its jammed
//! value. Each step relaxes with all six cell degrees of freedom active (so σ_int = σ_ext after
//! minimization, the paper's procedure for both variable- and fixed-cell jammed packings),
//! starting from the previous step. `τ_ext(t) = τ⁰ + Δτ(t) (e_x e_yᵀ + e_y e_xᵀ)` is applied
//! exactly at `h~ = h_0` (see [`crate::enthalpy`] for how it departs at finite strain).
//!
//! Per step: the strain `ε = ½ (h_0⁻ᵀ g h_0⁻¹ - I)`, `ε_V = V/V_0 - 1`, σ_int, H, Z, and the
//! minimizer's iterations and status.

use nalgebra::Matrix3;
use packing::{CellMode, Packing};

use super::{reborrow, relax, RelaxOptions, Summary};
use crate::minimize::{Monitor, Report};
use crate::{ExternalStress, SimError};

/// The shear-stress schedule Δτ_xy(t) in units of Y, at integer pseudo-time steps t = 0, 1, ...
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// Δτ(t) = amplitude · sin(2π t / steps_per_period), for `cycles` periods (t = 1 ..= cycles · steps_per_period).
    Oscillatory {
        /// Amplitude (Y).
        amplitude: f64,
        /// Steps per period (≥ 4).
        steps_per_period: usize,
        /// Number of periods (≥ 1).
        cycles: usize,
    },
    /// Δτ rises linearly from 0 to `max` in `steps_up` steps and returns to 0 in as many.
    Ramp {
        /// Largest shear stress difference (Y).
        max: f64,
        /// Steps from 0 to `max` (≥ 1).
        steps_up: usize,
    },
}

impl Schedule {
    /// The Δτ values (Y) of steps 1, 2, ... (step 0, Δτ = 0, is the starting state).
    pub fn values(&self) -> Result<Vec<f64>, SimError> {
        match *self {
            Schedule::Oscillatory { amplitude, steps_per_period, cycles } => {
                if !(amplitude.is_finite()) || steps_per_period < 4 || cycles == 0 {
                    return Err(SimError::InvalidInput("oscillatory schedule: finite amplitude, ≥ 4 steps per period, ≥ 1 cycle".into()));
                }
                let m = steps_per_period * cycles;
                Ok((1..=m).map(|t| amplitude * (std::f64::consts::TAU * t as f64 / steps_per_period as f64).sin()).collect())
            }
            Schedule::Ramp { max, steps_up } => {
                if !max.is_finite() || steps_up == 0 {
                    return Err(SimError::InvalidInput("ramp schedule: finite maximum and ≥ 1 step".into()));
                }
                let up = (1..=steps_up).map(|t| max * t as f64 / steps_up as f64);
                let down = (0..steps_up).rev().map(|t| max * t as f64 / steps_up as f64);
                Ok(up.chain(down).collect())
            }
        }
    }
}

/// One step of a shear history.
#[derive(Clone, Debug)]
pub struct ShearStep {
    /// Pseudo-time t (0 = the relaxed starting state).
    pub t: usize,
    /// Applied shear stress difference Δτ_xy (Y).
    pub dtau: f64,
    /// Strain ε relative to h_0 (dimensionless, h_0's frame).
    pub strain: Matrix3<f64>,
    /// Volumetric strain ε_V = V/V_0 - 1.
    pub volumetric_strain: f64,
    /// Observables (σ_int, H, Z, ...).
    pub summary: Summary,
    /// The minimizer's report.
    pub report: Report,
}

/// A shear history.
#[derive(Clone, Debug)]
pub struct ShearHistory {
    /// The jammed stress σ⁰ (symmetric, Y) the schedule is added to.
    pub sigma0: Matrix3<f64>,
    /// The reference cell matrix h_0.
    pub h0: Matrix3<f64>,
    /// Steps, starting with t = 0.
    pub steps: Vec<ShearStep>,
    /// The packing after the last step.
    pub packing: Packing,
}

/// Shear `packing` along `schedule` (module doc). `opts.enthalpy.mode` is set to variable.
pub fn shear(
    packing: Packing,
    schedule: &Schedule,
    opts: &RelaxOptions,
    mut monitor: Option<Monitor<'_>>,
    mut on_step: impl FnMut(&ShearStep),
) -> Result<ShearHistory, SimError> {
    let values = schedule.values()?;
    let ev = packing::evaluate(&packing)?;
    let sigma0 = ev.stress_sym;
    let p = sigma0.trace() / 3.0;
    if !(p > 0.0) {
        return Err(SimError::InvalidInput(format!("the packing to shear must be jammed (p_int = {p})")));
    }
    let tau0 = sigma0 - Matrix3::from_diagonal_element(p);
    let h0 = *packing.cell.h();
    let mut o = opts.clone();
    o.enthalpy.mode = CellMode::Variable;
    let mut e_xy = Matrix3::zeros();
    e_xy[(0, 1)] = 1.0;
    e_xy[(1, 0)] = 1.0;
    let mut current = packing;
    let mut steps = Vec::with_capacity(values.len() + 1);
    for (t, dtau) in std::iter::once(0.0).chain(values).enumerate() {
        let stress = ExternalStress { p_ext: p, tau: tau0 + e_xy * dtau, h0 };
        let r = relax(current, stress, &o, reborrow(&mut monitor))?;
        current = r.packing;
        let step = ShearStep {
            t,
            dtau,
            strain: current.cell.strain(&h0),
            volumetric_strain: current.cell.volumetric_strain(&h0),
            summary: r.summary,
            report: r.report,
        };
        on_step(&step);
        steps.push(step);
    }
    Ok(ShearHistory { sigma0, h0, steps, packing: current })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedules_have_the_documented_values() {
        let o = Schedule::Oscillatory { amplitude: 2.0, steps_per_period: 4, cycles: 2 }.values().unwrap();
        let want = [2.0, 0.0, -2.0, 0.0, 2.0, 0.0, -2.0, 0.0];
        assert_eq!(o.len(), 8);
        for (a, b) in o.iter().zip(want) {
            assert!((a - b).abs() < 1e-12);
        }
        let r = Schedule::Ramp { max: 3.0, steps_up: 3 }.values().unwrap();
        assert_eq!(r, vec![1.0, 2.0, 3.0, 2.0, 1.0, 0.0]);
        assert!(Schedule::Ramp { max: 1.0, steps_up: 0 }.values().is_err());
        assert!(Schedule::Oscillatory { amplitude: 1.0, steps_per_period: 2, cycles: 1 }.values().is_err());
    }
}
