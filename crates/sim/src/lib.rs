//! The jamming engine: generic minimizers, the generalized enthalpy of a periodic packing, and
//! the protocols built on them.
//!
//! Units (the project's contract, docs/design.md §3.1): elastic modulus `Y = 1`,
//! grain volume `V_p = 1`; lengths in `V_p^(1/3)`, energies and enthalpies in `Y V_p`, stresses
//! and pressures in `Y`, compression positive. Orientations are unit quaternions body -> lab;
//! rotation vectors and torques are lab-frame.
//!
//! Layout:
//! - [`minimize`]: the [`minimize::Objective`] trait (a function of `x ∈ R^n` with its
//!   gradient, an optional diagonal preconditioner, an optional step cap and an optional hook
//!   to re-base variables), three minimizers behind one [`minimize::Minimizer`] trait
//!   (preconditioned L-BFGS with a strong-Wolfe line search, FIRE 2.0, Polak–Ribière+
//!   nonlinear CG), the convergence [`minimize::Criterion`] and the run [`minimize::Report`].
//! - [`rotation`]: rotation vectors about reference orientations and the left Jacobian of SO(3).
//! - [`enthalpy`]: the generalized enthalpy `H = U + p_ext V + ½ tr(Σ g)` of a packing with its
//!   exact gradient in fractional coordinates, rotation vectors and the metric, as an objective.
//! - [`protocol`]: jam, pressure ladder with the φ_J fit, oscillatory and ramped shear.
//!
//! Example: minimize the Rosenbrock function with L-BFGS.
//! ```
//! use sim::minimize::{Criterion, Lbfgs, Minimizer, Objective, RunOptions, Status};
//! struct Rosen;
//! impl Objective for Rosen {
//!     fn dim(&self) -> usize { 2 }
//!     fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
//!         let (a, b) = (1.0 - x[0], x[1] - x[0] * x[0]);
//!         g[0] = -2.0 * a - 400.0 * x[0] * b;
//!         g[1] = 200.0 * b;
//!         a * a + 100.0 * b * b
//!     }
//! }
//! let mut x = vec![-1.2, 1.0];
//! let crit = Criterion { gradient: 1e-8, ..Criterion::default() };
//! let report = Lbfgs::default().minimize(&mut Rosen, &mut x, &crit, &RunOptions::default(), None);
//! assert_eq!(report.status, Status::Converged);
//! assert!((x[0] - 1.0).abs() < 1e-6 && (x[1] - 1.0).abs() < 1e-6);
//! ```

pub mod compare;
pub mod enthalpy;
mod error;
pub mod minimize;
pub mod protocol;
pub mod rotation;

pub use enthalpy::{Enthalpy, EnthalpyConfig, EnthalpyStats, ExternalStress};
pub use error::SimError;
pub use packing::CellMode;
