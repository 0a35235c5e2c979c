//! Periodic-image geometry of a triclinic cell, as the analysis needs it.
//!
//! Convention (docs/design.md §3.2): the columns of `h` are the lattice vectors, Cartesian positions are
//! `r = h s` with `s` fractional, and the pair (i, j, n) means grain i at `s_i` and the image of
//! grain j at `s_j + n` (n an integer lattice shift), separated by `h (s_j + n - s_i)`.
//!
//! The pair search here is an all-pairs loop with exact image enumeration: for a pair with
//! wrapped fractional difference `d`, every image `n` with `|h (d + n)| < r_c` satisfies
//! `|d_k + n_k| <= r_c / w_k`, with `w_k = V / |a_l x a_m|` the cell's width perpendicular to the
//! other two lattice vectors (the k-th row of h^-1 has length 1/w_k). So the loops are exact for
//! any cell shape, however thin or sheared. Cost O(N^2); at N = 1600 this is a few ms.

use nalgebra::{Matrix3, Vector3};

use crate::error::{AnalysisError, Result};

/// A cell matrix with the quantities the analysis derives from it.
#[derive(Clone, Debug)]
pub struct CellGeom {
    /// Cell matrix, columns the lattice vectors (length unit V_p^(1/3)).
    pub h: Matrix3<f64>,
    /// Its inverse.
    pub h_inv: Matrix3<f64>,
    /// Volume V = det h (V_p^(1/3) cubed, i.e. in units of V_p).
    pub volume: f64,
    /// Perpendicular widths w_k = V / |a_l x a_m| (length unit).
    pub widths: [f64; 3],
}

impl CellGeom {
    /// Checks that `h` is finite with det h > 0.
    pub fn new(h: Matrix3<f64>) -> Result<Self> {
        crate::error::check_finite("cell matrix entry", h.as_slice())?;
        let volume = h.determinant();
        if volume.is_nan() || volume <= 0.0 {
            return Err(AnalysisError::BadCell(volume));
        }
        let h_inv = h.try_inverse().ok_or(AnalysisError::BadCell(volume))?;
        let mut widths = [0.0; 3];
        for (k, w) in widths.iter_mut().enumerate() {
            *w = 1.0 / h_inv.row(k).norm();
        }
        Ok(CellGeom { h, h_inv, volume, widths })
    }
}

/// Visit every unordered pair of distinct points of the periodic system closer than `cutoff`
/// (length unit), once: pairs i < j with every image shift n, and a grain with its own images
/// (i = j, n != 0, one of each ±n). The callback gets (i, j, n, |separation|^2).
pub fn for_each_pair_within<F: FnMut(usize, usize, [i32; 3], f64)>(
    cell: &CellGeom,
    s: &[Vector3<f64>],
    cutoff: f64,
    mut f: F,
) {
    let rc2 = cutoff * cutoff;
    let reach = [cutoff / cell.widths[0], cutoff / cell.widths[1], cutoff / cell.widths[2]];
    let h = &cell.h;
    // Own images: n ranges over a half-space so that n and -n are visited once.
    let nmax = [reach[0].floor() as i32, reach[1].floor() as i32, reach[2].floor() as i32];
    for n0 in 0..=nmax[0] {
        for n1 in -nmax[1]..=nmax[1] {
            for n2 in -nmax[2]..=nmax[2] {
                let positive = n0 > 0 || (n0 == 0 && (n1 > 0 || (n1 == 0 && n2 > 0)));
                if !positive {
                    continue;
                }
                let r = h * Vector3::new(n0 as f64, n1 as f64, n2 as f64);
                let r2 = r.norm_squared();
                if r2 < rc2 {
                    for i in 0..s.len() {
                        f(i, i, [n0, n1, n2], r2);
                    }
                }
            }
        }
    }
    // When the cutoff is below half of every width, only the wrapped image (n = the wrap) can
    // be within reach, so one distance per pair suffices (the common case).
    let single = reach.iter().all(|&r| r < 0.5);
    for i in 0..s.len() {
        let si = s[i];
        for (j, sj) in s.iter().enumerate().skip(i + 1) {
            let raw = sj - si;
            // Wrap into [-1/2, 1/2] and remember the wrap so the reported shift is the true image.
            let w = raw.map(|x| x.round());
            let d = raw - w;
            if single {
                if d[0].abs() > reach[0] || d[1].abs() > reach[1] || d[2].abs() > reach[2] {
                    continue;
                }
                let r2 = (h * d).norm_squared();
                if r2 < rc2 {
                    f(i, j, [-(w[0] as i32), -(w[1] as i32), -(w[2] as i32)], r2);
                }
                continue;
            }
            let lo = [
                (-reach[0] - d[0]).ceil() as i32,
                (-reach[1] - d[1]).ceil() as i32,
                (-reach[2] - d[2]).ceil() as i32,
            ];
            let hi = [
                (reach[0] - d[0]).floor() as i32,
                (reach[1] - d[1]).floor() as i32,
                (reach[2] - d[2]).floor() as i32,
            ];
            for n0 in lo[0]..=hi[0] {
                for n1 in lo[1]..=hi[1] {
                    for n2 in lo[2]..=hi[2] {
                        let df = d + Vector3::new(n0 as f64, n1 as f64, n2 as f64);
                        let r2 = (h * df).norm_squared();
                        if r2 < rc2 {
                            let shift = [n0 - w[0] as i32, n1 - w[1] as i32, n2 - w[2] as i32];
                            f(i, j, shift, r2);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over a generous image range, to compare against the exact enumeration.
    fn brute(cell: &CellGeom, s: &[Vector3<f64>], rc: f64) -> Vec<(usize, usize, [i32; 3])> {
        let mut out = Vec::new();
        let m = 6;
        for i in 0..s.len() {
            for j in i..s.len() {
                for a in -m..=m {
                    for b in -m..=m {
                        for c in -m..=m {
                            let n = [a, b, c];
                            if i == j {
                                let pos = a > 0 || (a == 0 && (b > 0 || (b == 0 && c > 0)));
                                if !pos {
                                    continue;
                                }
                            }
                            let df = s[j] + Vector3::new(a as f64, b as f64, c as f64) - s[i];
                            if (cell.h * df).norm() < rc {
                                out.push((i, j, n));
                            }
                        }
                    }
                }
            }
        }
        out.sort();
        out
    }

    #[test]
    fn enumeration_matches_brute_force_in_a_thin_sheared_cell() {
        // A strongly sheared, thin cell: minimum image alone would miss pairs.
        let h = Matrix3::new(2.0, 1.7, 0.4, 0.0, 1.1, -0.9, 0.0, 0.0, 1.3);
        let cell = CellGeom::new(h).unwrap();
        let s: Vec<Vector3<f64>> = (0..7)
            .map(|k| {
                let t = k as f64;
                Vector3::new(
                    (0.37 * t).fract(),
                    (0.71 * t + 0.1).fract(),
                    (0.13 * t + 0.55).fract(),
                )
            })
            .collect();
        let rc = 2.6;
        let mut got = Vec::new();
        for_each_pair_within(&cell, &s, rc, |i, j, n, r2| {
            let df = s[j] + Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64) - s[i];
            assert!(((h * df).norm_squared() - r2).abs() < 1e-12);
            got.push((i, j, n));
        });
        got.sort();
        assert_eq!(got, brute(&cell, &s, rc));
        assert!(got.iter().any(|p| p.0 == p.1), "thin cell: own images within reach");
    }

    #[test]
    fn enumeration_matches_brute_force_in_a_wide_cell() {
        // cutoff below half of every width: the one-image path
        let h = Matrix3::new(5.0, 0.7, -0.3, 0.0, 4.6, 0.5, 0.0, 0.0, 5.2);
        let cell = CellGeom::new(h).unwrap();
        let s: Vec<Vector3<f64>> = (0..40)
            .map(|k| {
                let t = k as f64;
                Vector3::new(
                    (0.37 * t).fract() - 0.5,
                    (0.71 * t + 0.1).fract() * 3.0,
                    (0.13 * t + 0.55).fract(),
                )
            })
            .collect();
        let rc = 2.1;
        let mut got = Vec::new();
        for_each_pair_within(&cell, &s, rc, |i, j, n, _| got.push((i, j, n)));
        got.sort();
        assert_eq!(got, brute(&cell, &s, rc));
        assert!(got.len() > 20);
    }

    #[test]
    fn singular_cell_is_an_error() {
        let h = Matrix3::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(CellGeom::new(h), Err(AnalysisError::BadCell(_))));
    }
}
