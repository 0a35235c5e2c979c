//! The periodic triclinic cell described by its metric tensor.
//!
//! Frames and units (docs/design.md §3.1, §3.2): lengths in V_p^(1/3), so g is in V_p^(2/3) and volumes in
//! V_p. Columns of a cell matrix are lattice vectors; a grain's Cartesian position is
//! r = h~ s with s its fractional (lattice) coordinates. The cell matrix is always the
//! symmetric square root h~ = g^(1/2) of the metric g = h^T h: g fixes the cell's shape and
//! size, h~ is the one orientation of that shape whose matrix is symmetric.

use nalgebra::{Matrix3, Vector3};

use crate::error::CellError;
use crate::linalg::{from_eigen, sym_eigen, sym_part, SymEigen};

/// Acceptance tolerances for a metric tensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellTolerances {
    /// Largest accepted max_ij |g_ij - g_ji| / max_ij |g_ij| (relative, dimensionless). The
    /// metric is symmetrized after the check. Default 1e-10: a few thousand ulps, enough for a g
    /// assembled by an optimizer or parsed from 17-digit text, far below any real asymmetry.
    pub symmetry_rel: f64,
    /// Smallest accepted ratio lambda_min / lambda_max of g's eigenvalues (dimensionless).
    /// Default 1e-14: h~ then has condition number <= 1e7, so fractional coordinates keep at
    /// least ~9 significant digits.
    pub min_eigenvalue_ratio: f64,
}

impl Default for CellTolerances {
    fn default() -> Self {
        CellTolerances {
            symmetry_rel: 1e-10,
            min_eigenvalue_ratio: 1e-14,
        }
    }
}

/// A periodic cell: metric g (symmetric positive definite), its symmetric square root h~,
/// h~^-1, the volume V = sqrt(det g) and g's eigen-decomposition, all computed once.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    g: Matrix3<f64>,
    h: Matrix3<f64>,
    h_inv: Matrix3<f64>,
    g_inv: Matrix3<f64>,
    volume: f64,
    eigen: SymEigen,
    /// sqrt of g's eigenvalues = eigenvalues of h~ (lengths, V_p^(1/3)), ascending.
    sqrt_l: Vector3<f64>,
}

/// (row, column) of the six independent entries of a symmetric 3x3 matrix, in the order
/// used by [`sym6_from_matrix`], [`matrix_from_sym6`] and [`independent_gradient`]:
/// (00, 11, 22, 12, 02, 01) — Voigt order.
pub const SYM6_INDEX: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)];

/// The six independent entries (Voigt order, [`SYM6_INDEX`]) of a symmetric matrix; the
/// upper triangle is read.
pub fn sym6_from_matrix(m: &Matrix3<f64>) -> [f64; 6] {
    SYM6_INDEX.map(|(i, j)| m[(i, j)])
}

/// The symmetric matrix whose independent entries (Voigt order, [`SYM6_INDEX`]) are `v`.
pub fn matrix_from_sym6(v: &[f64; 6]) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for (k, &(i, j)) in SYM6_INDEX.iter().enumerate() {
        m[(i, j)] = v[k];
        m[(j, i)] = v[k];
    }
    m
}

/// Gradient with respect to the six independent entries of g (Voigt order, [`SYM6_INDEX`])
/// from the symmetric gradient G = dF/dg (as returned by [`Cell::grad_g_from_grad_h`], where
/// g_ij and g_ji are treated as independent-but-equal): dF/dg_ii = G_ii and, because moving
/// the independent entry g_ij (i != j) moves g_ji with it, dF/dg_ij = G_ij + G_ji.
pub fn independent_gradient(grad_g: &Matrix3<f64>) -> [f64; 6] {
    SYM6_INDEX.map(|(i, j)| {
        if i == j {
            grad_g[(i, i)]
        } else {
            grad_g[(i, j)] + grad_g[(j, i)]
        }
    })
}

fn check_finite(m: &Matrix3<f64>, what: &'static str) -> Result<(), CellError> {
    for row in 0..3 {
        for col in 0..3 {
            let value = m[(row, col)];
            if !value.is_finite() {
                return Err(CellError::NonFiniteMatrix {
                    what,
                    row,
                    col,
                    value,
                });
            }
        }
    }
    Ok(())
}

impl Cell {
    /// Cell of metric `g` (V_p^(2/3)): checked finite, symmetric and positive definite
    /// under [`CellTolerances::default`], then symmetrized.
    pub fn from_metric(g: Matrix3<f64>) -> Result<Cell, CellError> {
        Self::from_metric_with(g, &CellTolerances::default())
    }

    /// [`Cell::from_metric`] with explicit tolerances.
    pub fn from_metric_with(g: Matrix3<f64>, tol: &CellTolerances) -> Result<Cell, CellError> {
        check_finite(&g, "metric")?;
        let scale = g.amax();
        let asym = (g - g.transpose()).amax();
        if asym > tol.symmetry_rel * scale {
            return Err(CellError::NotSymmetric {
                asymmetry: if scale > 0.0 {
                    asym / scale
                } else {
                    f64::INFINITY
                },
                tolerance: tol.symmetry_rel,
            });
        }
        let g = sym_part(&g);
        let eigen = sym_eigen(&g);
        let (lmin, lmax) = (eigen.values[0], eigen.values[2]);
        if !(lmin > 0.0) {
            return Err(CellError::NotPositiveDefinite {
                min_eigenvalue: lmin,
                max_eigenvalue: lmax,
            });
        }
        let ratio = lmin / lmax;
        if ratio < tol.min_eigenvalue_ratio {
            return Err(CellError::IllConditioned {
                ratio,
                tolerance: tol.min_eigenvalue_ratio,
            });
        }
        let sqrt_l = eigen.values.map(f64::sqrt);
        let h = from_eigen(&eigen.vectors, &sqrt_l);
        let h_inv = from_eigen(&eigen.vectors, &sqrt_l.map(|x| 1.0 / x));
        let g_inv = from_eigen(&eigen.vectors, &eigen.values.map(|x| 1.0 / x));
        let volume = sqrt_l[0] * sqrt_l[1] * sqrt_l[2];
        Ok(Cell {
            g,
            h,
            h_inv,
            g_inv,
            volume,
            eigen,
            sqrt_l,
        })
    }

    /// Cubic cell of edge `l` (V_p^(1/3)): g = l^2 I, h~ = l I.
    ///
    /// # Panics
    /// If `l` is not finite and positive (use [`Cell::try_cubic`] for unchecked input).
    pub fn cubic(l: f64) -> Cell {
        Self::try_cubic(l).expect("Cell::cubic: edge must be finite and > 0")
    }

    /// Cubic cell of edge `l` (V_p^(1/3)), or an error if `l` is not finite and positive.
    pub fn try_cubic(l: f64) -> Result<Cell, CellError> {
        if !(l.is_finite() && l > 0.0) {
            return Err(CellError::InvalidLength {
                what: "cubic cell edge",
                value: l,
                requirement: "> 0",
            });
        }
        Self::from_metric(Matrix3::from_diagonal_element(l * l))
    }

    /// Cell spanned by the columns of `h` (lattice vectors, Cartesian, V_p^(1/3)), which must
    /// be right-handed (det h > 0). The metric is g = h^T h, and the cell matrix becomes its
    /// symmetric square root h~ = g^(1/2): the same lattice (same lengths, angles, volume),
    /// rigidly rotated. By polar decomposition h~ = R h with R = h~ h^-1 a proper rotation;
    /// Cartesian data given in h's frame map to h~'s frame by r~ = R r (fractional
    /// coordinates are unchanged). [`Cell::from_lattice_vectors_with_rotation`] returns R.
    pub fn from_lattice_vectors(h: Matrix3<f64>) -> Result<Cell, CellError> {
        Self::from_lattice_vectors_with_rotation(h).map(|(c, _)| c)
    }

    /// [`Cell::from_lattice_vectors`], also returning the rotation R with h~ = R h (maps
    /// Cartesian vectors and orientations from the frame of `h` to the frame of h~).
    pub fn from_lattice_vectors_with_rotation(
        h: Matrix3<f64>,
    ) -> Result<(Cell, Matrix3<f64>), CellError> {
        check_finite(&h, "lattice vectors")?;
        let det = h.determinant();
        if !(det > 0.0) {
            return Err(CellError::NotRightHanded { det });
        }
        let cell = Self::from_metric(h.transpose() * h)?;
        let h_inv = h.try_inverse().ok_or(CellError::NotRightHanded { det })?;
        let r = cell.h * h_inv;
        Ok((cell, r))
    }

    /// Metric tensor g = h^T h (symmetric, V_p^(2/3)).
    pub fn metric(&self) -> &Matrix3<f64> {
        &self.g
    }

    /// g^-1 (symmetric, V_p^(-2/3)).
    pub fn metric_inverse(&self) -> &Matrix3<f64> {
        &self.g_inv
    }

    /// Eigenvalues of g, ascending (V_p^(2/3)); their square roots are the principal
    /// stretches of h~.
    pub fn metric_eigenvalues(&self) -> &Vector3<f64> {
        &self.eigen.values
    }

    /// Symmetric cell matrix h~ = g^(1/2) (V_p^(1/3)); columns are the lattice vectors,
    /// r = h~ s.
    pub fn h(&self) -> &Matrix3<f64> {
        &self.h
    }

    /// h~^-1 (symmetric, V_p^(-1/3)): s = h~^-1 r.
    pub fn h_inv(&self) -> &Matrix3<f64> {
        &self.h_inv
    }

    /// Cell volume V = sqrt(det g) = det h~ (V_p).
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Gradient of the volume with respect to g, symmetric convention (see
    /// [`Cell::grad_g_from_grad_h`]): dV/dg = (V/2) g^-1 (V_p^(1/3)).
    pub fn dvolume_dg(&self) -> Matrix3<f64> {
        self.g_inv * (0.5 * self.volume)
    }

    /// Cartesian position r = h~ s (V_p^(1/3)) of fractional coordinates s.
    pub fn to_cartesian(&self, s: &Vector3<f64>) -> Vector3<f64> {
        self.h * s
    }

    /// Fractional coordinates s = h~^-1 r of a Cartesian position r (V_p^(1/3)).
    pub fn to_fractional(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.h_inv * r
    }

    /// Perpendicular widths w_k (V_p^(1/3)): the distance between the two faces of the cell
    /// spanned by the other two lattice vectors, w_k = V / |a_i x a_j| = 1 / |row k of h~^-1|.
    /// Why it matters: a Cartesian separation r has fractional component |(h~^-1 r)_k| <=
    /// |r| / w_k, so a cutoff c reaches at most c / w_k cells along lattice direction k,
    /// however sheared the cell.
    pub fn perpendicular_widths(&self) -> Vector3<f64> {
        Vector3::from_fn(|k, _| 1.0 / self.h_inv.row(k).norm())
    }

    /// Deformation gradient F = h~ h_ref^-1 from a reference cell to this one (dimensionless):
    /// the Cartesian image of a fixed fractional vector maps as r = F r_ref.
    pub fn deformation_from(&self, reference: &Cell) -> Matrix3<f64> {
        self.h * reference.h_inv
    }

    /// Green-Lagrange strain relative to a reference cell matrix h0 (columns = lattice
    /// vectors of the reference, V_p^(1/3)): eps = 0.5 (h0^-T g h0^-1 - I), dimensionless,
    /// symmetric, expressed in h0's Cartesian frame; it depends on g only, so the rotation of
    /// h~ relative to h0 does not enter. Returns a matrix of NaN if h0 is singular.
    pub fn strain(&self, h0: &Matrix3<f64>) -> Matrix3<f64> {
        match h0.try_inverse() {
            Some(h0_inv) => {
                sym_part(&((h0_inv.transpose() * self.g * h0_inv - Matrix3::identity()) * 0.5))
            }
            None => Matrix3::from_element(f64::NAN),
        }
    }

    /// Volumetric strain eps_V = det(h~)/det(h0) - 1 = V/V_0 - 1 (dimensionless; negative
    /// under compression).
    pub fn volumetric_strain(&self, h0: &Matrix3<f64>) -> f64 {
        self.volume / h0.determinant() - 1.0
    }

    /// Contravariant (lattice-frame) stress from a Cartesian stress sigma (Y, compression
    /// positive): [sigma^kl] = det(h~) h~^-1 sigma h~^-T (units Y V_p^(1/3)). It is the
    /// lattice-frame tensor whose pairing with g gives work: for sigma symmetric,
    /// tr(sigma^kl dg)/2 = V tr(sigma d eps) with d eps the strain increment of the current cell.
    pub fn cartesian_to_contravariant(&self, sigma: &Matrix3<f64>) -> Matrix3<f64> {
        self.h_inv * sigma * self.h_inv.transpose() * self.volume
    }

    /// Inverse of [`Cell::cartesian_to_contravariant`]: sigma = h~ S h~^T / det(h~).
    pub fn contravariant_to_cartesian(&self, s: &Matrix3<f64>) -> Matrix3<f64> {
        self.h * s * self.h.transpose() / self.volume
    }

    /// Directional derivative of h~ = g^(1/2) along a symmetric metric increment dg: the
    /// unique symmetric solution X of the Sylvester equation h~ X + X h~ = dg. In the
    /// eigenbasis of g (g = Q diag(l) Q^T), X' = Q^T X Q has X'_ab = dg'_ab / (sqrt(l_a) +
    /// sqrt(l_b)). Well defined also for repeated eigenvalues. `dg` must be symmetric (the
    /// tangent space of metrics); for a non-symmetric input X still solves the Sylvester equation.
    pub fn dh_dg(&self, dg: &Matrix3<f64>) -> Matrix3<f64> {
        let q = &self.eigen.vectors;
        let mut d = q.transpose() * dg * q;
        for a in 0..3 {
            for b in 0..3 {
                d[(a, b)] /= self.sqrt_l[a] + self.sqrt_l[b];
            }
        }
        q * d * q.transpose()
    }

    /// Chain rule through h~ = g^(1/2): given G_h = dF/dh~ (any 3x3, entry (i,j) = dF/dh~_ij),
    /// returns the symmetric G_g with dF = sum_ij G_g,ij dg_ij for every symmetric dg — the
    /// gradient that treats g_ij and g_ji as independent-but-equal entries; it is the adjoint
    /// of [`Cell::dh_dg`]: <G_h, dh_dg(dg)> = <G_g, dg>. Formula: in g's eigenbasis,
    /// G_g' = sym(Q^T G_h Q)_ab / (sqrt(l_a) + sqrt(l_b)).
    ///
    /// For an optimizer over the six independent entries of g, the gradient is
    /// dF/dg_ii = G_g,ii and dF/dg_ij = G_g,ij + G_g,ji = 2 G_g,ij for i != j
    /// ([`independent_gradient`] does this).
    pub fn grad_g_from_grad_h(&self, grad_h: &Matrix3<f64>) -> Matrix3<f64> {
        sym_part(&self.dh_dg(&sym_part(grad_h)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
        Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0))
    }

    /// Random SPD metric with condition number up to ~1e3, plus near-degenerate cases.
    fn random_metric(rng: &mut ChaCha8Rng, k: usize) -> Matrix3<f64> {
        match k % 4 {
            0 => {
                // near-isotropic: eigenvalues nearly equal (degenerate limit of the Sylvester formula)
                let a = random_matrix(rng) * 1e-7;
                Matrix3::from_diagonal_element(2.0) + a.transpose() * a
            }
            _ => {
                let a = random_matrix(rng);
                let s = rng.random_range(0.1..10.0);
                (a.transpose() * a + Matrix3::from_diagonal_element(0.05)) * s
            }
        }
    }

    #[test]
    fn cartesian_fractional_round_trip() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for k in 0..100 {
            let cell = Cell::from_metric(random_metric(&mut rng, k)).unwrap();
            let s = Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            );
            let back = cell.to_fractional(&cell.to_cartesian(&s));
            assert!(
                (back - s).norm() < 1e-12 * (1.0 + s.norm()),
                "{:e}",
                (back - s).norm()
            );
        }
    }

    #[test]
    fn square_root_is_symmetric_and_squares_to_g() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for k in 0..200 {
            let g = random_metric(&mut rng, k);
            let cell = Cell::from_metric(g).unwrap();
            let h = cell.h();
            assert_eq!(*h, h.transpose(), "h~ must be exactly symmetric");
            // rounding of a 3x3 product: a few ulps of ||g||
            assert!(
                (h * h - g).norm() < 1e-14 * g.norm(),
                "{:e}",
                (h * h - g).norm() / g.norm()
            );
            assert!((h * cell.h_inv() - Matrix3::identity()).norm() < 1e-12);
            assert!((cell.volume() - g.determinant().sqrt()).abs() < 1e-12 * cell.volume());
            // h~ positive definite: its eigenvalues are sqrt(l) > 0
            assert!(crate::linalg::sym_eigen(h).values[0] > 0.0);
        }
    }

    #[test]
    fn lattice_vectors_rotated_to_symmetric_form() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let mut h = random_matrix(&mut rng) + Matrix3::from_diagonal_element(2.0);
            if h.determinant() < 0.0 {
                h.swap_columns(0, 1);
            }
            let (cell, r) = Cell::from_lattice_vectors_with_rotation(h).unwrap();
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((r * h - cell.h()).norm() < 1e-12 * h.norm());
            assert!((cell.volume() - h.determinant()).abs() < 1e-12 * cell.volume());
        }
        let left = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(matches!(
            Cell::from_lattice_vectors(left),
            Err(CellError::NotRightHanded { .. })
        ));
    }

    #[test]
    fn invalid_metrics_are_typed_errors() {
        let mut g = Matrix3::identity();
        g[(0, 1)] = 0.1;
        assert!(matches!(
            Cell::from_metric(g),
            Err(CellError::NotSymmetric { .. })
        ));
        let g = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!(matches!(
            Cell::from_metric(g),
            Err(CellError::NotPositiveDefinite { .. })
        ));
        let g = Matrix3::from_diagonal(&Vector3::new(1.0, 1e-20, 1.0));
        assert!(matches!(
            Cell::from_metric(g),
            Err(CellError::IllConditioned { .. })
        ));
        let mut g = Matrix3::identity();
        g[(2, 2)] = f64::NAN;
        assert!(matches!(
            Cell::from_metric(g),
            Err(CellError::NonFiniteMatrix { row: 2, col: 2, .. })
        ));
        assert!(matches!(
            Cell::from_metric(Matrix3::zeros()),
            Err(CellError::NotPositiveDefinite { .. })
        ));
        assert!(Cell::try_cubic(-1.0).is_err());
        assert!(Cell::try_cubic(f64::INFINITY).is_err());
    }

    #[test]
    fn perpendicular_widths_of_a_known_sheared_cell() {
        // a = (1,0,0), b = (t,1,0), c = (0,0,2): the widths along a and b are the in-plane
        // heights: w_a = area / |b| = 1 / sqrt(1 + t^2), w_b = 1, w_c = 2.
        let t = 1.5;
        let h = Matrix3::new(1.0, t, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0);
        let w = Cell::from_lattice_vectors(h)
            .unwrap()
            .perpendicular_widths();
        assert!((w - Vector3::new(1.0 / (1.0f64 + t * t).sqrt(), 1.0, 2.0)).norm() < 1e-14);
    }

    /// Central difference of the matrix function h~(g) along symmetric dg.
    fn fd_h(g: &Matrix3<f64>, dg: &Matrix3<f64>, eps: f64) -> Matrix3<f64> {
        let hp = *Cell::from_metric(g + dg * eps).unwrap().h();
        let hm = *Cell::from_metric(g - dg * eps).unwrap().h();
        (hp - hm) / (2.0 * eps)
    }

    #[test]
    fn dh_dg_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for k in 0..100 {
            let g = random_metric(&mut rng, k);
            let cell = Cell::from_metric(g).unwrap();
            let dg = sym_part(&random_matrix(&mut rng));
            // step relative to the smallest eigenvalue keeps g + eps dg well inside SPD;
            // FD truncation ~ eps^2 |h'''| ~ eps^2 / l_min^(5/2)
            let lmin = cell.metric_eigenvalues()[0];
            let eps = 1e-4 * lmin;
            let fd = fd_h(&g, &dg, eps);
            let an = cell.dh_dg(&dg);
            let err = (fd - an).norm() / an.norm().max(1e-300);
            assert!(err < 1e-7, "case {k}: relative error {err:e}");
            assert!(an.iter().all(|x| x.is_finite()));
            assert!((an - an.transpose()).norm() < 1e-14 * an.norm());
        }
    }

    #[test]
    fn grad_g_from_grad_h_matches_central_differences_and_is_adjoint() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for k in 0..100 {
            let g = random_metric(&mut rng, k);
            let cell = Cell::from_metric(g).unwrap();
            // F(g) = <A, h~(g)>, A arbitrary (not symmetric): dF/dh~ = A
            let a = random_matrix(&mut rng);
            let grad = cell.grad_g_from_grad_h(&a);
            assert_eq!(grad, grad.transpose());
            let f = |gg: &Matrix3<f64>| a.dot(Cell::from_metric(*gg).unwrap().h());
            let eps = 1e-4 * cell.metric_eigenvalues()[0];
            let ind = independent_gradient(&grad);
            for (idx, &(i, j)) in SYM6_INDEX.iter().enumerate() {
                // move the independent entry g_ij (and g_ji with it)
                let mut e = Matrix3::zeros();
                e[(i, j)] = 1.0;
                e[(j, i)] = 1.0;
                let fd = (f(&(g + e * eps)) - f(&(g - e * eps))) / (2.0 * eps);
                let tol = 1e-7 * (1.0 + grad.norm());
                assert!(
                    (fd - ind[idx]).abs() < tol,
                    "case {k} entry {i}{j}: fd {fd} vs {}",
                    ind[idx]
                );
            }
            // adjointness on symmetric directions, exact to rounding
            let dg = sym_part(&random_matrix(&mut rng));
            let lhs = a.dot(&cell.dh_dg(&dg));
            let rhs = grad.dot(&dg);
            assert!(
                (lhs - rhs).abs() < 1e-13 * (1.0 + lhs.abs()),
                "{lhs} vs {rhs}"
            );
        }
    }

    #[test]
    fn volume_gradient_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for k in 0..20 {
            let g = random_metric(&mut rng, k);
            let cell = Cell::from_metric(g).unwrap();
            let ind = independent_gradient(&cell.dvolume_dg());
            let eps = 1e-4 * cell.metric_eigenvalues()[0];
            for (idx, &(i, j)) in SYM6_INDEX.iter().enumerate() {
                let mut e = Matrix3::zeros();
                e[(i, j)] = 1.0;
                e[(j, i)] = 1.0;
                let v = |gg: Matrix3<f64>| Cell::from_metric(gg).unwrap().volume();
                let fd = (v(g + e * eps) - v(g - e * eps)) / (2.0 * eps);
                assert!(
                    (fd - ind[idx]).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{fd} vs {}",
                    ind[idx]
                );
            }
        }
    }

    #[test]
    fn strain_zero_at_reference_and_simple_shear_known() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let cell = Cell::from_metric(random_metric(&mut rng, 1)).unwrap();
        assert!(cell.strain(cell.h()).norm() < 1e-14);
        assert!(cell.volumetric_strain(cell.h()).abs() < 1e-14);
        // simple shear of a unit cube: x += gamma y. F = [[1,g,0],[0,1,0],[0,0,1]],
        // Green-Lagrange eps = (F^T F - I)/2 = [[0, g/2, 0], [g/2, g^2/2, 0], [0,0,0]], eps_V = 0.
        let gamma = 0.3;
        let f = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let sheared = Cell::from_lattice_vectors(f).unwrap();
        let eps = sheared.strain(&Matrix3::identity());
        let expect = Matrix3::new(
            0.0,
            gamma / 2.0,
            0.0,
            gamma / 2.0,
            gamma * gamma / 2.0,
            0.0,
            0.0,
            0.0,
            0.0,
        );
        assert!((eps - expect).norm() < 1e-15, "{eps}");
        assert!(sheared.volumetric_strain(&Matrix3::identity()).abs() < 1e-15);
        // isotropic compression by 1/2 of a cube of edge 2: eps = (1/4 - 1)/2 I, eps_V = -7/8
        let eps = Cell::cubic(1.0).strain(&Matrix3::from_diagonal_element(2.0));
        assert!((eps - Matrix3::from_diagonal_element(-0.375)).norm() < 1e-15);
        assert!(
            (Cell::cubic(1.0).volumetric_strain(&Matrix3::from_diagonal_element(2.0)) + 0.875)
                .abs()
                < 1e-15
        );
        assert!(Cell::cubic(1.0).strain(&Matrix3::zeros())[(0, 0)].is_nan());
    }

    #[test]
    fn stress_transforms_round_trip_and_cubic_case() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for k in 0..50 {
            let cell = Cell::from_metric(random_metric(&mut rng, k)).unwrap();
            let sigma = random_matrix(&mut rng);
            let back = cell.contravariant_to_cartesian(&cell.cartesian_to_contravariant(&sigma));
            assert!((back - sigma).norm() < 1e-12 * sigma.norm());
        }
        // cubic cell of edge L: det(h) h^-1 sigma h^-T = L^3 / L^2 sigma = L sigma
        let sigma = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 5.0, 3.0, 5.0, 6.0);
        let s = Cell::cubic(3.0).cartesian_to_contravariant(&sigma);
        assert!((s - sigma * 3.0).norm() < 1e-13);
    }

    #[test]
    fn contravariant_stress_pairs_with_metric_as_work() {
        // For a symmetric Cartesian sigma and a small metric change dg of the current cell,
        // tr(S dg)/2 = V tr(sigma d eps) with d eps = 0.5 h~^-T dg h~^-1 (strain of the current cell).
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for k in 0..20 {
            let cell = Cell::from_metric(random_metric(&mut rng, k)).unwrap();
            let sigma = sym_part(&random_matrix(&mut rng));
            let dg = sym_part(&random_matrix(&mut rng));
            let s = cell.cartesian_to_contravariant(&sigma);
            let deps = cell.h_inv().transpose() * dg * cell.h_inv() * 0.5;
            let lhs = 0.5 * s.dot(&dg);
            let rhs = cell.volume() * sigma.dot(&deps);
            assert!((lhs - rhs).abs() < 1e-12 * (1.0 + lhs.abs()));
        }
    }

    #[test]
    fn sym6_round_trip() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let m = matrix_from_sym6(&v);
        assert_eq!(m, m.transpose());
        assert_eq!(sym6_from_matrix(&m), v);
        assert_eq!(m[(1, 2)], 4.0);
        assert_eq!(m[(0, 1)], 6.0);
        assert_eq!(independent_gradient(&m), [1.0, 2.0, 3.0, 8.0, 10.0, 12.0]);
    }
}
