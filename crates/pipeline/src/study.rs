//! Stage two: resolved, validated studies. These are what the expansion reads and what task
//! parameters are made of (so their serde form is part of the cache key: renaming a field
//! changes every key).
//!
//! Units as in [`crate::spec`]: pressures in Y, compression positive; `*_over_p` are ratios to
//! p_ext; angles in degrees; R_min-relative lengths where stated.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use crate::spec::{AnalyzeAt, CellMode, Minimizer, StopRule};

/// Steps past the closed form that [`Shape::min_dilute_n`] tries: the closed form is off by
/// rounding only (one step in practice).
pub const DILUTE_ROUNDING_STEPS: u64 = 4;

/// A grain shape, scaled to unit volume V_p = 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Shape {
    /// Regular tetrahedron.
    Tetrahedron,
    /// Cube.
    Cube,
    /// Sphere.
    Sphere,
    /// Octahedral family: the cube |x_i| <= a cut by |x|+|y|+|z| <= (2s+1) a, s in [0, 1].
    Octahedral {
        /// Shape parameter s (0 octahedron, 0.25 truncated octahedron, 0.5 cuboctahedron,
        /// 1 cube).
        s: f64,
    },
}

impl Shape {
    /// The shape's kind as the study files and tables name it (`tetrahedron`, `cube`,
    /// `sphere`, `octahedral`).
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Tetrahedron => "tetrahedron",
            Shape::Cube => "cube",
            Shape::Sphere => "sphere",
            Shape::Octahedral { .. } => "octahedral",
        }
    }

    /// A label for task names: `tetrahedron`, `octahedral-s0.25`.
    pub fn label(&self) -> String {
        match self {
            Shape::Tetrahedron => "tetrahedron".into(),
            Shape::Cube => "cube".into(),
            Shape::Sphere => "sphere".into(),
            Shape::Octahedral { s } => format!("octahedral-s{s}"),
        }
    }

    /// Circumradius of the unit-volume shape about its centre, in V_p^(1/3) (closed forms of
    /// the geometry `geom::Shape` builds; a root test compares the two). For the octahedral
    /// family with half-width 1 and c = 2s + 1: the farthest vertices are (1, 2s, 0) for
    /// s <= 1/2 and (1, 1, 2s - 1) above, and the volume is (4/3) c^3 - 4 (c - 1)^3 (the
    /// octahedron less its six caps beyond the cube) for s <= 1/2, 8 - (4/3) (3 - c)^3 (the
    /// cube less eight corners) above.
    pub fn circumradius(&self) -> f64 {
        match *self {
            Shape::Tetrahedron => (6.0 * 2f64.sqrt()).cbrt() * 6f64.sqrt() / 4.0,
            Shape::Cube => 3f64.sqrt() / 2.0,
            Shape::Sphere => (3.0 / (4.0 * std::f64::consts::PI)).cbrt(),
            Shape::Octahedral { s } => {
                let c = 2.0 * s + 1.0;
                let (r2, v) = if s <= 0.5 {
                    (1.0 + 4.0 * s * s, 4.0 / 3.0 * c.powi(3) - 4.0 * (c - 1.0).powi(3))
                } else {
                    (2.0 + (2.0 * s - 1.0).powi(2), 8.0 - 4.0 / 3.0 * (3.0 - c).powi(3))
                };
                r2.sqrt() / v.cbrt()
            }
        }
    }

    /// Whether N grains of this shape fit the jam's dilute random initial state at packing
    /// fraction `phi_init`: the rule of `sim::protocol::initial_state`, which needs the
    /// bounding-sphere diameter below a quarter of the cubic cell's edge (N V_p / phi_init)^(1/3).
    pub fn fits_dilute_cell(&self, n: u64, phi_init: f64) -> bool {
        let edge = (n as f64 / phi_init).cbrt();
        2.0 * self.circumradius() / edge < 0.25
    }

    /// The smallest N for which [`Shape::fits_dilute_cell`] holds at `phi_init`, or `None`
    /// when there is none to find: `phi_init` outside (0, 1) or a shape whose circumradius is
    /// not finite (an octahedral s that is NaN or infinite). The closed form lands within
    /// rounding of the boundary, so at most [`DILUTE_ROUNDING_STEPS`] steps settle it; the
    /// search never depends on the inputs being valid to end.
    pub fn min_dilute_n(&self, phi_init: f64) -> Option<u64> {
        let r = self.circumradius();
        if !(r.is_finite() && phi_init > 0.0 && phi_init < 1.0) {
            return None;
        }
        // edge > 8 R  <=>  N > 512 R^3 phi_init; step past rounding at the boundary.
        let n0 = (512.0 * r.powi(3) * phi_init).floor().max(0.0) as u64;
        (n0..n0.saturating_add(DILUTE_ROUNDING_STEPS))
            .map(|n| n.max(1))
            .find(|&n| self.fits_dilute_cell(n, phi_init))
    }
}

/// The pressure ladder of one realization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ladder {
    /// Jamming pressure p_ext of the first minimization, Y.
    pub p_jam: f64,
    /// Lower pressures, Y, strictly decreasing, each below `p_jam`.
    pub steps: Vec<f64>,
    /// Number of lowest-pressure packings in the phi_J fit (2 ..= steps.len() + 1).
    pub fit_points: usize,
}

impl Ladder {
    /// All pressures in order: p_jam, then the steps.
    pub fn pressures(&self) -> Vec<f64> {
        std::iter::once(self.p_jam).chain(self.steps.iter().copied()).collect()
    }
}

/// Convergence tolerances (relative, dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// Largest grain-gradient component of H over p_ext V_p^(2/3).
    pub gradient: f64,
    /// Largest component of sigma_int - sigma_ext over p_ext.
    pub stress: f64,
    /// Relative change of H over one iteration.
    pub energy: f64,
}

/// What a minimization does. Thread counts are not here: results must not depend on them,
/// so they are not part of a task's identity (see [`Study::threads`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Packing fraction of the random initial state.
    pub phi_init: f64,
    /// Minimizer.
    pub minimizer: Minimizer,
    /// L-BFGS history length.
    pub lbfgs_memory: u64,
    /// Diagonal preconditioning.
    pub preconditioning: bool,
    /// Convergence tolerances.
    pub tolerances: Tolerances,
    /// Iteration cap per minimization (reaching it is reported in the result, not an error).
    pub max_iterations: u64,
    /// Trace interval in iterations (0: none).
    pub trace_every: u64,
    /// When a minimization stops.
    pub stop: StopRule,
}

/// Analysis settings of one packing. Which packings are analyzed is [`Study::analyze_at`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// Face-face threshold on theta_ff, degrees.
    pub theta_ff_deg: f64,
    /// RDF bins.
    pub rdf_bins: u64,
    /// RDF range and T's upper limit, in R_min.
    pub rdf_r_max: f64,
    /// Bandwidth of the theta_ff kernel density, degrees.
    pub kde_bandwidth_deg: f64,
    /// Compute the random-orientation S2 baseline.
    pub random_baseline: bool,
}

/// A shear schedule applied to a jammed packing (stress control: sigma_ext,xy(t) =
/// sigma0_xy + Delta tau_xy(t), other components held at their jammed values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ShearSchedule {
    /// Delta tau_xy(t) = amplitude_over_p p_ext sin(2 pi t / period), t in pseudo-time.
    Oscillatory {
        /// Schedule name.
        name: String,
        /// Amplitude over p_ext.
        amplitude_over_p: f64,
        /// Period, pseudo-time units.
        period: f64,
        /// Minimizations per period.
        steps_per_period: u64,
        /// Periods; each period is one chained task.
        cycles: u64,
    },
    /// tau_xy rises linearly from 0 to max_over_p p_ext in `steps` minimizations, then back.
    Ramp {
        /// Schedule name.
        name: String,
        /// Largest tau_xy over p_ext.
        max_over_p: f64,
        /// Minimizations each way; the way up and the way down are two chained tasks.
        steps: u64,
    },
}

impl ShearSchedule {
    /// The schedule's name.
    pub fn name(&self) -> &str {
        match self {
            ShearSchedule::Oscillatory { name, .. } | ShearSchedule::Ramp { name, .. } => name,
        }
    }

    /// Names of the chained segments: `cycle1..cycleN` or `up`, `down`.
    pub fn segments(&self) -> Vec<String> {
        match self {
            ShearSchedule::Oscillatory { cycles, .. } => {
                (1..=*cycles).map(|c| format!("cycle{c}")).collect()
            }
            ShearSchedule::Ramp { .. } => vec!["up".into(), "down".into()],
        }
    }
}

/// One protocol variant of a study (a point of its sweep; one variant with an empty label when
/// the study has no sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Label used in task names (`lbfgs-g1e-8-L3`), empty without a sweep.
    pub label: String,
    /// Protocol of the variant.
    pub protocol: Protocol,
    /// Ladder of the variant.
    pub ladder: Ladder,
}

/// A validated study with the profile applied.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// The study file.
    pub file: PathBuf,
    /// Shapes (octahedral s values expanded, one entry each).
    pub shapes: Vec<Shape>,
    /// (N, seeds) per size, in the file's order.
    pub realizations: Vec<(u64, Vec<u64>)>,
    /// Cell modes.
    pub cells: Vec<CellMode>,
    /// Protocol variants.
    pub variants: Vec<Variant>,
    /// Analysis settings.
    pub analysis: Analysis,
    /// Which packings are analyzed.
    pub analyze_at: AnalyzeAt,
    /// Threads one minimization may use (thread demand of jam, relax and shear tasks).
    pub threads: u64,
    /// Shear schedules.
    pub shear: Vec<ShearSchedule>,
    /// Figures fed.
    pub figures: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smallest_dilute_n_ends_on_any_input() {
        // A NaN or infinite s once made this search run forever (`jamflow check` spun).
        for s in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(Shape::Octahedral { s }.min_dilute_n(0.01), None, "s = {s}");
        }
        for phi in [f64::NAN, 0.0, -1.0, 1.0, f64::INFINITY] {
            assert_eq!(Shape::Cube.min_dilute_n(phi), None, "phi_init = {phi}");
        }
        for shape in [Shape::Tetrahedron, Shape::Cube, Shape::Sphere, Shape::Octahedral { s: 0.25 }]
        {
            for phi in [1e-6, 1e-3, 0.3, 0.49] {
                let n = shape.min_dilute_n(phi).unwrap();
                assert!(
                    shape.fits_dilute_cell(n, phi)
                        && (n == 1 || !shape.fits_dilute_cell(n - 1, phi)),
                    "{shape:?} at {phi}: {n}"
                );
            }
        }
    }
}
