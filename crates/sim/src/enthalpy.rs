//! The generalized enthalpy of a periodic packing as an [`Objective`] (docs/design.md §3.5, paper Sec. II).
//!
//! ```text
//!   H(s, θ, g) = U(s, θ, g) + p_ext sqrt(det g) + ½ tr(Σ g),     Σ = V_0 h_0⁻¹ τ_ext h_0⁻ᵀ
//! ```
//!
//! - `s_i` fractional coordinates (lab centroid `r_i = h~ s_i`, `h~ = g^(1/2)` symmetric);
//! - `θ_i` lab-frame rotation vectors about reference orientations, `q_i = exp(θ_i) q_ref,i`
//!   ([`crate::rotation`]); absent for spheres;
//! - `g` the metric: its six independent entries (Voigt order 00, 11, 22, 12, 02, 01) in
//!   [`CellMode::Variable`], or one scale `c` with `g = c ĝ` (`ĝ` the starting metric normalised
//!   to unit determinant; `c = L²` for a cubic cell) in [`CellMode::FixedShape`];
//! - `p_ext` the external pressure and `τ_ext` the deviatoric external stress (Cartesian, unit
//!   Y, compression positive), `h_0` the reference cell matrix of a shear protocol and
//!   `V_0 = det h_0`.
//!
//! Exact gradient (each piece is checked against finite differences in the tests):
//! - `∂H/∂s_i = -h~ᵀ F_i`, `F_i` the net contact force (lab frame);
//! - `∂H/∂θ_i = -J_l(θ_i)ᵀ T_i`, `T_i` the net lab-frame torque, `J_l` the left Jacobian;
//! - through the cell: every contact's separation is `d = h~ Δs` (Δs the image-resolved
//!   fractional separation), so `∂U/∂h~ = Σ_c F_{a<-b} ⊗ Δs = -V σ_int h~⁻ᵀ` with the full
//!   (not symmetrised) `σ_int = (1/V) Σ_c F_{a<-b} ⊗ (r_a - r_b)`. The chain rule through
//!   `h~ = g^(1/2)` is the adjoint of the Sylvester derivative (`cell::Cell::grad_g_from_grad_h`);
//!   adding `p_ext ∂V/∂g = ½ p_ext V g⁻¹` and `½ Σ` gives the symmetric `G = ∂H/∂g`, and the
//!   independent entries get `G_ii` and `G_ij + G_ji`; in fixed-shape mode `∂H/∂c = tr(G ĝ)`.
//!
//! Stationarity. At torque balance (σ_int symmetric) `∂H/∂g = 0` is exactly
//! `σ_int = σ_eff := p_ext I + h~ Σ h~ / V = p_ext I + (V_0/V) F τ_ext Fᵀ`, `F = h~ h_0⁻¹`.
//! So the applied deviatoric stress is `τ_ext` exactly at `h~ = h_0`; at strain ε it is
//! `(V_0/V) F τ_ext Fᵀ`, which departs from `τ_ext` by `O(|ε| |τ_ext|)` (a second-order effect
//! for shear stresses of order 1e-2 p_ext and strains of order 1e-3). The residuals compare
//! `σ_int` with this `σ_eff`, the stress the enthalpy actually targets; for hydrostatic jamming
//! (`τ_ext = 0`) `σ_eff = p_ext I` exactly. In fixed-shape mode only the pressure balances:
//! `p_int = p_ext + tr(h~ Σ h~)/(3V)`.

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

use cell::{independent_gradient, matrix_from_sym6, sym6_from_matrix, Cell, NeighborList};
use packing::{CellMode, Evaluation, Packing};

use crate::minimize::{Objective, Residuals};
use crate::rotation::{compose, left_jacobian};
use crate::SimError;

/// The external state of stress (Cartesian, unit Y, compression positive).
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalStress {
    /// External pressure `p_ext` (Y), finite and > 0.
    pub p_ext: f64,
    /// Deviatoric external stress `τ_ext` (Y): symmetric and traceless.
    pub tau: Matrix3<f64>,
    /// Reference cell matrix `h_0` (columns lattice vectors, V_p^(1/3)); `τ_ext` is applied
    /// exactly when `h~ = h_0`.
    pub h0: Matrix3<f64>,
}

impl ExternalStress {
    /// Hydrostatic stress `p_ext I` (`τ_ext = 0`; `h_0` then does not matter: identity).
    pub fn hydrostatic(p_ext: f64) -> Self {
        ExternalStress { p_ext, tau: Matrix3::zeros(), h0: Matrix3::identity() }
    }

    /// `Σ = V_0 h_0⁻¹ τ_ext h_0⁻ᵀ` (lattice frame, unit Y V_p^(1/3)); `None` if `h_0` is singular.
    pub fn sigma_lattice(&self) -> Option<Matrix3<f64>> {
        let inv = self.h0.try_inverse()?;
        Some(inv * self.tau * inv.transpose() * self.h0.determinant())
    }

    /// The nominal external stress `σ_ext = p_ext I + τ_ext` (Y).
    pub fn nominal(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal_element(self.p_ext) + self.tau
    }

    fn validate(&self) -> Result<(), SimError> {
        if !(self.p_ext.is_finite() && self.p_ext > 0.0) {
            return Err(SimError::InvalidInput(format!("p_ext = {} must be finite and > 0", self.p_ext)));
        }
        if self.tau.iter().any(|v| !v.is_finite()) || self.h0.iter().any(|v| !v.is_finite()) {
            return Err(SimError::InvalidInput("τ_ext and h_0 must be finite".into()));
        }
        let scale = self.tau.amax().max(self.p_ext);
        if (self.tau - self.tau.transpose()).amax() > 1e-12 * scale {
            return Err(SimError::InvalidInput("τ_ext must be symmetric".into()));
        }
        if self.tau.trace().abs() > 1e-12 * scale {
            return Err(SimError::InvalidInput(format!("τ_ext must be traceless (trace {})", self.tau.trace())));
        }
        if !(self.h0.determinant() > 0.0) {
            return Err(SimError::InvalidInput("h_0 must have a positive determinant".into()));
        }
        Ok(())
    }
}

/// Settings of the enthalpy objective (lengths in V_p^(1/3), angles in rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnthalpyConfig {
    /// Which cell degrees of freedom vary. Default variable.
    pub mode: CellMode,
    /// Neighbour-list skin as a multiple of the circumradius `R_c` (interaction cutoff `2 R_c`).
    /// Default 0.4: rebuilt after about 15 % of isotropic shrinking or 0.2 R_c of relative motion.
    pub skin_factor: f64,
    /// Rotation vectors longer than this (rad) are absorbed into the reference orientation
    /// after an accepted step. Default 1.0 (J_l stays well conditioned, far from 2π).
    pub rebase_angle: f64,
    /// Largest grain displacement of one trial step, Cartesian, V_p^(1/3). Default 0.2.
    pub max_displacement: f64,
    /// Largest grain rotation of one trial step (rad). Default 0.3.
    pub max_rotation: f64,
    /// Largest strain increment `|δε|_F`, `δε = ½ h~⁻¹ δg h~⁻¹`, of one trial step. Default 0.05.
    pub max_strain: f64,
    /// Multiplier of the cell block of the preconditioner (see [`Enthalpy`]'s preconditioner).
    /// Default 1.
    pub cell_weight: f64,
    /// Refresh the Gauss–Newton part of the preconditioner every this many calls (0: the
    /// purely geometric preconditioner; see [`Enthalpy`]'s preconditioner). Default 0: measured
    /// on jams of 100 tetrahedra at 1e-4 (seeds 1–4) it does not reduce the iteration count,
    /// and with the cell block taken from contacts alone a variable cell of spheres drifts flat
    /// (its shape is a soft mode the geometric estimate holds stiff).
    pub gauss_newton_every: usize,
    /// Floor of the Gauss–Newton stiffness of each variable, as a fraction of the mean contact
    /// stiffness spread geometrically (dimensionless): keeps rattlers and barely touching grains
    /// from taking steps far beyond everyone else's. Default 0.05.
    pub gauss_newton_floor: f64,
    /// Offer L-BFGS the Gauss–Newton 6×6 blocks of each grain (translation and rotation
    /// coupled) and of the cell, instead of their diagonal. Default true.
    pub gauss_newton_blocks: bool,
}

impl Default for EnthalpyConfig {
    fn default() -> Self {
        EnthalpyConfig {
            mode: CellMode::Variable,
            skin_factor: 0.4,
            rebase_angle: 1.0,
            max_displacement: 0.2,
            max_rotation: 0.3,
            max_strain: 0.05,
            cell_weight: 1.0,
            gauss_newton_every: 0,
            gauss_newton_floor: 0.05,
            gauss_newton_blocks: true,
        }
    }
}

/// Counters of an [`Enthalpy`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EnthalpyStats {
    /// Evaluations of H and its gradient.
    pub evaluations: u64,
    /// Neighbour-list builds.
    pub list_builds: u64,
    /// Grains re-based.
    pub grains_rebased: u64,
}

/// The Gauss–Newton Hessian estimate of the contact energy: its diagonal (one entry per
/// variable) and its diagonal blocks: per grain over (s_i, θ_i) (6×6; the θ rows are zero for
/// spheres), and over the cell variables (top-left 6×6 or 1×1).
struct GnStiffness {
    diag: Vec<f64>,
    grain: Vec<Matrix6<f64>>,
    cell: Matrix6<f64>,
}

/// The block preconditioner: the inverses of [`GnStiffness`]'s blocks with the floor added
/// (same layout).
struct Blocks {
    grain: Vec<Matrix6<f64>>,
    cell: Matrix6<f64>,
}

struct Cache {
    x: Vec<f64>,
    eval: Evaluation,
    enthalpy: f64,
    cell: Cell,
}

/// The generalized enthalpy of a packing under an [`ExternalStress`] (module doc).
pub struct Enthalpy {
    packing: Packing,
    q_ref: Vec<UnitQuaternion<f64>>,
    rotations: bool,
    stress: ExternalStress,
    sigma: Matrix3<f64>,
    g_hat: Matrix3<f64>,
    config: EnthalpyConfig,
    nl: Option<NeighborList>,
    cutoff: f64,
    skin: f64,
    rho2: f64,
    cache: Option<Cache>,
    last_error: Option<SimError>,
    stats: EnthalpyStats,
    /// Gauss–Newton stiffness at its last refresh (None: none yet, or no contacts).
    gn: Option<GnStiffness>,
    /// The block preconditioner of the last preconditioner call, if it was Gauss–Newton.
    blocks: Option<Blocks>,
    /// Preconditioner calls since the last Gauss–Newton refresh.
    gn_age: usize,
}

/// Mean squared distance from the centroid over the body, `(1/V) ∫ |x|² dV` (V_p^(2/3)), by a
/// fan of tetrahedra from the centroid: for a tetrahedron (0, a, b, c),
/// `∫ |x|² = V_t (|a|² + |b|² + |c|² + |a + b + c|²) / 20`.
fn gyration_radius2(shape: &geom::Shape) -> f64 {
    let (v, f) = (shape.vertices(), shape.faces());
    if f.is_empty() {
        let r = shape.circumradius();
        return 0.6 * r * r;
    }
    let (mut vol, mut m2) = (0.0, 0.0);
    for face in f {
        let a = v[face[0]];
        for k in 1..face.len() - 1 {
            let (b, c) = (v[face[k]], v[face[k + 1]]);
            let vt = a.dot(&b.cross(&c)) / 6.0;
            vol += vt;
            m2 += vt * (a.norm_squared() + b.norm_squared() + c.norm_squared() + (a + b + c).norm_squared()) / 20.0;
        }
    }
    m2 / vol
}

impl Enthalpy {
    /// The enthalpy of `packing` (its current state is the starting point, `θ = 0`) under
    /// `stress`, with `config`.
    pub fn new(packing: Packing, stress: ExternalStress, config: EnthalpyConfig) -> Result<Enthalpy, SimError> {
        packing.validate()?;
        stress.validate()?;
        for (name, v) in [
            ("skin_factor", config.skin_factor),
            ("rebase_angle", config.rebase_angle),
            ("max_displacement", config.max_displacement),
            ("max_rotation", config.max_rotation),
            ("max_strain", config.max_strain),
            ("cell_weight", config.cell_weight),
            ("gauss_newton_floor", config.gauss_newton_floor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::InvalidInput(format!("{name} = {v} must be finite and > 0")));
            }
        }
        let sigma = stress.sigma_lattice().ok_or_else(|| SimError::InvalidInput("h_0 is singular".into()))?;
        let g = *packing.cell.metric();
        let g_hat = g / g.determinant().cbrt();
        let rotations = packing.shape.polyhedron().is_some();
        let rc = packing.shape.circumradius();
        let rho2 = gyration_radius2(&packing.shape);
        Ok(Enthalpy {
            q_ref: packing.q.clone(),
            packing,
            rotations,
            stress,
            sigma,
            g_hat,
            config,
            nl: None,
            cutoff: 2.0 * rc,
            skin: config.skin_factor * rc,
            rho2,
            cache: None,
            last_error: None,
            stats: EnthalpyStats::default(),
            gn: None,
            blocks: None,
            gn_age: 0,
        })
    }

    /// Number of grains N.
    pub fn n(&self) -> usize {
        self.packing.n()
    }

    fn off_theta(&self) -> usize {
        3 * self.n()
    }

    fn off_cell(&self) -> usize {
        3 * self.n() + if self.rotations { 3 * self.n() } else { 0 }
    }

    /// Whether orientations are variables (false for spheres).
    pub fn has_rotations(&self) -> bool {
        self.rotations
    }

    /// The cell mode.
    pub fn mode(&self) -> CellMode {
        self.config.mode
    }

    /// The external stress.
    pub fn stress(&self) -> &ExternalStress {
        &self.stress
    }

    /// Counters.
    pub fn stats(&self) -> EnthalpyStats {
        self.stats
    }

    /// The error behind the last non-finite evaluation (a metric that is not positive
    /// definite, a failed pair search or kernel call), if any.
    pub fn last_error(&self) -> Option<&SimError> {
        self.last_error.as_ref()
    }

    /// Variables of the current state: `s`, `θ = 0`, and the cell entries.
    pub fn initial_x(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.dim()];
        for (i, s) in self.packing.s.iter().enumerate() {
            x[3 * i..3 * i + 3].copy_from_slice(s.as_slice());
        }
        let g = *self.packing.cell.metric();
        let oc = self.off_cell();
        match self.config.mode {
            CellMode::Variable => x[oc..oc + 6].copy_from_slice(&sym6_from_matrix(&g)),
            CellMode::FixedShape => x[oc] = g.determinant().cbrt(),
        }
        x
    }

    /// The metric `g(x)` (V_p^(2/3)).
    pub fn metric(&self, x: &[f64]) -> Matrix3<f64> {
        let oc = self.off_cell();
        match self.config.mode {
            CellMode::Variable => {
                let mut v = [0.0; 6];
                v.copy_from_slice(&x[oc..oc + 6]);
                matrix_from_sym6(&v)
            }
            CellMode::FixedShape => self.g_hat * x[oc],
        }
    }

    fn orientation(&self, x: &[f64], i: usize) -> UnitQuaternion<f64> {
        if self.rotations {
            let o = self.off_theta() + 3 * i;
            compose(&Vector3::new(x[o], x[o + 1], x[o + 2]), &self.q_ref[i])
        } else {
            self.q_ref[i]
        }
    }

    /// The packing at state `x` (metadata kept). Errors if `g(x)` is not a valid metric.
    pub fn packing_at(&self, x: &[f64]) -> Result<Packing, SimError> {
        let mut p = self.packing.clone();
        p.cell = Cell::from_metric(self.metric(x))?;
        for i in 0..self.n() {
            p.s[i] = Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
            p.q[i] = self.orientation(x, i);
        }
        Ok(p)
    }

    /// The evaluation (contacts, forces, torques, stress) at the point last evaluated, if it was
    /// finite.
    pub fn evaluation(&self) -> Option<&Evaluation> {
        self.cache.as_ref().map(|c| &c.eval)
    }

    /// The cell at the point last evaluated.
    pub fn cell(&self) -> Option<&Cell> {
        self.cache.as_ref().map(|c| &c.cell)
    }

    /// The effective external stress the enthalpy balances at cell `cell`:
    /// `σ_eff = p_ext I + h~ Σ h~ / V` (Cartesian, Y; module doc).
    pub fn effective_stress(&self, cell: &Cell) -> Matrix3<f64> {
        let h = cell.h();
        Matrix3::from_diagonal_element(self.stress.p_ext) + h * self.sigma * h / cell.volume()
    }

    fn fail(&mut self, e: SimError, grad: &mut [f64]) -> f64 {
        self.last_error = Some(e);
        self.cache = None;
        grad.iter_mut().for_each(|g| *g = f64::NAN);
        f64::INFINITY
    }

    fn ensure_cache(&mut self, x: &[f64]) {
        if self.cache.as_ref().map_or(true, |c| c.x.as_slice() != x) {
            let mut g = vec![0.0; x.len()];
            self.eval(x, &mut g);
        }
    }

    /// The geometric preconditioner (inverse curvature estimates, up to a common stiffness):
    /// - `s`: `(g⁻¹)_aa` (the translational Hessian is `h~ K h~ ≈ κ g`);
    /// - `θ`: `1 / R_g²`, `R_g` the grain's radius of gyration;
    /// - cell: a homogeneous strain `ε = ½ h~⁻¹ δg h~⁻¹` shifts every contact by about `ε d`
    ///   (d = V_p^(1/3)), so `∂²H/∂c² ≈ N κ d² / (8 c²)` for the isotropic scale `g = c ĝ`; the
    ///   single entries, which strain contacts less (orientation averages ⟨n_x⁴⟩ = 1/5,
    ///   ⟨4 n_x² n_y²⟩ = 4/15), are softer: `P_ii = 5 (8/N) g_ii²`,
    ///   `P_ij = (15/4) (8/N) (g_ii g_jj + g_ij²)`; all times `cell_weight`.
    fn geometric_preconditioner(&self, x: &[f64], diag: &mut [f64]) -> bool {
        let g = self.metric(x);
        let ginv = match g.try_inverse() {
            Some(m) => m,
            None => return false,
        };
        let n = self.n();
        for i in 0..n {
            for a in 0..3 {
                diag[3 * i + a] = ginv[(a, a)];
            }
        }
        if self.rotations {
            let ot = self.off_theta();
            diag[ot..ot + 3 * n].iter_mut().for_each(|d| *d = 1.0 / self.rho2);
        }
        // Scaled by g's own entries (the diagonal of δG -> g δG g), so a pressure-only gradient
        // ½ p V g⁻¹ shrinks every direction at the same relative rate: a diagonal preconditioner
        // with one common scale would shrink short directions faster and flatten the cell while
        // no contact resists its shape (a zero mode of H in the dilute stage).
        let iso = self.config.cell_weight * 8.0 / n as f64;
        let oc = self.off_cell();
        match self.config.mode {
            CellMode::Variable => {
                for (k, &(i, j)) in cell::SYM6_INDEX.iter().enumerate() {
                    diag[oc + k] = if i == j {
                        iso * 5.0 * g[(i, i)] * g[(i, i)]
                    } else {
                        iso * 15.0 / 4.0 * (g[(i, i)] * g[(j, j)] + g[(i, j)] * g[(i, j)])
                    };
                }
            }
            CellMode::FixedShape => {
                let c = x[oc];
                diag[oc] = iso * c * c * 3.0 / self.g_hat.norm_squared();
            }
        }
        true
    }

    /// Gauss–Newton stiffness `K_k = Σ_c (Y / 2V_p) (∂V_c/∂x_k)²` of every variable at the
    /// cached evaluation of `x` (see the preconditioner); `None` without a cached evaluation at
    /// `x` or without contacts.
    fn gauss_newton_stiffness(&self, x: &[f64]) -> Option<GnStiffness> {
        let c = self.cache.as_ref().filter(|c| c.x.as_slice() == x)?;
        if c.eval.contacts.is_empty() {
            return None;
        }
        let n = self.n();
        let mut k = vec![0.0; self.dim()];
        let mut grain = vec![Matrix6::zeros(); n];
        let mut cell_block = Matrix6::zeros();
        let w = 0.5 * self.packing.y / self.packing.vp;
        let h = c.cell.h();
        let h_inv = c.cell.h_inv();
        // The cell variables' derivative is linear in ∂V/∂h~: its matrix, one column per entry.
        let ncell = if self.config.mode == CellMode::Variable { 6 } else { 1 };
        let mut lin = [[0.0; 9]; 6];
        for m in 0..9 {
            let mut e = Matrix3::zeros();
            e[(m / 3, m % 3)] = 1.0;
            let gg = c.cell.grad_g_from_grad_h(&e);
            match self.config.mode {
                CellMode::Variable => {
                    for (r, v) in independent_gradient(&gg).iter().enumerate() {
                        lin[r][m] = *v;
                    }
                }
                CellMode::FixedShape => lin[0][m] = gg.component_mul(&self.g_hat).sum(),
            }
        }
        let jac: Vec<Matrix3<f64>> = if self.rotations {
            let ot = self.off_theta();
            (0..n).map(|i| left_jacobian(&Vector3::new(x[ot + 3 * i], x[ot + 3 * i + 1], x[ot + 3 * i + 2])).transpose()).collect()
        } else {
            Vec::new()
        };
        let (ot, oc) = (self.off_theta(), self.off_cell());
        // Per contact, the derivative of V_c with respect to each grain's (s, θ) and the cell.
        let add = |blk: &mut Matrix6<f64>, u: &Vector6<f64>| blk.ger(w, u, u, 1.0);
        for ct in &c.eval.contacts {
            let (a, b) = (ct.i, ct.j);
            let s_area = ct.overlap.dv_dr_a;
            let mut ua = Vector6::zeros();
            let mut ub = Vector6::zeros();
            if a != b {
                let ds = h.transpose() * s_area;
                ua.fixed_rows_mut::<3>(0).copy_from(&ds);
                ub.fixed_rows_mut::<3>(0).copy_from(&(-ds));
            }
            if self.rotations {
                if a != b {
                    ua.fixed_rows_mut::<3>(3).copy_from(&(jac[a] * ct.overlap.dv_dtheta_a));
                    ub.fixed_rows_mut::<3>(3).copy_from(&(jac[b] * ct.overlap.dv_dtheta_b));
                } else {
                    ua.fixed_rows_mut::<3>(3).copy_from(&(jac[a] * (ct.overlap.dv_dtheta_a + ct.overlap.dv_dtheta_b)));
                }
            }
            add(&mut grain[a], &ua);
            if a != b {
                add(&mut grain[b], &ub);
            }
            for m in 0..3 {
                k[3 * a + m] += w * ua[m] * ua[m];
                if a != b {
                    k[3 * b + m] += w * ub[m] * ub[m];
                }
                if self.rotations {
                    k[ot + 3 * a + m] += w * ua[3 + m] * ua[3 + m];
                    if a != b {
                        k[ot + 3 * b + m] += w * ub[3 + m] * ub[3 + m];
                    }
                }
            }
            // ∂V/∂h~ = -S ⊗ Δs, Δs = h~⁻¹ d = -h~⁻¹ branch.
            let dsf = -(h_inv * ct.branch);
            let mut gh = [0.0; 9];
            for r in 0..3 {
                for q in 0..3 {
                    gh[3 * r + q] = -s_area[r] * dsf[q];
                }
            }
            let mut uc = Vector6::zeros();
            for r in 0..ncell {
                uc[r] = lin[r].iter().zip(&gh).map(|(l, g)| l * g).sum();
                k[oc + r] += w * uc[r] * uc[r];
            }
            add(&mut cell_block, &uc);
        }
        Some(GnStiffness { diag: k, grain, cell: cell_block })
    }
}

impl Objective for Enthalpy {
    fn dim(&self) -> usize {
        self.off_cell() + if self.config.mode == CellMode::Variable { 6 } else { 1 }
    }

    fn eval(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.stats.evaluations += 1;
        let n = self.n();
        let cell = match Cell::from_metric(self.metric(x)) {
            Ok(c) => c,
            Err(e) => return self.fail(e.into(), grad),
        };
        for i in 0..n {
            self.packing.s[i] = Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
            self.packing.q[i] = self.orientation(x, i);
        }
        if self.packing.s.iter().any(|s| !s.iter().all(|v| v.is_finite())) {
            return self.fail(SimError::InvalidInput("non-finite fractional coordinate".into()), grad);
        }
        self.packing.cell = cell.clone();
        let rebuilt = match &mut self.nl {
            Some(nl) => nl.update(&cell, &self.packing.s).map(|b| b as u64),
            None => NeighborList::build(&cell, &self.packing.s, self.cutoff, self.skin).map(|nl| {
                self.nl = Some(nl);
                1
            }),
        };
        match rebuilt {
            Ok(b) => self.stats.list_builds += b,
            Err(e) => {
                self.nl = None;
                return self.fail(e.into(), grad);
            }
        }
        // Reuse the buffers of the previous evaluation (contacts, forces, torques, per-chunk
        // lists, the cached x): no allocation per call once they have grown.
        let (mut ev, mut x_buf) = match self.cache.take() {
            Some(c) => (c.eval, c.x),
            None => (Evaluation::default(), Vec::new()),
        };
        if let Err(e) = ev.update_from_pairs(&self.packing, self.nl.as_ref().expect("built above").pairs()) {
            return self.fail(e.into(), grad);
        }
        let v = cell.volume();
        let g = cell.metric();
        let p = self.stress.p_ext;
        let h_val = ev.energy + p * v + 0.5 * self.sigma.component_mul(g).sum();

        let h = cell.h();
        for i in 0..n {
            let gs = -(h.transpose() * ev.forces[i]);
            grad[3 * i..3 * i + 3].copy_from_slice(gs.as_slice());
        }
        if self.rotations {
            let ot = self.off_theta();
            for i in 0..n {
                let o = ot + 3 * i;
                let theta = Vector3::new(x[o], x[o + 1], x[o + 2]);
                let gt = -(left_jacobian(&theta).transpose() * ev.torques[i]);
                grad[o..o + 3].copy_from_slice(gt.as_slice());
            }
        }
        // ∂U/∂h~ = -V σ_int h~⁻ᵀ (full σ_int), then through g^(1/2).
        let grad_h = -(ev.stress * v) * cell.h_inv().transpose();
        let gg = cell.grad_g_from_grad_h(&grad_h) + cell.metric_inverse() * (0.5 * p * v) + self.sigma * 0.5;
        let oc = self.off_cell();
        match self.config.mode {
            CellMode::Variable => grad[oc..oc + 6].copy_from_slice(&independent_gradient(&gg)),
            CellMode::FixedShape => grad[oc] = gg.component_mul(&self.g_hat).sum(),
        }
        self.last_error = None;
        x_buf.clear();
        x_buf.extend_from_slice(x);
        self.cache = Some(Cache { x: x_buf, eval: ev, enthalpy: h_val, cell });
        h_val
    }

    /// Diagonal preconditioner `P_k ≈ 1 / (∂²H/∂x_k²)`.
    ///
    /// With `gauss_newton_every = 0`, or before any contact exists, the geometric estimate of
    /// [`Enthalpy::geometric_preconditioner`]. Otherwise the diagonal of the Gauss–Newton
    /// Hessian of the contact energy, `K_k = Σ_c (Y / 2V_p) (∂V_c/∂x_k)²` (from
    /// `E_c = Y V_c² / 4V_p`, dropping the `V_c ∂²V_c` term), with
    /// - `∂V_c/∂s_a = hᵀ S_c`, `∂V_c/∂s_b = -hᵀ S_c` (`S_c = ∂V_c/∂r_a` the area vector);
    /// - `∂V_c/∂θ_a = J_l(θ_a)ᵀ ∂V_c/∂ω_a`, likewise b (both for a contact with an own image);
    /// - `∂V_c/∂g` the chain rule of `∂V_c/∂h~ = -S_c ⊗ Δs_c` through `h~ = g^(1/2)`
    ///   (`Δs_c` the image-resolved fractional separation), in the cell variables;
    ///
    /// plus a floor `f κ̄ / P_geo,k` (`f` = `gauss_newton_floor`, `P_geo` the geometric estimate,
    /// `κ̄ = mean_k K_k P_geo,k` over translations, the mean contact stiffness in the geometric
    /// metric): `P_k = 1 / (K_k + f κ̄ / P_geo,k)`. Why: contact stiffnesses of polyhedra span
    /// orders of magnitude (a vertex-face contact has `V ~ δ³`, a face-face one `V ~ δ`), which
    /// a geometric estimate cannot see. The stiffness is refreshed every `gauss_newton_every`
    /// calls (the floor and the geometric part every call). With `gauss_newton_blocks` the
    /// floored 6×6 blocks of each grain's (s, θ) and of the cell are inverted too and offered
    /// through [`Objective::apply_preconditioner`]. Measured (not the default): neither form
    /// lowered the iteration count of jams of 100 tetrahedra (seeds 1–3: geometric 4871, 8781,
    /// 4781; diagonal 7121, 3868, 7717; blocks 9368, 11849, …), which the slow compaction at
    /// the final pressure dominates.
    fn preconditioner(&mut self, x: &[f64], diag: &mut [f64]) -> bool {
        self.blocks = None;
        if !self.geometric_preconditioner(x, diag) {
            return false;
        }
        let every = self.config.gauss_newton_every;
        if every == 0 {
            return true;
        }
        if self.gn.is_none() || self.gn_age + 1 >= every {
            self.ensure_cache(x);
            self.gn = self.gauss_newton_stiffness(x);
            self.gn_age = 0;
        } else {
            self.gn_age += 1;
        }
        let Some(gn) = self.gn.as_ref() else { return true };
        let n = self.n();
        let n3 = 3 * n;
        let kbar = gn.diag[..n3].iter().zip(&diag[..n3]).map(|(k, p)| k * p).sum::<f64>() / n3 as f64;
        if !(kbar > 0.0 && kbar.is_finite()) {
            return true;
        }
        let floor = self.config.gauss_newton_floor * kbar;
        // Floors before the diagonal is overwritten: f κ̄ / P_geo,k.
        let fl: Vec<f64> = diag.iter().map(|d| floor / d).collect();
        for ((d, k), f) in diag.iter_mut().zip(&gn.diag).zip(&fl) {
            *d = 1.0 / (k + f);
        }
        if !self.config.gauss_newton_blocks {
            return true;
        }
        let (ot, oc) = (self.off_theta(), self.off_cell());
        let mut grain = Vec::with_capacity(n);
        for (i, blk) in gn.grain.iter().enumerate() {
            let mut m = *blk;
            for a in 0..3 {
                m[(a, a)] += fl[3 * i + a];
                m[(3 + a, 3 + a)] += if self.rotations { fl[ot + 3 * i + a] } else { 1.0 };
            }
            match m.cholesky() {
                Some(ch) => grain.push(ch.inverse()),
                None => return true,
            }
        }
        let ncell = self.dim() - oc;
        let mut m = gn.cell;
        for r in 0..6 {
            m[(r, r)] += if r < ncell { fl[oc + r] } else { 1.0 };
        }
        let Some(ch) = m.cholesky() else { return true };
        self.blocks = Some(Blocks { grain, cell: ch.inverse() });
        true
    }

    fn apply_preconditioner(&self, v: &mut [f64]) -> bool {
        let Some(b) = self.blocks.as_ref() else { return false };
        let (ot, oc) = (self.off_theta(), self.off_cell());
        let nb = if self.rotations { 6 } else { 3 };
        let mut u = Vector6::zeros();
        for (i, p) in b.grain.iter().enumerate() {
            u.fixed_rows_mut::<3>(0).copy_from_slice(&v[3 * i..3 * i + 3]);
            if self.rotations {
                u.fixed_rows_mut::<3>(3).copy_from_slice(&v[ot + 3 * i..ot + 3 * i + 3]);
            }
            let r = p * u;
            v[3 * i..3 * i + 3].copy_from_slice(r.fixed_rows::<3>(0).as_slice());
            if nb == 6 {
                v[ot + 3 * i..ot + 3 * i + 3].copy_from_slice(r.fixed_rows::<3>(3).as_slice());
            }
        }
        let ncell = v.len() - oc;
        let mut u = Vector6::zeros();
        u.rows_mut(0, ncell).copy_from_slice(&v[oc..]);
        let r = b.cell * u;
        v[oc..].copy_from_slice(&r.as_slice()[..ncell]);
        true
    }

    fn max_step(&mut self, x: &[f64], d: &[f64]) -> f64 {
        let g = self.metric(x);
        let cell = match Cell::from_metric(g) {
            Ok(c) => c,
            Err(_) => return 0.0,
        };
        let n = self.n();
        let h = cell.h();
        let mut alpha = f64::INFINITY;
        let mut cap = |amount: f64, limit: f64| {
            if amount > 0.0 {
                alpha = alpha.min(limit / amount);
            }
        };
        let mut disp = 0.0f64;
        for i in 0..n {
            disp = disp.max((h * Vector3::new(d[3 * i], d[3 * i + 1], d[3 * i + 2])).norm());
        }
        cap(disp, self.config.max_displacement);
        if self.rotations {
            let ot = self.off_theta();
            let mut rot = 0.0f64;
            for i in 0..n {
                let o = ot + 3 * i;
                rot = rot.max(Vector3::new(d[o], d[o + 1], d[o + 2]).norm());
            }
            cap(rot, self.config.max_rotation);
        }
        let oc = self.off_cell();
        let dg = match self.config.mode {
            CellMode::Variable => {
                let mut v = [0.0; 6];
                v.copy_from_slice(&d[oc..oc + 6]);
                matrix_from_sym6(&v)
            }
            CellMode::FixedShape => self.g_hat * d[oc],
        };
        let de = cell.h_inv() * dg * cell.h_inv() * 0.5;
        cap(de.norm(), self.config.max_strain);
        alpha
    }

    fn rebase(&mut self, x: &mut [f64], grad: &mut [f64], tangents: &mut [&mut [f64]]) -> bool {
        if !self.rotations {
            return false;
        }
        let ot = self.off_theta();
        let cached = self.cache.as_ref().is_some_and(|c| c.x.as_slice() == &x[..]);
        let mut any = false;
        for i in 0..self.n() {
            let o = ot + 3 * i;
            let theta = Vector3::new(x[o], x[o + 1], x[o + 2]);
            if theta.norm() <= self.config.rebase_angle {
                continue;
            }
            any = true;
            self.stats.grains_rebased += 1;
            let j = left_jacobian(&theta);
            self.q_ref[i] = compose(&theta, &self.q_ref[i]);
            // New gradient at θ = 0 (J_l = I): -T_i, i.e. J_l⁻ᵀ times the old one.
            let gnew = if cached {
                -self.cache.as_ref().expect("checked").eval.torques[i]
            } else {
                let gold = Vector3::new(grad[o], grad[o + 1], grad[o + 2]);
                j.transpose().try_inverse().map_or(gold, |m| m * gold)
            };
            grad[o..o + 3].copy_from_slice(gnew.as_slice());
            for t in tangents.iter_mut() {
                let tv = j * Vector3::new(t[o], t[o + 1], t[o + 2]);
                t[o..o + 3].copy_from_slice(tv.as_slice());
            }
            x[o..o + 3].iter_mut().for_each(|v| *v = 0.0);
        }
        if any {
            if let Some(c) = self.cache.as_mut().filter(|_| cached) {
                c.x.copy_from_slice(x);
            } else {
                self.cache = None;
            }
        }
        any
    }

    /// Force and torque residuals `max_i |F_i| / (p_ext d²)`, `max_i |T_i| / (p_ext d³)`;
    /// pressure `|p_int - tr(σ_eff)/3| / p_ext`; in variable mode the stress residual
    /// `max_ij |sym(σ_int) - σ_eff|_ij / p_ext` (σ_eff: [`Enthalpy::effective_stress`]).
    fn residuals(&mut self, x: &[f64], _grad: &[f64]) -> Residuals {
        self.ensure_cache(x);
        let Some(c) = self.cache.as_ref() else {
            return Residuals { force: Some(f64::NAN), ..Residuals::default() };
        };
        let p = self.stress.p_ext;
        let d = self.packing.vp.cbrt();
        let fmax = c.eval.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
        let tmax = c.eval.torques.iter().map(|t| t.norm()).fold(0.0, f64::max);
        let eff = self.effective_stress(&c.cell);
        Residuals {
            gradient: None,
            force: Some(fmax / (p * d * d)),
            torque: self.rotations.then(|| tmax / (p * d * d * d)),
            pressure: Some((c.eval.p_int - eff.trace() / 3.0).abs() / p),
            stress: (self.config.mode == CellMode::Variable).then(|| (c.eval.stress_sym - eff).amax() / p),
        }
    }

    fn observable_names(&self) -> Vec<String> {
        ["phi", "p_int/p_ext", "H", "U", "Z", "V", "delta"].iter().map(|s| s.to_string()).collect()
    }

    fn observe(&mut self, x: &[f64], out: &mut Vec<f64>) {
        self.ensure_cache(x);
        match self.cache.as_ref() {
            Some(c) => {
                let v = c.cell.volume();
                out.extend_from_slice(&[
                    self.packing.n() as f64 * self.packing.vp / v,
                    c.eval.p_int / self.stress.p_ext,
                    c.enthalpy,
                    c.eval.energy,
                    c.eval.z,
                    v,
                    c.eval.mean_depth,
                ]);
            }
            None => out.extend(std::iter::repeat(f64::NAN).take(7)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    /// A dense random packing of `kind` in a sheared cell (several contacts per grain).
    fn packing(kind: geom::ShapeKind, n: usize, l: f64, seed: u64) -> Packing {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let lat = Matrix3::new(l, 0.3 * l, 0.1 * l, 0.0, l, 0.15 * l, 0.0, 0.0, 0.9 * l);
        let cell = Cell::from_lattice_vectors(lat).unwrap();
        let s = (0..n).map(|_| Vector3::new(rng.random(), rng.random(), rng.random())).collect();
        let q = (0..n)
            .map(|_| UnitQuaternion::from_scaled_axis(Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 6.0))
            .collect();
        Packing::new(geom::Shape::new(kind).unwrap(), cell, s, q).unwrap()
    }

    /// Every contact's volume at `x`, keyed by (i, j, shift).
    fn volumes(e: &mut Enthalpy, x: &[f64]) -> HashMap<(usize, usize, [i32; 3]), f64> {
        let mut g = vec![0.0; x.len()];
        assert!(e.eval(x, &mut g).is_finite());
        e.evaluation().unwrap().contacts.iter().map(|c| ((c.i, c.j, c.shift), c.overlap.volume)).collect()
    }

    /// An 8-grain enthalpy at p_ext = 1e-3 and a start with rotation vectors away from θ = 0
    /// (so J_l matters), for the Gauss–Newton tests.
    fn rotated_start(kind: geom::ShapeKind, mode: CellMode, seed: u64) -> (Enthalpy, Vec<f64>) {
        let p = packing(kind, 8, 2.6, seed);
        let e = Enthalpy::new(p, ExternalStress::hydrostatic(1e-3), EnthalpyConfig { mode, ..EnthalpyConfig::default() }).unwrap();
        let mut x = e.initial_x();
        if e.has_rotations() {
            let ot = e.off_theta();
            for (k, v) in x[ot..e.off_cell()].iter_mut().enumerate() {
                *v = 0.2 * ((k as f64) * 0.7).sin();
            }
        }
        (e, x)
    }

    /// The Gauss–Newton stiffness K_k = Σ_c (Y/2V_p)(∂V_c/∂x_k)² against central differences of
    /// every contact's volume, for translations, rotation vectors (away from θ = 0, so J_l
    /// matters) and the cell variables of both modes.
    #[test]
    fn gauss_newton_stiffness_matches_finite_differences_of_the_contact_volumes() {
        for (kind, mode, seed) in [
            (geom::ShapeKind::Tetrahedron, CellMode::Variable, 1),
            (geom::ShapeKind::Cube, CellMode::FixedShape, 2),
            (geom::ShapeKind::Sphere, CellMode::Variable, 3),
        ] {
            let (mut e, x) = rotated_start(kind, mode, seed);
            let base = volumes(&mut e, &x);
            assert!(base.len() >= 6, "{kind:?}: {} contacts", base.len());
            let gn = e.gauss_newton_stiffness(&x).unwrap();
            // The blocks carry the same diagonal.
            for (i, b) in gn.grain.iter().enumerate() {
                for a in 0..3 {
                    assert!((b[(a, a)] - gn.diag[3 * i + a]).abs() <= 1e-12 * gn.diag[3 * i + a].abs().max(1e-300));
                }
            }
            let k = gn.diag;
            let w = 0.5 * e.packing.y / e.packing.vp;
            let h = 1e-6;
            for var in 0..x.len() {
                let mut xp = x.clone();
                xp[var] += h;
                let vp = volumes(&mut e, &xp);
                let mut xm = x.clone();
                xm[var] -= h;
                let vm = volumes(&mut e, &xm);
                // Contacts present at both ends (a contact that opens within ±h has V ~ 0).
                let fd: f64 = base.keys().filter_map(|c| Some((vp.get(c)? - vm.get(c)?) / (2.0 * h))).map(|d| w * d * d).sum();
                let scale = k.iter().cloned().fold(0.0, f64::max);
                assert!((fd - k[var]).abs() <= 1e-5 * scale + 1e-4 * fd.abs(), "{kind:?} {mode:?} variable {var}: FD {fd} vs {}", k[var]);
            }
        }
    }

    /// Every contact's ∂V_c/∂x_k by central differences (step `h`), one map per variable k;
    /// contacts that exist at only one end (opening within ±h, V ~ 0) are left out.
    fn volume_jacobian(e: &mut Enthalpy, x: &[f64], h: f64) -> Vec<HashMap<(usize, usize, [i32; 3]), f64>> {
        let base = volumes(e, x);
        (0..x.len())
            .map(|var| {
                let mut xp = x.to_vec();
                xp[var] += h;
                let vp = volumes(e, &xp);
                let mut xm = x.to_vec();
                xm[var] -= h;
                let vm = volumes(e, &xm);
                base.keys().filter_map(|c| Some((*c, (vp.get(c)? - vm.get(c)?) / (2.0 * h)))).collect()
            })
            .collect()
    }

    /// The off-diagonal entries of the Gauss–Newton blocks, not only their diagonal: each
    /// grain's 6×6 block over (s_i, θ_i) (the translation–rotation coupling included; θ rows
    /// and columns zero for spheres) and the cell block (6×6 in variable mode, 1×1 in fixed
    /// shape, zero elsewhere) equal `Σ_c (Y/2V_p) ∂V_c/∂x_k ∂V_c/∂x_l` for k, l in the block,
    /// with ∂V_c/∂x_k from central differences of every contact's volume (the documented
    /// definition, independent of the kernel's area vectors and of the Sylvester chain rule).
    /// Cauchy–Schwarz bounds each entry by `sqrt(K_kk K_ll)`, which scales the tolerance.
    #[test]
    fn gauss_newton_blocks_match_finite_differences_off_the_diagonal() {
        for (kind, mode, seed) in [
            (geom::ShapeKind::Tetrahedron, CellMode::Variable, 1),
            (geom::ShapeKind::Cube, CellMode::FixedShape, 2),
            (geom::ShapeKind::Octahedral { s: 0.5 }, CellMode::Variable, 7),
            (geom::ShapeKind::Sphere, CellMode::Variable, 3),
        ] {
            let (mut e, x) = rotated_start(kind, mode, seed);
            let jac = volume_jacobian(&mut e, &x, 1e-6);
            // The cache must hold x itself for the stiffness.
            volumes(&mut e, &x);
            let gn = e.gauss_newton_stiffness(&x).unwrap();
            let w = 0.5 * e.packing.y / e.packing.vp;
            let fd = |k: usize, l: usize| -> f64 { jac[k].iter().filter_map(|(c, dk)| Some(w * dk * jac[l].get(c)?)).sum() };
            let check = |what: &str, m: &Matrix6<f64>, idx: &[Option<usize>]| {
                for a in 0..6 {
                    for b in 0..6 {
                        match (idx[a], idx[b]) {
                            (Some(k), Some(l)) => {
                                let want = fd(k, l);
                                let bound = (gn.diag[k] * gn.diag[l]).sqrt();
                                assert!(
                                    (m[(a, b)] - want).abs() <= 1e-6 * bound + 1e-4 * want.abs() + 1e-300,
                                    "{kind:?} {mode:?} {what} ({a}, {b}): {} vs FD {want} (bound {bound})",
                                    m[(a, b)]
                                );
                            }
                            _ => assert_eq!(m[(a, b)], 0.0, "{kind:?} {what} ({a}, {b}) is not a variable"),
                        }
                    }
                }
            };
            let (ot, oc) = (e.off_theta(), e.off_cell());
            let mut coupled = 0.0f64;
            for (i, blk) in gn.grain.iter().enumerate() {
                let idx: Vec<Option<usize>> =
                    (0..6).map(|a| if a < 3 { Some(3 * i + a) } else { e.rotations.then_some(ot + 3 * i + a - 3) }).collect();
                check(&format!("grain {i}"), blk, &idx);
                coupled = coupled.max(blk.fixed_view::<3, 3>(0, 3).amax() / blk.amax());
            }
            let idx: Vec<Option<usize>> = (0..6).map(|r| (oc + r < x.len()).then_some(oc + r)).collect();
            check("cell", &gn.cell, &idx);
            // The coupling blocks are not trivially zero where grains rotate.
            if e.rotations {
                assert!(coupled > 1e-3, "{kind:?}: largest (s, θ) coupling relative to its block {coupled}");
            }
            assert!(gn.cell.amax() > 0.0);
        }
    }

    /// The block preconditioner inverts the floored Gauss–Newton blocks: for a unit vector e_k
    /// of grain i's (s_i, θ_i) or of the cell, `P e_k` is zero outside that block and the floored
    /// block times it is e_k. The floor is recomputed here from its documented definition
    /// (`P_k = 1/(K_k + f κ̄ / P_geo,k)`, κ̄ = mean over translations of `K_k P_geo,k`), which the
    /// returned diagonal is checked against too. Rotations and a variable cell (tetrahedra),
    /// spheres (no θ: their padded rows must not leak) and a fixed-shape cell (1×1 block).
    #[test]
    fn block_preconditioner_inverts_the_floored_gauss_newton_blocks() {
        for (kind, mode, seed) in [
            (geom::ShapeKind::Tetrahedron, CellMode::Variable, 4),
            (geom::ShapeKind::Sphere, CellMode::FixedShape, 6),
            (geom::ShapeKind::Cube, CellMode::Variable, 8),
        ] {
            let p = packing(kind, 8, 2.6, seed);
            let cfg = EnthalpyConfig { mode, gauss_newton_every: 1, ..EnthalpyConfig::default() };
            let mut e = Enthalpy::new(p, ExternalStress::hydrostatic(1e-3), cfg).unwrap();
            let mut x = e.initial_x();
            if e.has_rotations() {
                let ot = e.off_theta();
                for (k, v) in x[ot..e.off_cell()].iter_mut().enumerate() {
                    *v = 0.3 * ((k as f64) * 1.3).cos();
                }
            }
            let dim = x.len();
            let mut g = vec![0.0; dim];
            assert!(e.eval(&x, &mut g).is_finite());
            let mut diag = vec![0.0; dim];
            assert!(e.preconditioner(&x, &mut diag));
            let mut pgeo = vec![0.0; dim];
            assert!(e.geometric_preconditioner(&x, &mut pgeo));
            let gn = e.gauss_newton_stiffness(&x).unwrap();
            let (n, ot, oc) = (e.n(), e.off_theta(), e.off_cell());
            let kbar = (0..3 * n).map(|k| gn.diag[k] * pgeo[k]).sum::<f64>() / (3 * n) as f64;
            let fl: Vec<f64> = pgeo.iter().map(|pg| cfg.gauss_newton_floor * kbar / pg).collect();
            for k in 0..dim {
                let want = 1.0 / (gn.diag[k] + fl[k]);
                assert!((diag[k] - want).abs() <= 1e-12 * want, "{kind:?} diagonal {k}: {} vs {want}", diag[k]);
            }
            // (indices of the block's variables, the floored block over them)
            let mut blocks: Vec<(Vec<usize>, nalgebra::DMatrix<f64>)> = Vec::new();
            for i in 0..n {
                let idx: Vec<usize> = (0..3).map(|a| 3 * i + a).chain((0..if e.rotations { 3 } else { 0 }).map(|a| ot + 3 * i + a)).collect();
                let m = nalgebra::DMatrix::from_fn(idx.len(), idx.len(), |a, b| gn.grain[i][(a, b)] + if a == b { fl[idx[a]] } else { 0.0 });
                blocks.push((idx, m));
            }
            let idx: Vec<usize> = (oc..dim).collect();
            let m = nalgebra::DMatrix::from_fn(idx.len(), idx.len(), |a, b| gn.cell[(a, b)] + if a == b { fl[idx[a]] } else { 0.0 });
            blocks.push((idx, m));
            for (idx, m) in &blocks {
                for (a, &k) in idx.iter().enumerate() {
                    let mut v = vec![0.0; dim];
                    v[k] = 1.0;
                    assert!(e.apply_preconditioner(&mut v));
                    for (j, vj) in v.iter().enumerate() {
                        assert!(idx.contains(&j) || *vj == 0.0, "{kind:?}: P e_{k} leaks into variable {j} ({vj})");
                    }
                    let r = nalgebra::DVector::from_iterator(idx.len(), idx.iter().map(|&j| v[j]));
                    let res = m * &r - nalgebra::DVector::from_fn(idx.len(), |b, _| if b == a { 1.0 } else { 0.0 });
                    assert!(res.amax() <= 1e-10 * m.amax() * r.amax() * idx.len() as f64, "{kind:?} block of {k}: residual {}", res.amax());
                }
            }
        }
    }

    /// The block preconditioner is symmetric positive definite (that its diagonal blocks invert
    /// the floored Gauss–Newton blocks is pinned by
    /// `block_preconditioner_inverts_the_floored_gauss_newton_blocks`).
    #[test]
    fn block_preconditioner_is_spd() {
        let p = packing(geom::ShapeKind::Tetrahedron, 8, 2.6, 4);
        let cfg = EnthalpyConfig { gauss_newton_every: 1, ..EnthalpyConfig::default() };
        let mut e = Enthalpy::new(p, ExternalStress::hydrostatic(1e-3), cfg).unwrap();
        let x = e.initial_x();
        let mut g = vec![0.0; x.len()];
        e.eval(&x, &mut g);
        let mut diag = vec![0.0; x.len()];
        assert!(e.preconditioner(&x, &mut diag));
        assert!(diag.iter().all(|d| d.is_finite() && *d > 0.0));
        let n = x.len();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..5 {
            let u: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
            let v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
            let (mut pu, mut pv) = (u.clone(), v.clone());
            assert!(e.apply_preconditioner(&mut pu) && e.apply_preconditioner(&mut pv));
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
            assert!(dot(&u, &pu) > 0.0);
            let (a, b) = (dot(&v, &pu), dot(&u, &pv));
            assert!((a - b).abs() <= 1e-10 * (a.abs() + b.abs()), "symmetric: {a} vs {b}");
        }
    }
}
