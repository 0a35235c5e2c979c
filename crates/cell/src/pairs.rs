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
        cell.h() * self.fractional_separation(frac)
    }
}

#[inline(always)]
pub(crate) fn frac_sep(si: &Vector3<f64>, sj: &Vector3<f64>, shift: [i32; 3]) -> Vector3<f64> {
    Vector3::new(
        (sj.x - si.x) + shift[0] as f64,
        (sj.y - si.y) + shift[1] as f64,
        (sj.z - si.z) + shift[2] as f64,
    )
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
    /// Per-grain radii (V_p^(1/3), e.g. circumradii): c_ij = (radii[i] + radii[j]) + extra,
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
                let rmax = radii.iter().take(n).copied().fold(f64::NEG_INFINITY, f64::max);
                let rmin = radii.iter().take(n).copied().fold(f64::INFINITY, f64::min);
                ((rmax + rmax) + extra, (rmin + rmin) + extra)
            }
        }
    }

    /// The same rule with `skin` added to every cutoff.
    pub fn widened(&self, skin: f64) -> PairCutoff {
        match self {
            PairCutoff::Uniform(c) => PairCutoff::Uniform(c + skin),
            PairCutoff::Radii { radii, extra } => PairCutoff::Radii { radii: radii.clone(), extra: extra + skin },
        }
    }

    fn validate(&self, n: usize) -> Result<(), CellError> {
        let len = |what: &'static str, value: f64, requirement: &'static str, ok: bool| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(CellError::InvalidLength { what, value, requirement })
            }
        };
        match self {
            PairCutoff::Uniform(c) => len("pair cutoff", *c, ">= 0", *c >= 0.0),
            PairCutoff::Radii { radii, extra } => {
                if radii.len() != n {
                    return Err(CellError::LengthMismatch { what: "radii", got: radii.len(), expected: n });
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
        PairSearchConfig { reach_margin: 1e-8, max_bins_per_grain: 4.0, max_abs_fractional: 1e6, max_images_per_grain: 1e6 }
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
                return Err(CellError::InvalidCoordinate { index, value, limit });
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

/// [`pairs_brute_force`] with per-grain radii: |r_ij| < (radii[i] + radii[j]) + extra.
pub fn pairs_brute_force_radii(cell: &Cell, frac: &[Vector3<f64>], radii: &[f64], extra: f64) -> Vec<ImagePair> {
    brute_force(cell, frac, &PairCutoff::Radii { radii: radii.to_vec(), extra })
}

/// Brute force over a general cutoff rule.
pub fn brute_force(cell: &Cell, frac: &[Vector3<f64>], rule: &PairCutoff) -> Vec<ImagePair> {
    let n = frac.len();
    assert!(n <= u32::MAX as usize);
    let h = cell.h();
    let w = cell.perpendicular_widths();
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
                        let r = h * frac_sep(&frac[i], &frac[j], shift);
                        if r.norm_squared() < c2 {
                            out.push(ImagePair { i: i as u32, j: j as u32, shift });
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
pub fn try_pairs_within(cell: &Cell, frac: &[Vector3<f64>], cutoff: f64) -> Result<Vec<ImagePair>, CellError> {
    pairs_within_with(cell, frac, &PairCutoff::Uniform(cutoff), &PairSearchConfig::default()).map(|(p, _)| p)
}

/// Per-pair cutoffs from per-grain radii: all image pairs with |r_ij| < (radii[i] +
/// radii[j]) + extra (V_p^(1/3)). Bins are sized for the largest pair cutoff.
pub fn pairs_within_radii(cell: &Cell, frac: &[Vector3<f64>], radii: &[f64], extra: f64) -> Result<Vec<ImagePair>, CellError> {
    pairs_within_with(cell, frac, &PairCutoff::Radii { radii: radii.to_vec(), extra }, &PairSearchConfig::default())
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
/// visited. Cost: O(N) for a fixed density and cutoff, O(N) memory.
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
        return Err(CellError::LengthMismatch { what: "grains (u32 indices)", got: n, expected: u32::MAX as usize });
    }
    let (cmax, _) = rule.range(n);
    if n == 0 || !(cmax > 0.0) {
        return Ok((Vec::new(), PairSearchStats::default()));
    }
    let grid = Grid::new(cell, n, cmax, config)?;
    let mut out = Vec::new();
    let candidates = grid.for_each_candidate(frac, |i, j, shift| {
        let c = rule.cutoff(i, j);
        let r = cell.h() * frac_sep(&frac[i], &frac[j], shift);
        if r.norm_squared() < c * c {
            out.push(ImagePair { i: i as u32, j: j as u32, shift });
        }
    });
    out.sort_unstable();
    Ok((out, PairSearchStats { bins: grid.n, reach: grid.reach, candidates }))
}

/// Bin layout for one search.
struct Grid {
    n: [usize; 3],
    reach: [i64; 3],
}

impl Grid {
    fn new(cell: &Cell, grains: usize, cmax: f64, config: &PairSearchConfig) -> Result<Grid, CellError> {
        let w = cell.perpendicular_widths();
        let cb = cmax * (1.0 + config.reach_margin);
        // bins along k: floor(w_k / cb), clamped before the cast so it cannot overflow
        let mut n: [usize; 3] = std::array::from_fn(|k| (w[k] / cb).floor().clamp(1.0, 1e6) as usize);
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
        let reach: [i64; 3] = std::array::from_fn(|k| ((cb * n[k] as f64 / w[k]).ceil() as i64).max(1));
        let images: f64 = reach.iter().map(|&r| (2 * r + 1) as f64).product();
        if !(images <= config.max_images_per_grain) {
            return Err(CellError::TooManyImages { cutoff: cmax, images, limit: config.max_images_per_grain });
        }
        Ok(Grid { n, reach })
    }

    /// Calls `visit(i, j, shift)` for every candidate with j >= i (i == j only with a
    /// lexicographically positive shift) that the bins cannot exclude. Returns the count.
    fn for_each_candidate(&self, frac: &[Vector3<f64>], mut visit: impl FnMut(usize, usize, [i32; 3])) -> u64 {
        let [n0, n1, n2] = self.n;
        let nbins = n0 * n1 * n2;
        let nk = [n0 as i64, n1 as i64, n2 as i64];
        // integer cell of each grain (floor(s)) and its bin inside the wrapped cell
        let mut cellint = Vec::with_capacity(frac.len());
        let mut bcoord = Vec::with_capacity(frac.len());
        let mut counts = vec![0usize; nbins + 1];
        for s in frac {
            let mut ci = [0i64; 3];
            let mut bc = [0i64; 3];
            for k in 0..3 {
                let fl = s[k].floor();
                ci[k] = fl as i64;
                let wrapped = s[k] - fl; // in [0, 1]; == 1 only by rounding of a tiny negative s
                bc[k] = ((wrapped * nk[k] as f64) as i64).min(nk[k] - 1);
            }
            let bin = ((bc[0] * nk[1] + bc[1]) * nk[2] + bc[2]) as usize;
            counts[bin + 1] += 1;
            cellint.push(ci);
            bcoord.push(bc);
        }
        for b in 0..nbins {
            counts[b + 1] += counts[b];
        }
        let start = counts.clone();
        let mut fill = counts;
        let mut order = vec![0u32; frac.len()];
        for (i, bc) in bcoord.iter().enumerate() {
            let bin = ((bc[0] * nk[1] + bc[1]) * nk[2] + bc[2]) as usize;
            order[fill[bin]] = i as u32;
            fill[bin] += 1;
        }
        let [r0, r1, r2] = self.reach;
        let mut candidates = 0u64;
        for i in 0..frac.len() {
            let bi = bcoord[i];
            let ki = cellint[i];
            for o0 in -r0..=r0 {
                let u0 = bi[0] + o0;
                let (c0, m0) = (u0.rem_euclid(nk[0]), u0.div_euclid(nk[0]));
                for o1 in -r1..=r1 {
                    let u1 = bi[1] + o1;
                    let (c1, m1) = (u1.rem_euclid(nk[1]), u1.div_euclid(nk[1]));
                    for o2 in -r2..=r2 {
                        let u2 = bi[2] + o2;
                        let (c2, m2) = (u2.rem_euclid(nk[2]), u2.div_euclid(nk[2]));
                        let bin = ((c0 * nk[1] + c1) * nk[2] + c2) as usize;
                        let slice = &order[start[bin]..start[bin + 1]];
                        let first = slice.partition_point(|&j| (j as usize) < i);
                        for &j in &slice[first..] {
                            let j = j as usize;
                            let kj = cellint[j];
                            // image of j in unwrapped bin u: s_j - floor(s_j) + m, relative to s_i - floor(s_i)
                            let shift = [
                                (m0 - kj[0] + ki[0]) as i32,
                                (m1 - kj[1] + ki[1]) as i32,
                                (m2 - kj[2] + ki[2]) as i32,
                            ];
                            if j == i && !is_lexicographically_positive(shift) {
                                continue;
                            }
                            candidates += 1;
                            visit(i, j, shift);
                        }
                    }
                }
            }
        }
        candidates
    }
}
