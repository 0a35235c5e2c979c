//! Deterministic workloads for benchmarking the pair search (no timing here: the caller
//! times [`run_pair_search`], e.g. a criterion bench or `jamflow bench`).

use nalgebra::{Matrix3, Vector3};

use crate::cell::Cell;
use crate::pairs::{pairs_within_with, PairCutoff, PairSearchConfig, PairSearchStats};

/// A pair-search problem: cell, unwrapped fractional coordinates, uniform cutoff (V_p^(1/3)).
#[derive(Clone, Debug)]
pub struct PairWorkload {
    /// The cell.
    pub cell: Cell,
    /// Fractional coordinates, uniform in the cell, offset by random whole cells (unwrapped).
    pub frac: Vec<Vector3<f64>>,
    /// Pair cutoff (V_p^(1/3)).
    pub cutoff: f64,
}

/// SplitMix64: tiny, seeded, portable; enough for benchmark inputs.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` grains of unit volume at packing fraction `phi` (so V = n / phi, V_p = 1) in a cell with
/// lattice vectors a = (L,0,0), b = (tilt L, L, 0), c = (0,0,L) (then rotated to the symmetric
/// form), positions uniform; `cutoff` in V_p^(1/3) (2 x circumradius of a unit tetrahedron is 2.50).
///
/// # Panics
/// If `n == 0`, `phi` is not in (0, 1] or the inputs are not finite (benchmark setup only).
pub fn random_workload(n: usize, phi: f64, tilt: f64, cutoff: f64, seed: u64) -> PairWorkload {
    assert!(n > 0 && phi > 0.0 && phi <= 1.0 && tilt.is_finite() && cutoff > 0.0);
    let l = (n as f64 / phi).cbrt();
    let h = Matrix3::new(l, tilt * l, 0.0, 0.0, l, 0.0, 0.0, 0.0, l);
    let cell = Cell::from_lattice_vectors(h).expect("benchmark cell is valid");
    let mut rng = SplitMix(seed);
    let frac = (0..n)
        .map(|_| {
            Vector3::from_fn(|_, _| {
                let whole = (rng.next_f64() * 5.0).floor() - 2.0;
                rng.next_f64() + whole
            })
        })
        .collect();
    PairWorkload { cell, frac, cutoff }
}

/// One cell-list search of the workload; returns the number of pairs and the search statistics.
pub fn run_pair_search(w: &PairWorkload) -> (usize, PairSearchStats) {
    let (pairs, stats) = pairs_within_with(
        &w.cell,
        &w.frac,
        &PairCutoff::Uniform(w.cutoff),
        &PairSearchConfig::default(),
    )
    .expect("benchmark workload is valid");
    (pairs.len(), stats)
}
