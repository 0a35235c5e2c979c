//! Periodic-image pair search: every (grain, grain, lattice shift) whose Cartesian separation
//! is shorter than a cutoff.
//!
//! Convention: a pair (i, j, n) has separation r_ij = h~ ((s_j - s_i) + n), pointing from
//! grain i to the image of grain j displaced by the integer lattice vector n. Every unordered
//! pair appears once: i < j with any n, and i == j (a grain and its own image, in a cell
//! thinner than the cutoff) with n != 0 lexicographically positive (its first nonzero
//! component > 0; the image -n is the same pair seen from the other side). Fractional
//! coordinates may be unwrapped (anywhere in space): shifts refer to the s given, so the
//! caller never wraps. Results are sorted by (i, j, shift).
//!
//! Reach comes from the perpendicular widths w_k ([`Cell::perpendicular_widths`]): a
//! separation shorter than c has fractional components |Delta s_k| <= c / w_k in any cell,
//! however sheared; rounding the fractional difference to the nearest integer (minimum image)
//! is not used anywhere because it misses images in cells tilted by 45° or more.
//!
//! Both searches decide inclusion with the same expression, |r_ij|^2 < c_ij^2 (strict), and the
//! same floating-point evaluation of r_ij ([`ImagePair::separation`]), so the brute-force
//! reference and the cell list agree bit for bit, ties included.

use nalgebra::Vector3;

use crate::cell::Cell;
use crate::error::CellError;

/// One periodic image pair: separation r_ij = h~ ((s_j - s_i) + shift) (see module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ImagePair {
    /// First grain (i <= j).
    pub i: u32,
    /// Second grain.
    pub j: u32,
    /// Integer lattice shift n applied to grain j, in lattice (fractional) units.
    pub shift: [i32; 3],
}

impl ImagePair {
    /// Fractional separation (s_j - s_i) + shift (dimensionless, lattice frame).
    #[inline]
    pub fn fractional_separation(&self, frac: &[Vector3<f64>]) -> Vector3<f64> {
        frac_sep(&frac[self.i as usize], &frac[self.j as usize], self.shift)
    }

    /// Cartesian separation r_ij = h~ ((s_j - s_i) + shift) (V_p^(1/3)), from grain i to
    /// the image of grain j. Panics if an index is out of range for `frac`.
    #[inline]
    pub fn separation(&self, cell: &Cell, frac: &[Vector3<f64>]) -> Vector3<f64> {
        let (si, sj) = (frac[self.i as usize].into(), frac[self.j as usize].into());
        Vector3::from(separation_arr(&rows(cell), &si, &sj, self.shift))
    }
}

#[inline(always)]
pub(crate) fn frac_sep(si: &Vector3<f64>, sj: &Vector3<f64>, shift: [i32; 3]) -> Vector3<f64> {
    Vector3::from(frac_sep_arr(&(*si).into(), &(*sj).into(), shift))
}

#[inline(always)]
fn frac_sep_arr(si: &[f64; 3], sj: &[f64; 3], shift: [i32; 3]) -> [f64; 3] {
    [
        (sj[0] - si[0]) + shift[0] as f64,
        (sj[1] - si[1]) + shift[1] as f64,
        (sj[2] - si[2]) + shift[2] as f64,
    ]
}

/// Row-major copy of h~ for the kernels below.
pub(crate) type Rows = [[f64; 3]; 3];

pub(crate) fn rows(cell: &Cell) -> Rows {
    let h = cell.h();
    std::array::from_fn(|a| std::array::from_fn(|b| h[(a, b)]))
}

/// r = h~ d with a fixed order of operations: every search and every caller of
/// [`ImagePair::separation`] gets the same bits for the same pair.
#[inline(always)]
pub(crate) fn mat_vec(h: &Rows, d: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|a| h[a][0] * d[0] + h[a][1] * d[1] + h[a][2] * d[2])
}

#[inline(always)]
pub(crate) fn norm2(r: &[f64; 3]) -> f64 {
    r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
}

/// Cartesian separation r_ij = h~ ((s_j - s_i) + shift) in the canonical evaluation order.
#[inline(always)]
pub(crate) fn separation_arr(h: &Rows, si: &[f64; 3], sj: &[f64; 3], shift: [i32; 3]) -> [f64; 3] {
    mat_vec(h, &frac_sep_arr(si, sj, shift))
}

/// True if the first nonzero component of `shift` is positive (so `shift != 0`).
#[inline]
pub fn is_lexicographically_positive(shift: [i32; 3]) -> bool {
    match shift.iter().find(|&&x| x != 0) {
        Some(&x) => x > 0,
        None => false,
    }
}

/// Which pairs count as neighbours: |r_ij| < c_ij.
#[derive(Clone, Debug, PartialEq)]
pub enum PairCutoff {
    /// The same cutoff c for every pair (V_p^(1/3)), e.g. twice the circumradius of a
    /// monodisperse packing.
    Uniform(f64),
    /// Per-grain radii (V_p^(1/3), e.g. circumradii): c_ij = (radii_i + radii_j) + extra,
    /// evaluated in exactly this order. `extra` >= 0 is a common margin (a Verlet skin).
    Radii {
        /// One radius per grain.
        radii: Vec<f64>,
        /// Added to every pair's sum of radii.
        extra: f64,
    },
}

impl PairCutoff {
    /// c_ij for grains i and j (V_p^(1/3)).
    #[inline]
    pub fn cutoff(&self, i: usize, j: usize) -> f64 {
        match self {
            PairCutoff::Uniform(c) => *c,
            PairCutoff::Radii { radii, extra } => (radii[i] + radii[j]) + extra,
        }
    }

    /// Largest and smallest c_ij over all pairs of `n` grains ((0, 0) for no grain).
    pub fn range(&self, n: usize) -> (f64, f64) {
        if n == 0 {
            return (0.0, 0.0);
        }
        match self {
            PairCutoff::Uniform(c) => (*c, *c),
            PairCutoff::Radii { radii, extra } => {
                let rmax = radii
                    .iter()
                    .take(n)
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max);
                let rmin = radii.iter().take(n).copied().fold(f64::INFINITY, f64::min);
                ((rmax + rmax) + extra, (rmin + rmin) + extra)
            }
        }
    }

    /// The same rule with `skin` added to every cutoff.
    pub fn widened(&self, skin: f64) -> PairCutoff {
        match self {
            PairCutoff::Uniform(c) => PairCutoff::Uniform(c + skin),
            PairCutoff::Radii { radii, extra } => PairCutoff::Radii {
                radii: radii.clone(),
                extra: extra + skin,
            },
        }
    }

    fn validate(&self, n: usize) -> Result<(), CellError> {
        let len = |what: &'static str, value: f64, requirement: &'static str, ok: bool| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(CellError::InvalidLength {
                    what,
                    value,
                    requirement,
                })
            }
        };
        match self {
            PairCutoff::Uniform(c) => len("pair cutoff", *c, ">= 0", *c >= 0.0),
            PairCutoff::Radii { radii, extra } => {
                if radii.len() != n {
                    return Err(CellError::LengthMismatch {
                        what: "radii",
                        got: radii.len(),
                        expected: n,
                    });
                }
                len("cutoff margin", *extra, ">= 0", *extra >= 0.0)?;
                for &r in radii {
                    len("grain radius", r, ">= 0", r >= 0.0)?;
                }
                Ok(())
            }
        }
    }
}

/// Tolerances and limits of the cell-list search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairSearchConfig {
    /// Relative enlargement of the cutoff used to size bins and reach (dimensionless).
    /// Covers rounding in the bin assignment and in r_ij for |s| up to `max_abs_fractional`
    /// (error ~ 1e-16 |s| |h~| against a margin reach_margin * c). Default 1e-8; costs nothing.
    pub reach_margin: f64,
    /// Largest number of bins per grain (dimensionless). Caps memory at low density
    /// (phi = 0.001 would otherwise give ~100 bins per grain); bins then get thicker than
    /// the cutoff, which stays correct. Default 4.
    pub max_bins_per_grain: f64,
    /// Largest accepted |s_k| (lattice units). Beyond it, rounding of s_j - s_i exceeds the
    /// reach margin and integer shifts lose exactness. Default 1e6.
    pub max_abs_fractional: f64,
    /// Largest number of image cells (bins) visited per grain; more means the cell is absurdly
    /// small for the cutoff and the search is refused. Default 1e6.
    pub max_images_per_grain: f64,
}

impl Default for PairSearchConfig {
    fn default() -> Self {
        PairSearchConfig {
            reach_margin: 1e-8,
            max_bins_per_grain: 4.0,
            max_abs_fractional: 1e6,
            max_images_per_grain: 1e6,
        }
    }
}

/// What a cell-list search did (for tests of the O(N) claim and for benchmarks).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PairSearchStats {
    /// Bins along each lattice direction.
    pub bins: [usize; 3],
    /// Bin reach R_k along each direction (bins visited: 2 R_k + 1; R_k > 1 only when the
    /// cutoff exceeds the cell's width, so images of the whole cell are looped explicitly).
    pub reach: [i64; 3],
    /// Candidate (i, j, shift) triples whose distance was evaluated.
    pub candidates: u64,
}

fn validate_frac(frac: &[Vector3<f64>], limit: f64) -> Result<(), CellError> {
    for (index, s) in frac.iter().enumerate() {
        for &value in s.iter() {
            if !(value.is_finite() && value.abs() <= limit) {
                return Err(CellError::InvalidCoordinate {
                    index,
                    value,
                    limit,
                });
            }
        }
    }
    Ok(())
}

/// Reference search: for every i <= j, every shift n in the box
/// [ceil(-Delta_k - c/w_k) - 1, floor(-Delta_k + c/w_k) + 1] (Delta = s_j - s_i, one extra
/// layer on each side against rounding) is tested. O(N^2 x images): for tests.
///
/// # Panics
/// If the cutoff is not finite or the coordinates are not finite (test reference only).
pub fn pairs_brute_force(cell: &Cell, frac: &[Vector3<f64>], cutoff: f64) -> Vec<ImagePair> {
    brute_force(cell, frac, &PairCutoff::Uniform(cutoff))
}

/// [`pairs_brute_force`] with per-grain radii: |r_ij| < (radii_i + radii_j) + extra.
pub fn pairs_brute_force_radii(
    cell: &Cell,
    frac: &[Vector3<f64>],
    radii: &[f64],
    extra: f64,
) -> Vec<ImagePair> {
    brute_force(
        cell,
        frac,
        &PairCutoff::Radii {
            radii: radii.to_vec(),
            extra,
        },
    )
}

/// Brute force over a general cutoff rule.
pub fn brute_force(cell: &Cell, frac: &[Vector3<f64>], rule: &PairCutoff) -> Vec<ImagePair> {
    let n = frac.len();
    assert!(n <= u32::MAX as usize);
    let h = rows(cell);
    let w = cell.perpendicular_widths();
    let sa: Vec<[f64; 3]> = frac.iter().map(|s| (*s).into()).collect();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i..n {
            let c = rule.cutoff(i, j);
            assert!(c.is_finite(), "brute force: non-finite cutoff");
            let d0 = frac[j] - frac[i];
            let lo: [i32; 3] = std::array::from_fn(|k| (-d0[k] - c / w[k]).ceil() as i32 - 1);
            let hi: [i32; 3] = std::array::from_fn(|k| (-d0[k] + c / w[k]).floor() as i32 + 1);
            let c2 = c * c;
            for a in lo[0]..=hi[0] {
                for b in lo[1]..=hi[1] {
                    for e in lo[2]..=hi[2] {
                        let shift = [a, b, e];
                        if i == j && !is_lexicographically_positive(shift) {
                            continue;
                        }
                        if norm2(&separation_arr(&h, &sa[i], &sa[j], shift)) < c2 {
                            out.push(ImagePair {
                                i: i as u32,
                                j: j as u32,
                                shift,
                            });
                        }
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// All image pairs with |r_ij| < `cutoff` (V_p^(1/3)), by an O(N) cell list; the same set,
/// in the same order, as [`pairs_brute_force`].
///
/// # Panics
/// On invalid input (cutoff negative or not finite, a coordinate not finite or beyond
/// [`PairSearchConfig::max_abs_fractional`], absurd image count); use [`try_pairs_within`]
/// where the input is not already validated.
pub fn pairs_within(cell: &Cell, frac: &[Vector3<f64>], cutoff: f64) -> Vec<ImagePair> {
    match try_pairs_within(cell, frac, cutoff) {
        Ok(p) => p,
        Err(e) => panic!("pairs_within: {e}"),
    }
}

/// [`pairs_within`] returning invalid input as an error.
pub fn try_pairs_within(
    cell: &Cell,
    frac: &[Vector3<f64>],
    cutoff: f64,
) -> Result<Vec<ImagePair>, CellError> {
    pairs_within_with(
        cell,
        frac,
        &PairCutoff::Uniform(cutoff),
        &PairSearchConfig::default(),
    )
    .map(|(p, _)| p)
}

/// Per-pair cutoffs from per-grain radii: all image pairs with |r_ij| < (radii_i +
/// radii_j) + extra (V_p^(1/3)). Bins are sized for the largest pair cutoff.
pub fn pairs_within_radii(
    cell: &Cell,
    frac: &[Vector3<f64>],
    radii: &[f64],
    extra: f64,
) -> Result<Vec<ImagePair>, CellError> {
    pairs_within_with(
        cell,
        frac,
        &PairCutoff::Radii {
            radii: radii.to_vec(),
            extra,
        },
        &PairSearchConfig::default(),
    )
    .map(|(p, _)| p)
}

/// The cell-list search with an explicit cutoff rule and configuration, also returning what
/// it did.
///
/// Algorithm: bins are slabs of the fractional cube, n_k = floor(w_k / c') along direction k
/// (c' = c_max (1 + reach_margin)), at least 1, reduced if the total exceeds
/// max_bins_per_grain x N. A bin's perpendicular thickness is t_k = w_k / n_k, so two points
/// closer than c' differ by at most R_k = ceil(c' / t_k) bins along k (R_k = 1 unless the
/// cutoff exceeds the width). Each grain i visits the unwrapped bin indices b_i + o,
/// |o_k| <= R_k; the unwrapped index decomposes into a stored bin and a whole-cell image shift,
/// so different offsets give different images and nothing is counted twice, even with fewer
/// than 3 bins along an axis (where neighbouring offsets land in the same stored bin with
/// different shifts). Within a bin grains are stored by ascending index, so only j >= i is
/// visited (a per-bin cursor that only moves forward finds the first). Cost: O(N) time for a
/// fixed density and cutoff, O(N) memory.
pub fn pairs_within_with(
    cell: &Cell,
    frac: &[Vector3<f64>],
    rule: &PairCutoff,
    config: &PairSearchConfig,
) -> Result<(Vec<ImagePair>, PairSearchStats), CellError> {
    let n = frac.len();
    rule.validate(n)?;
    validate_frac(frac, config.max_abs_fractional)?;
    if n > u32::MAX as usize {
        return Err(CellError::LengthMismatch {
            what: "grains (u32 indices)",
            got: n,
            expected: u32::MAX as usize,
        });
    }
    let (cmax, _) = rule.range(n);
    if n == 0 || !(cmax > 0.0) {
        return Ok((Vec::new(), PairSearchStats::default()));
    }
    let grid = Grid::new(cell, n, cmax, config)?;
    let (out, candidates) = grid.search(cell, frac, rule);
    Ok((
        out,
        PairSearchStats {
            bins: grid.n,
            reach: grid.reach,
            candidates,
        },
    ))
}

/// Whether [`pairs_within_with`] accepts `cell` for a pair cutoff `cutoff` (V_p^(1/3)): the
/// number of image cells a grain visits must not exceed `config.max_images_per_grain`
/// ([`CellError::TooManyImages`] otherwise; a cutoff that is negative or not finite is
/// [`CellError::InvalidLength`]). The count depends only on the cell's perpendicular widths and
/// the cutoff, not on N or the positions (bins thinner than the cutoff exist only along a
/// direction narrower than it, and there is one bin along it whatever N), so a reader can
/// check a cell before it has any grain.
pub fn check_images(cell: &Cell, cutoff: f64, config: &PairSearchConfig) -> Result<(), CellError> {
    PairCutoff::Uniform(cutoff).validate(1)?;
    if !(cutoff > 0.0) {
        return Ok(());
    }
    Grid::new(cell, 1, cutoff, config).map(|_| ())
}

/// Bin layout for one search.
struct Grid {
    n: [usize; 3],
    reach: [i64; 3],
}

impl Grid {
    fn new(
        cell: &Cell,
        grains: usize,
        cmax: f64,
        config: &PairSearchConfig,
    ) -> Result<Grid, CellError> {
        let w = cell.perpendicular_widths();
        let cb = cmax * (1.0 + config.reach_margin);
        // bins along k: floor(w_k / cb), clamped before the cast so it cannot overflow
        let mut n: [usize; 3] =
            std::array::from_fn(|k| (w[k] / cb).floor().clamp(1.0, 1e6) as usize);
        let cap = (config.max_bins_per_grain * grains as f64).ceil().max(1.0);
        let total = |n: &[usize; 3]| n.iter().map(|&x| x as f64).product::<f64>();
        if total(&n) > cap {
            let f = (cap / total(&n)).cbrt();
            n = n.map(|x| ((x as f64 * f).floor() as usize).max(1));
            while total(&n) > cap {
                let k = (0..3).max_by_key(|&k| n[k]).unwrap_or(0);
                n[k] = (n[k] - n[k] / 8).saturating_sub(1).max(1);
            }
        }
        let reach: [i64; 3] =
            std::array::from_fn(|k| ((cb * n[k] as f64 / w[k]).ceil() as i64).max(1));
        let images: f64 = reach.iter().map(|&r| (2 * r + 1) as f64).product();
        if !(images <= config.max_images_per_grain) {
            return Err(CellError::TooManyImages {
                cutoff: cmax,
                images,
                limit: config.max_images_per_grain,
            });
        }
        Ok(Grid { n, reach })
    }

    /// Every candidate (i, j >= i, shift) the bins cannot exclude (i == j only with a
    /// lexicographically positive shift) is tested with |r_ij|^2 < c_ij^2; returns the pairs
    /// sorted by (i, j, shift) and the number of candidates.
    fn search(
        &self,
        cell: &Cell,
        frac: &[Vector3<f64>],
        rule: &PairCutoff,
    ) -> (Vec<ImagePair>, u64) {
        let h = rows(cell);
        let nk = [self.n[0] as i32, self.n[1] as i32, self.n[2] as i32];
        let nbins = self.n[0] * self.n[1] * self.n[2];
        // Per grain: integer cell floor(s) (|s| <= 1e6 was checked, so it fits i32) and bin
        // coordinates of the wrapped position s - floor(s).
        let mut cellint = Vec::with_capacity(frac.len());
        let mut bcoord = Vec::with_capacity(frac.len());
        let mut start = vec![0usize; nbins + 1];
        for s in frac {
            let mut ci = [0i32; 3];
            let mut bc = [0i32; 3];
            for k in 0..3 {
                let fl = s[k].floor();
                ci[k] = fl as i32;
                let wrapped = s[k] - fl; // in [0, 1]; == 1 only by rounding of a tiny negative s
                bc[k] = ((wrapped * nk[k] as f64) as i32).min(nk[k] - 1);
            }
            let bin = ((bc[0] * nk[1] + bc[1]) * nk[2] + bc[2]) as usize;
            start[bin + 1] += 1;
            cellint.push(ci);
            bcoord.push(bc);
        }
        for b in 0..nbins {
            start[b + 1] += start[b];
        }
        // Counting sort by bin (stable: ascending grain index inside a bin); the grains'
        // data are copied in bin order so the inner loop reads contiguous memory.
        let mut fill = start.clone();
        let mut sorted: Vec<(u32, [f64; 3], [i32; 3])> = vec![(0, [0.0; 3], [0; 3]); frac.len()];
        for (i, bc) in bcoord.iter().enumerate() {
            let bin = ((bc[0] * nk[1] + bc[1]) * nk[2] + bc[2]) as usize;
            sorted[fill[bin]] = (i as u32, frac[i].into(), cellint[i]);
            fill[bin] += 1;
        }
        // Unwrapped bin index u in [-R, n + R) -> (stored bin, whole-cell shift), tabulated
        // to keep integer division out of the loop.
        let table: [Vec<(i32, i32)>; 3] = std::array::from_fn(|k| {
            let r = self.reach[k] as i32;
            (-r..nk[k] + r)
                .map(|u| (u.rem_euclid(nk[k]), u.div_euclid(nk[k])))
                .collect()
        });
        let reach = self.reach.map(|r| r as i32);
        let mut cursor: Vec<usize> = start[..nbins].to_vec();
        let mut out: Vec<ImagePair> = Vec::new();
        let mut candidates = 0u64;
        for i in 0..frac.len() {
            let seg = out.len();
            let bi = bcoord[i];
            let ki = cellint[i];
            let si: [f64; 3] = frac[i].into();
            for o0 in 0..=2 * reach[0] {
                let (c0, m0) = table[0][(bi[0] + o0) as usize];
                for o1 in 0..=2 * reach[1] {
                    let (c1, m1) = table[1][(bi[1] + o1) as usize];
                    let row = (c0 * nk[1] + c1) * nk[2];
                    for o2 in 0..=2 * reach[2] {
                        let (c2, m2) = table[2][(bi[2] + o2) as usize];
                        let bin = (row + c2) as usize;
                        // grains of a bin are stored by ascending index and i only grows,
                        // so the first j >= i moves forward monotonically: amortized O(1)
                        let end = start[bin + 1];
                        let mut first = cursor[bin];
                        while first < end && (sorted[first].0 as usize) < i {
                            first += 1;
                        }
                        cursor[bin] = first;
                        let slice = &sorted[first..end];
                        // image of j in unwrapped bin u: (s_j - floor(s_j)) + m relative to
                        // s_i - floor(s_i), i.e. shift = m - floor(s_j) + floor(s_i)
                        let base = [m0 + ki[0], m1 + ki[1], m2 + ki[2]];
                        for &(j, sj, kj) in slice {
                            let shift = [base[0] - kj[0], base[1] - kj[1], base[2] - kj[2]];
                            if j as usize == i && !is_lexicographically_positive(shift) {
                                continue;
                            }
                            candidates += 1;
                            let c = rule.cutoff(i, j as usize);
                            if norm2(&separation_arr(&h, &si, &sj, shift)) < c * c {
                                out.push(ImagePair {
                                    i: i as u32,
                                    j,
                                    shift,
                                });
                            }
                        }
                    }
                }
            }
            out[seg..].sort_unstable();
        }
        (out, candidates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn one_grain() -> Vec<Vector3<f64>> {
        vec![Vector3::new(0.3, 0.6, 0.2)]
    }

    fn both(cell: &Cell, frac: &[Vector3<f64>], c: f64) -> Vec<ImagePair> {
        let bf = pairs_brute_force(cell, frac, c);
        assert_eq!(
            bf,
            pairs_within(cell, frac, c),
            "cell list differs from brute force"
        );
        bf
    }

    #[test]
    fn check_images_agrees_with_the_search_whatever_n() {
        let config = PairSearchConfig::default();
        let sheared = Cell::from_lattice_vectors(Matrix3::new(
            0.3, 0.25, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 8.0,
        ))
        .unwrap();
        for (cell, c) in [
            (Cell::cubic(0.05), 2.5),
            (Cell::cubic(0.07), 1.7),
            (Cell::cubic(10.0), 2.5),
            (sheared.clone(), 2.5),
            (sheared, 12.0),
        ] {
            let check = check_images(&cell, c, &config);
            for n in [1, 3] {
                let frac: Vec<Vector3<f64>> = (0..n)
                    .map(|k| Vector3::new(0.37 * k as f64, 0.61 * k as f64, 0.13 * k as f64))
                    .collect();
                let search = pairs_within_with(&cell, &frac, &PairCutoff::Uniform(c), &config);
                assert_eq!(check.clone().err(), search.err(), "n = {n}, cutoff {c}");
            }
        }
        // about a unit-volume tetrahedron's 2 R_c in a cell of edge 0.05: (2 * 51 + 1)^3 images
        // (51 = ceil(2.5 (1 + reach_margin) / 0.05))
        match check_images(&Cell::cubic(0.05), 2.5, &config) {
            Err(CellError::TooManyImages { images, .. }) => assert_eq!(images, 103f64.powi(3)),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            check_images(&Cell::cubic(1.0), f64::NAN, &config),
            Err(CellError::InvalidLength { .. })
        ));
        assert_eq!(check_images(&Cell::cubic(1.0), 0.0, &config), Ok(()));
    }

    #[test]
    fn self_images_in_a_unit_cube_counted_by_hand() {
        let cell = Cell::cubic(1.0);
        // lattice vectors n with |n| < 1.5: 6 of length 1, 12 of length sqrt 2; each pair
        // {n, -n} once -> 9
        let p = both(&cell, &one_grain(), 1.5);
        assert_eq!(p.len(), 9);
        assert!(p
            .iter()
            .all(|q| q.i == 0 && q.j == 0 && is_lexicographically_positive(q.shift)));
        // strict inequality: images at exactly distance 1 are not within cutoff 1
        assert_eq!(both(&cell, &one_grain(), 1.0).len(), 0);
        assert_eq!(both(&cell, &one_grain(), 1.01).len(), 3);
        // cutoff larger than the cell: |n|^2 in {1, 2, 3, 4}: 6 + 12 + 8 + 6 = 32 -> 16 pairs
        assert_eq!(both(&cell, &one_grain(), 2.01).len(), 16);
    }

    #[test]
    fn strongly_sheared_basis_of_the_cubic_lattice() {
        // b = (3, 1, 0) = b_cubic + 3 a: the same lattice, tilted by 71.6 degrees. Rounding
        // fractional differences misses images here; the count must stay 9 (see above).
        let h = Matrix3::new(1.0, 3.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let cell = Cell::from_lattice_vectors(h).unwrap();
        let p = both(&cell, &one_grain(), 1.5);
        assert_eq!(p.len(), 9);
        let mut d: Vec<f64> = p
            .iter()
            .map(|q| q.separation(&cell, &one_grain()).norm())
            .collect();
        d.sort_by(f64::total_cmp);
        for (k, x) in d.iter().enumerate() {
            let expect = if k < 3 { 1.0 } else { 2f64.sqrt() };
            assert!((x - expect).abs() < 1e-12, "{d:?}");
        }
    }

    #[test]
    fn two_grains_unwrapped_coordinates_counted_by_hand() {
        let cell = Cell::cubic(1.0);
        // grains at x = 0 and x = 0.5 (given as 3.5): the two images at distance 0.5 along x
        let frac = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(3.5, 0.0, 0.0)];
        let p = both(&cell, &frac, 0.6);
        let shifts: Vec<[i32; 3]> = p.iter().map(|q| q.shift).collect();
        assert_eq!(shifts, vec![[-4, 0, 0], [-3, 0, 0]]);
        assert!(p.iter().all(|q| (q.i, q.j) == (0, 1)));
        for q in &p {
            assert!((q.separation(&cell, &frac).norm() - 0.5).abs() < 1e-15);
        }
    }

    #[test]
    fn thin_cell_grain_overlaps_its_own_images() {
        // 10 x 10 x 0.4: own images at 0.4 and 0.8 along z are within 1.0
        let cell =
            Cell::from_metric(Matrix3::from_diagonal(&Vector3::new(100.0, 100.0, 0.16))).unwrap();
        let p = both(&cell, &one_grain(), 1.0);
        let shifts: Vec<[i32; 3]> = p.iter().map(|q| q.shift).collect();
        assert_eq!(shifts, vec![[0, 0, 1], [0, 0, 2]]);
    }

    #[test]
    fn invalid_input_is_an_error() {
        let cell = Cell::cubic(1.0);
        assert!(matches!(
            try_pairs_within(&cell, &one_grain(), -1.0),
            Err(CellError::InvalidLength { .. })
        ));
        assert!(matches!(
            try_pairs_within(&cell, &one_grain(), f64::NAN),
            Err(CellError::InvalidLength { .. })
        ));
        let bad = vec![Vector3::new(0.0, f64::NAN, 0.0)];
        assert!(matches!(
            try_pairs_within(&cell, &bad, 1.0),
            Err(CellError::InvalidCoordinate { index: 0, .. })
        ));
        assert!(matches!(
            try_pairs_within(&cell, &one_grain(), 1e4),
            Err(CellError::TooManyImages { .. })
        ));
        assert!(matches!(
            pairs_within_radii(&cell, &one_grain(), &[1.0, 2.0], 0.0),
            Err(CellError::LengthMismatch { .. })
        ));
        assert!(try_pairs_within(&cell, &[], 1.0).unwrap().is_empty());
        assert!(try_pairs_within(&cell, &one_grain(), 0.0)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn lexicographic_sign() {
        assert!(is_lexicographically_positive([0, 0, 1]));
        assert!(is_lexicographically_positive([1, -5, -5]));
        assert!(!is_lexicographically_positive([0, -1, 7]));
        assert!(!is_lexicographically_positive([0, 0, 0]));
    }
}
