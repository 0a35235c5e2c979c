//! Small dense kernels on 3x3 symmetric matrices, hand-written so that they are exact to
//! rounding, deterministic and free of iteration caps that give up silently.

#![allow(clippy::needless_range_loop)] // index arithmetic (p, q, r) reads better than iterators here

use nalgebra::{Matrix3, Vector3};

/// Eigen-decomposition of a symmetric 3x3 matrix: `a = q diag(values) q^T`, `q` orthogonal
/// (columns are unit eigenvectors), `values` ascending.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymEigen {
    /// Eigenvalues, ascending.
    pub values: Vector3<f64>,
    /// Orthogonal matrix whose column k is the eigenvector of `values[k]`.
    pub vectors: Matrix3<f64>,
}

/// Cyclic Jacobi sweeps. Jacobi rotations annihilate one off-diagonal entry at a time and
/// converge quadratically; they are accurate to a few ulps of ||a|| for every eigenvalue,
/// which is what the square root of a metric needs. Only the symmetric part of `a` is used
/// (the lower triangle is read). Terminates: after at most `MAX_SWEEPS` sweeps (3x3 needs
/// about 5), the off-diagonal mass is below rounding of ||a||_F; any remainder is of that size.
pub fn sym_eigen(a: &Matrix3<f64>) -> SymEigen {
    // Rounding floor for the off-diagonal norm relative to ||a||_F: below it a rotation
    // changes nothing representable.
    const OFF_REL: f64 = 1e-18;
    const MAX_SWEEPS: usize = 64;
    let mut m = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            // symmetrize from the lower triangle so the input's asymmetry cannot leak in
            let (r, c) = if i >= j { (i, j) } else { (j, i) };
            m[i][j] = a[(r, c)];
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let fro = m.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    for _ in 0..MAX_SWEEPS {
        let off = (m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2]).sqrt();
        if off <= OFF_REL * fro {
            break;
        }
        for &(p, q) in &[(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = m[p][q];
            if apq == 0.0 {
                continue;
            }
            let r = 3 - p - q;
            let theta = (m[q][q] - m[p][p]) / (2.0 * apq);
            // smaller root of t^2 + 2 theta t - 1 = 0: rotation angle <= pi/4 (stable)
            let t = theta.signum() / (theta.abs() + theta.hypot(1.0));
            let c = 1.0 / t.hypot(1.0);
            let s = t * c;
            m[p][p] -= t * apq;
            m[q][q] += t * apq;
            m[p][q] = 0.0;
            m[q][p] = 0.0;
            let arp = m[r][p];
            let arq = m[r][q];
            m[r][p] = c * arp - s * arq;
            m[p][r] = m[r][p];
            m[r][q] = s * arp + c * arq;
            m[q][r] = m[r][q];
            for row in v.iter_mut() {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&x, &y| m[x][x].total_cmp(&m[y][y]));
    let values = Vector3::new(
        m[order[0]][order[0]],
        m[order[1]][order[1]],
        m[order[2]][order[2]],
    );
    let vectors = Matrix3::from_fn(|i, k| v[i][order[k]]);
    SymEigen { values, vectors }
}

/// `q diag(d) q^T`, symmetrized exactly (the two triangles are equal bit for bit).
pub fn from_eigen(q: &Matrix3<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    let mut out = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..=i {
            let mut acc = 0.0;
            for k in 0..3 {
                acc += q[(i, k)] * d[k] * q[(j, k)];
            }
            out[(i, j)] = acc;
            out[(j, i)] = acc;
        }
    }
    out
}

/// Exactly symmetric part `(m + m^T) / 2`.
pub fn sym_part(m: &Matrix3<f64>) -> Matrix3<f64> {
    let mut out = *m;
    for i in 0..3 {
        for j in 0..i {
            let s = 0.5 * (m[(i, j)] + m[(j, i)]);
            out[(i, j)] = s;
            out[(j, i)] = s;
        }
    }
    out
}

/// Largest singular value ||m||_2 (from the eigenvalues of m^T m).
pub fn spectral_norm(m: &Matrix3<f64>) -> f64 {
    sym_eigen(&(m.transpose() * m)).values[2].max(0.0).sqrt()
}

/// Smallest singular value of m (from the eigenvalues of m^T m).
pub fn min_singular_value(m: &Matrix3<f64>) -> f64 {
    sym_eigen(&(m.transpose() * m)).values[0].max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(a: Matrix3<f64>) {
        let e = sym_eigen(&a);
        let back = from_eigen(&e.vectors, &e.values);
        let scale = a.norm();
        assert!(
            (back - a).norm() <= 1e-14 * scale,
            "reconstruction {:e}",
            (back - a).norm()
        );
        let ortho = e.vectors.transpose() * e.vectors - Matrix3::identity();
        assert!(ortho.norm() < 1e-14, "orthogonality {:e}", ortho.norm());
        assert!(e.values[0] <= e.values[1] && e.values[1] <= e.values[2]);
    }

    #[test]
    fn jacobi_reconstructs_known_and_degenerate_matrices() {
        check(Matrix3::identity());
        check(Matrix3::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0));
        check(Matrix3::new(
            1.0, 1e-12, 0.0, 1e-12, 1.0, 1e-13, 0.0, 1e-13, 1.0,
        ));
        check(Matrix3::new(1e6, 3.0, -2.0, 3.0, 1e-6, 0.5, -2.0, 0.5, 7.0));
        // known eigenvalues: [[2,1],[1,2]] has 1 and 3
        let e = sym_eigen(&Matrix3::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0));
        assert!((e.values - Vector3::new(1.0, 3.0, 5.0)).norm() < 1e-15);
    }

    #[test]
    fn norms_of_a_diagonal_matrix() {
        let m = Matrix3::from_diagonal(&Vector3::new(-3.0, 0.5, 2.0));
        assert!((spectral_norm(&m) - 3.0).abs() < 1e-15);
        assert!((min_singular_value(&m) - 0.5).abs() < 1e-15);
    }
}
