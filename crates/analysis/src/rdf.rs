//! Radial distribution function g(r) of grain centroids and the translational order T.
//!
//! g(r) in a periodic triclinic cell, every image resolved ([`crate::periodic`]):
//!
//! `g_k = n_k / (N ρ ΔV_k)`, with `n_k` the number of ordered pairs of distinct points of the
//! periodic system (grain i, image of grain j at `s_j + n`, including a grain's own images)
//! whose centroid separation falls in bin k, `ρ = N / V` the number density and
//! `ΔV_k = (4π/3)(r_{k+1}^3 - r_k^3)` the exact shell volume. This is the ideal-gas shell
//! normalisation of an infinite periodic system: a perfect lattice gives the exact coordination
//! numbers `∫ ρ g 4π r² dr`, and N independent uniform points give `E[g] = (N - 1)/N` (the
//! canonical-ensemble deficit of one point, which vanishes as N grows).
//!
//! The normalisation counts N pairs per grain (`N ρ ΔV_k` with ρ = N/V), not N − 1: at large
//! r it tends to the true g = 1 of a jammed packing, whose one-grain deficit sits in its
//! correlation hole, while an ideal gas of N points reads (N − 1)/N everywhere. The choice
//! moves T by at most 1/N (1/N only for a structureless gas).
//!
//! Distances are reported in units of R_min, the minimum centroid separation of two touching
//! grains (for every shape here twice the inradius: tetrahedra face to face, cubes face to
//! face, spheres 2R). Bins start at r = 0 with a width [`RdfSettings::bin_width`] (default
//! 0.02 R_min), so r = R_min, 2 R_min and 4 R_min are bin edges.
//!
//! T = (1/(r_max - r_min)) ∫_{r_min}^{r_max} |g(r) - 1| dr, integrated exactly over the
//! piecewise-constant histogram, r in units of R_min (so T is dimensionless and independent of
//! the unit). Main reading (docs/design.md §5): [r_min, r_max] = [1, 4] R_min. Literal reading of the
//! paper's text (R'_min = R_min / 2, integrate R'_min..4 R'_min): [0.5, 2] R_min, reported as
//! `t_literal`. T is evaluated on a histogram of its own, of width
//! [`RdfSettings::t_bin_width`] (default 0.1 R_min; why: its doc), independent of the plotted
//! g(r)'s.
//!
//! T has a statistical floor: pair counts fluctuate, so even a structureless system gives
//! T > 0, shrinking as 1/√(N Δr). [`random_translational_order`] is T of an ideal gas of the
//! same N, density and bins (each bin's unordered pair count Poisson; closed form in
//! [`crate::poisson`]), reported beside T as `t_random` as S2's random baseline is.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::periodic::{for_each_pair_within, CellGeom};

/// Histogram settings of g(r), all lengths in units of R_min.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RdfSettings {
    /// Bin width Δr (units of R_min). Default 0.02: about 100 pairs per bin near r = 2 R_min at
    /// N = 1600 and φ ≈ 0.6, fine enough to resolve the contact peak of width ~0.1 R_min.
    pub bin_width: f64,
    /// Upper end of the histogram (units of R_min). Default 5, beyond T's upper limit 4. The
    /// histogram is extended to cover both T ranges if they reach further.
    pub r_max: f64,
    /// T's integration range [r_min, r_max] (units of R_min). Default [1, 4] (docs/design.md §5).
    pub t_range: [f64; 2],
    /// Range of the literal reading of T (units of R_min). Default [0.5, 2].
    pub t_literal_range: [f64; 2],
    /// Bin width of the histogram T integrates (units of R_min). Default [`T_BIN_WIDTH`].
    pub t_bin_width: f64,
}

/// Default bin width of T's histogram, 0.1 R_min. T trades two errors: counting noise (its
/// floor, ∝ 1/√(N Δr): for an ideal gas of 1600 grains at φ = 0.645, 0.043 at 0.02 R_min and
/// 0.019 at 0.1 R_min, against the paper's T ≈ 0.06) and smoothing (a bin over which g − 1
/// changes sign loses part of ∫|g − 1|). Measured on jammed tetrahedra (docs/translational-
/// order.md): from 0.02 to 0.1 R_min T falls by about what the floor falls (noise removed),
/// beyond 0.1 R_min it falls faster than the floor (structure smoothed away), so T − floor
/// peaks at 0.1 R_min, where the contact peak (width ~0.1 R_min) is still one bin. The paper
/// does not state its binning, and its Fig. 2a is not in the source text to read it from.
pub const T_BIN_WIDTH: f64 = 0.1;

impl Default for RdfSettings {
    fn default() -> Self {
        RdfSettings {
            bin_width: 0.02,
            r_max: 5.0,
            t_range: [1.0, 4.0],
            t_literal_range: [0.5, 2.0],
            t_bin_width: T_BIN_WIDTH,
        }
    }
}

impl RdfSettings {
    /// The same settings with T's bin width as the histogram's: the histogram T integrates.
    pub fn for_t(&self) -> RdfSettings {
        RdfSettings { bin_width: self.t_bin_width, ..self.clone() }
    }

    fn check(&self) -> Result<()> {
        let bad = |name, reason: &str| Err(AnalysisError::Setting { name, reason: reason.into() });
        if !(self.bin_width > 0.0 && self.bin_width.is_finite()) {
            return bad("rdf.bin_width", "must be positive and finite");
        }
        if !(self.t_bin_width > 0.0
            && self.t_bin_width.is_finite()
            && self.r_max / self.t_bin_width <= 1e6)
        {
            return bad("rdf.t_bin_width", "must be positive, finite and give at most 10^6 bins");
        }
        if !(self.r_max.is_finite() && self.r_max >= self.bin_width) {
            return bad("rdf.r_max", "must be finite and at least one bin width");
        }
        if self.r_max / self.bin_width > 1e6 {
            return bad("rdf.r_max", "more than 10^6 bins");
        }
        for (name, r) in
            [("rdf.t_range", self.t_range), ("rdf.t_literal_range", self.t_literal_range)]
        {
            if !(r[0] >= 0.0 && r[1] > r[0] && r[1] <= 1e3) {
                return bad(name, "needs 0 <= lo < hi <= 1000");
            }
        }
        Ok(())
    }
}

/// g(r) of centroids; r in units of R_min.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rdf {
    /// R_min in length units (V_p^(1/3)): the unit of `r`.
    pub r_min_length: f64,
    /// Bin width (units of R_min).
    pub bin_width: f64,
    /// Bin centres (units of R_min); bin k covers [k Δr, (k+1) Δr).
    pub r: Vec<f64>,
    /// g in each bin (dimensionless).
    pub g: Vec<f64>,
    /// Poisson standard error of g per bin, `sqrt(2 n_k) / (N ρ ΔV_k)` (each unordered pair is
    /// counted twice in `n_k`); for an empty bin, that of one pair.
    pub g_err: Vec<f64>,
    /// Ordered pair counts n_k.
    pub counts: Vec<u64>,
    /// Number of grains N.
    pub n: usize,
    /// Number density ρ = N / V (per V_p^(1/3) cubed).
    pub density: f64,
}

/// Compute g(r) of the centroids `s` (fractional coordinates of `cell`), distances in units of
/// `r_min_length` (R_min, length unit V_p^(1/3)).
pub fn rdf(
    cell: &CellGeom,
    s: &[Vector3<f64>],
    r_min_length: f64,
    settings: &RdfSettings,
) -> Result<Rdf> {
    settings.check()?;
    if !(r_min_length > 0.0 && r_min_length.is_finite()) {
        return Err(AnalysisError::Setting {
            name: "r_min_length",
            reason: format!("{r_min_length} is not positive"),
        });
    }
    for (i, x) in s.iter().enumerate() {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(AnalysisError::NonFinite { what: "fractional position", index: i });
        }
    }
    let n = s.len();
    let r_top = settings.r_max.max(settings.t_range[1]).max(settings.t_literal_range[1]);
    let nbins = (r_top / settings.bin_width).ceil().max(1.0) as usize;
    let dr = settings.bin_width * r_min_length; // length units
    let cutoff = nbins as f64 * dr;
    let mut counts = vec![0u64; nbins];
    for_each_pair_within(cell, s, cutoff, |_, _, _, r2| {
        let k = (r2.sqrt() / dr) as usize;
        if k < nbins {
            counts[k] += 2; // ordered pairs (i, j) and (j, i)
        }
    });
    let density = n as f64 / cell.volume;
    let mut r = Vec::with_capacity(nbins);
    let mut g = Vec::with_capacity(nbins);
    let mut g_err = Vec::with_capacity(nbins);
    for (k, &c) in counts.iter().enumerate() {
        let (lo, hi) = (k as f64 * dr, (k + 1) as f64 * dr);
        let shell = 4.0 / 3.0 * std::f64::consts::PI * (hi.powi(3) - lo.powi(3));
        let norm = n as f64 * density * shell;
        r.push((k as f64 + 0.5) * settings.bin_width);
        if norm > 0.0 {
            g.push(c as f64 / norm);
            g_err.push((2.0 * (c.max(2)) as f64).sqrt() / norm);
        } else {
            g.push(0.0);
            g_err.push(0.0);
        }
    }
    Ok(Rdf { r_min_length, bin_width: settings.bin_width, r, g, g_err, counts, n, density })
}

/// T = (1/(b - a)) ∫_a^b |g(r) - 1| dr over the piecewise-constant histogram, `[a, b]` in units
/// of R_min (partial bins weighted by their overlap with [a, b]). Parts of [a, b] beyond the
/// histogram count as g = 0.
pub fn translational_order(rdf: &Rdf, range: [f64; 2]) -> f64 {
    let [a, b] = range;
    let dr = rdf.bin_width;
    let mut integral = 0.0;
    let mut covered = 0.0;
    for (k, g) in rdf.g.iter().enumerate() {
        let (lo, hi) = (k as f64 * dr, (k + 1) as f64 * dr);
        let w = (hi.min(b) - lo.max(a)).max(0.0);
        integral += w * (g - 1.0).abs();
        covered += w;
    }
    integral += ((b - a) - covered).max(0.0);
    integral / (b - a)
}

/// T of an ideal gas (N uniformly random points) in the same cell, at the same N, density,
/// bins and normalisation as `rdf`, over `range` (units of R_min): the expectation of
/// [`translational_order`] when nothing but counting noise is there. Bin k's unordered pair
/// count is Poisson with mean μ_k = c_k (N − 1)/N, where c_k = N ρ ΔV_k / 2 is the count g = 1
/// stands for (pairs from one point are independent in a periodic cell, so the count is
/// binomial with a vanishing success probability, i.e. Poisson), and it adds
/// E|X/c_k − 1| ([`crate::poisson`]) weighted by its overlap with `range`. Parts of `range`
/// beyond the histogram add 1, as in [`translational_order`]. Valid while the cell's shortest
/// periodic distance exceeds the histogram's range (otherwise a grain's own images add pairs
/// at fixed distances).
pub fn random_translational_order(rdf: &Rdf, range: [f64; 2]) -> f64 {
    let [a, b] = range;
    let n = rdf.n as f64;
    let dr = rdf.bin_width;
    let d = dr * rdf.r_min_length; // bin width in length units
    let mut integral = 0.0;
    let mut covered = 0.0;
    for k in 0..rdf.g.len() {
        let (lo, hi) = (k as f64 * dr, (k + 1) as f64 * dr);
        let w = (hi.min(b) - lo.max(a)).max(0.0);
        if w == 0.0 {
            continue;
        }
        let shell = 4.0 / 3.0
            * std::f64::consts::PI
            * (((k + 1) as f64 * d).powi(3) - (k as f64 * d).powi(3));
        let c = n * rdf.density * shell / 2.0;
        let floor = if c > 0.0 {
            crate::poisson::mean_abs_relative_deviation(c * (n - 1.0) / n, c)
        } else {
            1.0
        };
        integral += w * floor;
        covered += w;
    }
    integral += ((b - a) - covered).max(0.0);
    integral / (b - a)
}

/// Both readings of the translational order parameter (dimensionless), with the histogram
/// they were read from and T's random baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TranslationalOrder {
    /// T over [1, 4] R_min (by default), R_min the minimum separation of touching grains.
    pub t: f64,
    /// Integration range of `t` (units of R_min).
    pub t_range: [f64; 2],
    /// T under the paper's literal reading, over [0.5, 2] R_min by default.
    pub t_literal: f64,
    /// Integration range of `t_literal` (units of R_min).
    pub t_literal_range: [f64; 2],
    /// Bin width of the histogram `t` and `t_literal` integrate (units of R_min).
    pub bin_width: f64,
    /// T of an ideal gas at the same N, density and bins over `t_range`
    /// ([`random_translational_order`]): the statistical floor of `t`.
    pub t_random: f64,
}

/// Evaluate both readings of T and T's random baseline on `rdf` (the histogram of
/// [`RdfSettings::for_t`]).
pub fn translational_orders(rdf: &Rdf, settings: &RdfSettings) -> TranslationalOrder {
    TranslationalOrder {
        t: translational_order(rdf, settings.t_range),
        t_range: settings.t_range,
        t_literal: translational_order(rdf, settings.t_literal_range),
        t_literal_range: settings.t_literal_range,
        bin_width: rdf.bin_width,
        t_random: random_translational_order(rdf, settings.t_range),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::uniform_points;
    use nalgebra::Matrix3;

    /// Sum of ρ g ΔV over the bins whose centres lie in [lo, hi] (units of R_min): the number of
    /// neighbours per grain in that shell.
    fn coordination(rdf: &Rdf, lo: f64, hi: f64) -> f64 {
        rdf.r
            .iter()
            .zip(&rdf.counts)
            .filter(|(r, _)| **r >= lo && **r <= hi)
            .map(|(_, c)| *c as f64 / rdf.n as f64)
            .sum()
    }

    fn lattice(basis: &[[f64; 3]], m: usize) -> Vec<Vector3<f64>> {
        let mut s = Vec::new();
        for a in 0..m {
            for b in 0..m {
                for c in 0..m {
                    for p in basis {
                        let v = Vector3::new(a as f64 + p[0], b as f64 + p[1], c as f64 + p[2]);
                        s.push(v / m as f64);
                    }
                }
            }
        }
        s
    }

    #[test]
    fn simple_cubic_peaks_and_coordination() {
        let (m, a) = (4, 1.3);
        let cell = CellGeom::new(Matrix3::identity() * (m as f64 * a)).unwrap();
        let s = lattice(&[[0.0; 3]], m);
        // R_min slightly off the lattice constant so no distance sits on a bin edge.
        let rmin = 0.97 * a;
        let g = rdf(&cell, &s, rmin, &RdfSettings { r_max: 2.2, ..Default::default() }).unwrap();
        for (d, z) in [(1.0, 6.0), (2f64.sqrt(), 12.0), (3f64.sqrt(), 8.0), (2.0, 6.0)] {
            let r = d * a / rmin;
            assert_eq!(coordination(&g, r - 0.05, r + 0.05), z, "shell at {d} a");
            // the peak is the bin holding r
            let k = (r / g.bin_width) as usize;
            assert!(g.g[k] > 5.0, "g = {} at {d} a", g.g[k]);
        }
        // ∫ ρ g 4π r² dr agrees with the counts: the normalisation is exact.
        let total: f64 =
            g.g.iter()
                .enumerate()
                .filter(|(k, _)| g.r[*k] < 2.2)
                .map(|(k, gk)| {
                    let dr = g.bin_width * rmin;
                    let (lo, hi) = (k as f64 * dr, (k + 1) as f64 * dr);
                    gk * g.density * 4.0 / 3.0 * std::f64::consts::PI * (hi.powi(3) - lo.powi(3))
                })
                .sum();
        assert!((total - 32.0).abs() < 1e-9, "6 + 12 + 8 + 6 neighbours, got {total}");
        // nothing below the first shell
        assert!(g.counts[..((0.95 * a / rmin) / g.bin_width) as usize].iter().all(|&c| c == 0));
    }

    /// Pins T and T_literal of a perfect simple cubic lattice against a computation that uses
    /// no pair search: the infinite sc lattice (any whole number of unit cells per side is the
    /// same periodic system) has r3(m) neighbours at distance a√m, r3(m) the number of integer
    /// triples with x² + y² + z² = m (6, 12, 8, 6, 24, 24, 0, 12, ... counted here by brute
    /// force). With the module's definition, a shell of z neighbours alone in bin k gives
    /// g_k = z / (ρ ΔV_k), ρ = 1/a³, ΔV_k = (4π/3)((k+1)³ - k³) Δ³, Δ = 0.02 R_min, and every
    /// other bin has g = 0, |g - 1| = 1; [1, 4] and [0.5, 2] are whole bins, so
    /// T = (1/(b - a)) [(b - a) - n_shells Δr + Σ_shells |g_k - 1| Δr], Δr = 0.02. R_min = 0.97 a
    /// keeps every shell at least 1e-3 bins from a bin edge (checked). A factor 2 in the pair
    /// counts, a shell in the wrong bin or a misplaced range would move T by far more than
    /// the 1e-9 tolerance.
    #[test]
    fn t_of_simple_cubic_from_its_shells() {
        let a = 1.3;
        let rmin = 0.97 * a;
        let set = RdfSettings::default();
        let r3 = |m: i64| {
            let mut c = 0;
            for x in -4i64..=4 {
                for y in -4i64..=4 {
                    for z in -4i64..=4 {
                        c += usize::from(x * x + y * y + z * z == m);
                    }
                }
            }
            c
        };
        assert_eq!((1..=5).map(r3).collect::<Vec<_>>(), vec![6, 12, 8, 6, 24]);
        assert_eq!(r3(7), 0);
        let reference = |lo: f64, hi: f64| {
            let dr = set.bin_width;
            let mut sum = hi - lo;
            for m in 1..=16i64 {
                let z = r3(m);
                let x = (m as f64).sqrt() * a / rmin / dr; // position in bins
                let k = x.floor();
                assert!(x - k > 1e-3 && k + 1.0 - x > 1e-3, "shell {m} too close to a bin edge");
                let r = (k + 0.5) * dr;
                if z == 0 || r < lo || r > hi {
                    continue;
                }
                let d = dr * rmin;
                let shell =
                    4.0 / 3.0 * std::f64::consts::PI * (((k + 1.0) * d).powi(3) - (k * d).powi(3));
                let g = z as f64 / (shell / a.powi(3));
                sum += (g - 1.0).abs() * dr - dr;
            }
            sum / (hi - lo)
        };
        // √16 / 0.97 > 4: the shells m <= 16 include every one of [1, 4]
        assert!(16f64.sqrt() / 0.97 > 4.0);
        let (t_ref, tl_ref) = (reference(1.0, 4.0), reference(0.5, 2.0));
        for cells in [2usize, 3] {
            let cell = CellGeom::new(Matrix3::identity() * (cells as f64 * a)).unwrap();
            let g = rdf(&cell, &lattice(&[[0.0; 3]], cells), rmin, &set).unwrap();
            let t = translational_orders(&g, &set);
            assert!((t.t - t_ref).abs() < 1e-9, "{cells}^3 cells: T = {} vs {t_ref}", t.t);
            assert!((t.t_literal - tl_ref).abs() < 1e-9, "T_literal = {} vs {tl_ref}", t.t_literal);
        }
    }

    #[test]
    fn fcc_peaks_and_coordination() {
        let (m, a) = (3, 1.0);
        let cell = CellGeom::new(Matrix3::identity() * (m as f64 * a)).unwrap();
        let s = lattice(&[[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]], m);
        let rmin = 0.69; // nearest neighbour a/√2 ≈ 0.7071
        let g = rdf(&cell, &s, rmin, &RdfSettings { r_max: 2.2, ..Default::default() }).unwrap();
        for (d, z) in
            [(0.5f64.sqrt(), 12.0), (1.0, 6.0), (1.5f64.sqrt(), 24.0), (2f64.sqrt(), 12.0)]
        {
            assert_eq!(coordination(&g, d / rmin - 0.03, d / rmin + 0.03), z, "fcc shell at {d} a");
        }
    }

    #[test]
    fn sheared_cell_of_the_same_system_gives_the_same_g() {
        // The same periodic point set described by h' = h M, M unimodular (a thin, sheared cell),
        // with s' = M^-1 s wrapped into [0, 1).
        let l = 6.0;
        let h = Matrix3::identity() * l;
        let s = uniform_points(300, 11);
        let m: Matrix3<f64> = Matrix3::new(1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0);
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        let minv = m.try_inverse().unwrap();
        let s2: Vec<Vector3<f64>> = s.iter().map(|x| (minv * x).map(|v| v - v.floor())).collect();
        let set = RdfSettings { r_max: 3.0, ..Default::default() };
        let g1 = rdf(&CellGeom::new(h).unwrap(), &s, 0.8, &set).unwrap();
        let g2 = rdf(&CellGeom::new(h * m).unwrap(), &s2, 0.8, &set).unwrap();
        let diff: u64 = g1.counts.iter().zip(&g2.counts).map(|(a, b)| a.abs_diff(*b)).sum();
        let total: u64 = g1.counts.iter().sum();
        // identical up to pairs whose distance rounds across a bin edge (none expected)
        assert!(diff <= 4, "{diff} of {total} pair counts differ");
        assert!(total > 10_000);
        // a sheared lattice equals the cubic lattice too
        let sl = lattice(&[[0.0; 3]], 4);
        let sl2: Vec<Vector3<f64>> = sl.iter().map(|x| (minv * x).map(|v| v - v.floor())).collect();
        let set = RdfSettings { r_max: 2.5, ..Default::default() };
        let a = rdf(&CellGeom::new(Matrix3::identity() * 4.0).unwrap(), &sl, 0.97, &set).unwrap();
        let b =
            rdf(&CellGeom::new(Matrix3::identity() * 4.0 * m).unwrap(), &sl2, 0.97, &set).unwrap();
        assert_eq!(a.counts, b.counts);
    }

    #[test]
    fn ideal_gas_is_flat_and_t_falls_with_n() {
        let rho = 0.6;
        let set = RdfSettings::default();
        let mut ts = Vec::new();
        for (n, seed) in [(200usize, 1u64), (800, 2), (3200, 3)] {
            let l = (n as f64 / rho).cbrt();
            let cell = CellGeom::new(Matrix3::identity() * l).unwrap();
            let s = uniform_points(n, seed);
            let g = rdf(&cell, &s, 0.8, &set).unwrap();
            // beyond the first few bins (few counts) g is (N-1)/N within its Poisson error:
            // χ²/dof near 1.
            let expect = (n as f64 - 1.0) / n as f64;
            let (mut chi2, mut dof) = (0.0, 0);
            for k in 25..g.g.len() {
                chi2 += ((g.g[k] - expect) / g.g_err[k]).powi(2);
                dof += 1;
            }
            let red = chi2 / dof as f64;
            assert!(red > 0.6 && red < 1.5, "N = {n}: χ²/dof = {red}");
            ts.push(translational_orders(&g, &set).t);
        }
        // T ~ N^(-1/2) at fixed density: each fourfold N halves it.
        assert!(ts[1] < 0.7 * ts[0] && ts[2] < 0.7 * ts[1], "T = {ts:?}");
    }

    /// T's random baseline against Monte Carlo: the mean T of 40 ideal gases of 400 uniformly
    /// random points (each its own seed), analysed by [`rdf`] and [`translational_order`], equals
    /// the closed form of [`random_translational_order`] within 4 standard errors of the mean
    /// and 3 % (the Poisson approximation of the pair counts is good to far better). The cell
    /// (side 8.7 at ρ = 0.6) exceeds twice the histogram's range (4 × 0.9), so no grain meets
    /// its own image. Both bin widths of the T-binning discussion are checked.
    #[test]
    fn random_baseline_matches_monte_carlo_of_uniform_points() {
        let (n, rho, rmin) = (400usize, 0.6, 0.9);
        let l = (n as f64 / rho).cbrt();
        let cell = CellGeom::new(Matrix3::identity() * l).unwrap();
        assert!(l > 2.0 * 4.0 * rmin);
        for dr in [0.02, 0.1] {
            let set = RdfSettings { bin_width: dr, r_max: 4.0, ..Default::default() };
            let draws: Vec<f64> = (0..40u64)
                .map(|seed| {
                    translational_order(
                        &rdf(&cell, &uniform_points(n, 100 + seed), rmin, &set).unwrap(),
                        set.t_range,
                    )
                })
                .collect();
            let mean = draws.iter().sum::<f64>() / draws.len() as f64;
            let sd = (draws.iter().map(|t| (t - mean).powi(2)).sum::<f64>()
                / (draws.len() - 1) as f64)
                .sqrt();
            let se = sd / (draws.len() as f64).sqrt();
            let g = rdf(&cell, &uniform_points(n, 1), rmin, &set).unwrap();
            let closed = random_translational_order(&g, set.t_range);
            assert!(
                (mean - closed).abs() < 4.0 * se && (mean - closed).abs() < 0.03 * closed,
                "Δr = {dr}: MC {mean} ± {se}, closed form {closed}"
            );
            // The baseline depends on the histogram's geometry only, not on the points.
            assert_eq!(
                closed,
                random_translational_order(
                    &rdf(&cell, &uniform_points(n, 2), rmin, &set).unwrap(),
                    set.t_range
                )
            );
        }
    }

    /// The floor at the paper's size: 1600 tetrahedra (R_min = 2 × inradius of the unit-volume
    /// tetrahedron, (6√2)^(1/3) / √6 = 0.8327) at φ = 0.645. For large counts each bin adds
    /// sqrt(2 / (π c_k)) (the normal limit of E|X − c| / c), so T_random ≈ Σ_k Δr sqrt(2/(π c_k))
    /// / 3 with c_k = N ρ ΔV_k / 2: computed here independently by that sum, and it must
    /// agree to 1 % (the discreteness corrections are O(1/c_k), c_k ≥ 600 here).
    #[test]
    fn random_baseline_of_1600_tetrahedra_is_the_normal_limit() {
        let (n, phi) = (1600usize, 0.645);
        let rmin = (6.0 * 2f64.sqrt()).cbrt() / 6f64.sqrt();
        let l = (n as f64 / phi).cbrt();
        let cell = CellGeom::new(Matrix3::identity() * l).unwrap();
        for (dr, expect) in [(0.02, 0.0426), (0.1, 0.0191)] {
            let set = RdfSettings { bin_width: dr, r_max: 4.0, ..Default::default() };
            let g = rdf(&cell, &uniform_points(n, 3), rmin, &set).unwrap();
            let normal: f64 = (((1.0 / dr).round() as usize)..((4.0 / dr).round() as usize))
                .map(|k| {
                    let d = dr * rmin;
                    let shell = 4.0 / 3.0
                        * std::f64::consts::PI
                        * (((k + 1) as f64 * d).powi(3) - (k as f64 * d).powi(3));
                    dr * (2.0 / (std::f64::consts::PI * n as f64 * phi * shell / 2.0)).sqrt()
                })
                .sum::<f64>()
                / 3.0;
            let closed = random_translational_order(&g, set.t_range);
            assert!((closed - normal).abs() < 0.01 * normal, "Δr = {dr}: {closed} vs {normal}");
            assert!((closed - expect).abs() < 5e-4, "Δr = {dr}: {closed}");
        }
    }

    #[test]
    fn t_of_known_histograms() {
        let mut g = Rdf {
            r_min_length: 1.0,
            bin_width: 0.5,
            r: vec![0.25, 0.75, 1.25, 1.75, 2.25],
            g: vec![0.0, 0.0, 2.0, 1.0, 1.5],
            g_err: vec![0.0; 5],
            counts: vec![0; 5],
            n: 1,
            density: 1.0,
        };
        // over [1, 2.5]: |2-1|*0.5 + 0 + 0.5*0.5 = 0.75, / 1.5
        assert!((translational_order(&g, [1.0, 2.5]) - 0.5).abs() < 1e-15);
        // partial bins: [0.75, 1.25] = 0.25*1 + 0.25*1 = 0.5 over 0.5
        assert!((translational_order(&g, [0.75, 1.25]) - 1.0).abs() < 1e-15);
        // beyond the histogram g counts as 0
        g.g = vec![1.0; 5];
        assert!((translational_order(&g, [2.0, 3.5]) - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn bad_settings_are_errors() {
        let cell = CellGeom::new(Matrix3::identity()).unwrap();
        let s = vec![Vector3::zeros()];
        let set = RdfSettings { bin_width: 0.0, ..Default::default() };
        assert!(rdf(&cell, &s, 1.0, &set).is_err());
        let set = RdfSettings { t_range: [3.0, 2.0], ..Default::default() };
        assert!(rdf(&cell, &s, 1.0, &set).is_err());
        assert!(
            rdf(&cell, &[Vector3::new(f64::NAN, 0.0, 0.0)], 1.0, &RdfSettings::default()).is_err()
        );
    }
}
