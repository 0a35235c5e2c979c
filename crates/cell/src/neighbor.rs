//! Verlet neighbour list with a skin, valid while grains move and the cell deforms.
//!
//! # Rebuild criterion and why it is safe
//!
//! At build time (cell h_ref, coordinates s_i^ref) the list holds every image pair with
//! |r_ref| < c_ij + skin. Later (cell h~, coordinates s_i), the separation of any pair
//! (i, j, n) is
//!
//!   r = h~ ((s_j^ref - s_i^ref) + n) + h~ (s_j - s_j^ref) - h~ (s_i - s_i^ref)
//!     = F r_ref + u_j - u_i,      F = h~ h_ref^-1,   u_i = h~ (s_i - s_i^ref),
//!
//! u_i being grain i's displacement measured in the current cell (Cartesian). Let sigma_min
//! be the smallest singular value of F and u_1 >= u_2 the two largest |u_i|. For a pair not
//! in the list, |r_ref| >= c_ij + skin, hence
//!
//!   |r| >= sigma_min |r_ref| - |u_j - u_i| >= sigma_min (c_ij + skin) - (u_1 + u_2)
//!        = c_ij + skin - [ (1 - sigma_min)(c_ij + skin) + u_1 + u_2 ].
//!
//! So while the bracket is at most the skin, |r| >= c_ij: no pair closer than its cutoff is
//! missing. [`NeighborList::needs_rebuild`] evaluates the bracket with the worst c_ij (the
//! largest when the cell contracts, sigma_min < 1; the smallest when it expands) plus a
//! rounding margin, and asks for a rebuild when it exceeds the skin. Because
//! 1 - sigma_min(F) <= ||F - I||_2, the simpler test 2 max|u| + ||F - I||_2 (c + skin) <= skin
//! implies ours: ours is never less safe and rebuilds less often (a pure expansion of the cell
//! costs nothing). The argument holds for shears, rotations and anisotropic shrinking alike
//! (F is arbitrary), and for a grain's own images (u_j - u_i = 0). Wrapping coordinates by an
//! integer after a build shows up as a displacement of at least a cell width, which forces a
//! rebuild, so it cannot invalidate the stored shifts silently.
//!
//! ```
//! use cell::{Cell, NeighborList};
//! use nalgebra::Vector3;
//! let mut cell = Cell::cubic(6.0);
//! let mut frac = vec![Vector3::new(0.1, 0.1, 0.1), Vector3::new(0.45, 0.1, 0.1)];
//! // interaction cutoff 2.5 (2 x circumradius), skin 0.5
//! let mut list = NeighborList::build(&cell, &frac, 2.5, 0.5).unwrap();
//! // ... the minimizer moves grains and deforms the cell ...
//! frac[1].x -= 0.01;
//! cell = Cell::cubic(5.9);
//! let rebuilt = list.update(&cell, &frac).unwrap();
//! assert!(!rebuilt); // 0.06 of shift and ~1.7% of contraction fit in the skin
//! let close: Vec<_> = list.pairs_in_range(&cell, &frac).collect();
//! assert_eq!(close.len(), 1); // (0, 1, [0, 0, 0]) at 0.34 x 5.9 = 2.006 < 2.5
//! ```

use nalgebra::{Matrix3, Vector3};

use crate::cell::Cell;
use crate::error::CellError;
use crate::linalg::min_singular_value;
use crate::pairs::{
    norm2, pairs_within_with, rows, separation_arr, ImagePair, PairCutoff, PairSearchConfig,
};

/// Tolerances of the neighbour list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeighborListConfig {
    /// Safety margin of the rebuild test, relative to c_max + skin (dimensionless): covers
    /// rounding in the distances compared at build time and in the bound itself.
    /// Default 1e-8 (matches [`PairSearchConfig::reach_margin`]).
    pub rounding_margin: f64,
    /// Configuration of the cell-list search used to build.
    pub search: PairSearchConfig,
}

impl Default for NeighborListConfig {
    fn default() -> Self {
        NeighborListConfig {
            rounding_margin: 1e-8,
            search: PairSearchConfig::default(),
        }
    }
}

/// Verlet list of image pairs within cutoff + skin, with a provably safe rebuild test (module doc).
#[derive(Clone, Debug)]
pub struct NeighborList {
    rule: PairCutoff,
    skin: f64,
    cmax: f64,
    cmin: f64,
    config: NeighborListConfig,
    pairs: Vec<ImagePair>,
    ref_frac: Vec<Vector3<f64>>,
    ref_h_inv: Matrix3<f64>,
    builds: u64,
}

impl NeighborList {
    /// List of every image pair with |r_ij| < cutoff + skin (V_p^(1/3)); the interaction
    /// cutoff c = `cutoff` (e.g. 2 x circumradius) and the skin (>= 0) are both Cartesian lengths.
    pub fn build(
        cell: &Cell,
        frac: &[Vector3<f64>],
        cutoff: f64,
        skin: f64,
    ) -> Result<NeighborList, CellError> {
        Self::build_with(
            cell,
            frac,
            PairCutoff::Uniform(cutoff),
            skin,
            NeighborListConfig::default(),
        )
    }

    /// Per-pair cutoffs c_ij = radii_i + radii_j (V_p^(1/3), e.g. circumradii), listed up to
    /// c_ij + skin.
    pub fn build_radii(
        cell: &Cell,
        frac: &[Vector3<f64>],
        radii: &[f64],
        skin: f64,
    ) -> Result<NeighborList, CellError> {
        let rule = PairCutoff::Radii {
            radii: radii.to_vec(),
            extra: 0.0,
        };
        Self::build_with(cell, frac, rule, skin, NeighborListConfig::default())
    }

    /// General constructor: `rule` gives the interaction cutoffs c_ij (without skin).
    pub fn build_with(
        cell: &Cell,
        frac: &[Vector3<f64>],
        rule: PairCutoff,
        skin: f64,
        config: NeighborListConfig,
    ) -> Result<NeighborList, CellError> {
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(CellError::InvalidLength {
                what: "neighbour-list skin",
                value: skin,
                requirement: ">= 0",
            });
        }
        let (cmax, cmin) = rule.range(frac.len());
        let mut list = NeighborList {
            rule,
            skin,
            cmax,
            cmin,
            config,
            pairs: Vec::new(),
            ref_frac: Vec::new(),
            ref_h_inv: *cell.h_inv(),
            builds: 0,
        };
        list.rebuild(cell, frac)?;
        Ok(list)
    }

    /// Rebuilds from the given state, which becomes the new reference.
    pub fn rebuild(&mut self, cell: &Cell, frac: &[Vector3<f64>]) -> Result<(), CellError> {
        let (pairs, _) = pairs_within_with(
            cell,
            frac,
            &self.rule.widened(self.skin),
            &self.config.search,
        )?;
        let (cmax, cmin) = self.rule.range(frac.len());
        self.cmax = cmax;
        self.cmin = cmin;
        self.pairs = pairs;
        self.ref_frac = frac.to_vec();
        self.ref_h_inv = *cell.h_inv();
        self.builds += 1;
        Ok(())
    }

    /// Rebuilds if [`NeighborList::needs_rebuild`]; returns whether it did.
    pub fn update(&mut self, cell: &Cell, frac: &[Vector3<f64>]) -> Result<bool, CellError> {
        if self.needs_rebuild(cell, frac) {
            self.rebuild(cell, frac)?;
            Ok(true)
        } else {
            Ok(false)
        }
    }

    /// The listed pairs, sorted by (i, j, shift): a superset of the pairs within c_ij as long
    /// as [`NeighborList::needs_rebuild`] is false.
    pub fn pairs(&self) -> &[ImagePair] {
        &self.pairs
    }

    /// The listed pairs with their current Cartesian separation r_ij = h~ ((s_j - s_i) + n),
    /// keeping those with |r_ij| < c_ij — exactly [`crate::pairs_brute_force`]'s set while the
    /// list is valid.
    pub fn pairs_in_range<'a>(
        &'a self,
        cell: &'a Cell,
        frac: &'a [Vector3<f64>],
    ) -> impl Iterator<Item = (ImagePair, Vector3<f64>)> + 'a {
        let h = rows(cell);
        self.pairs.iter().filter_map(move |p| {
            let c = self.rule.cutoff(p.i as usize, p.j as usize);
            let r = separation_arr(
                &h,
                &frac[p.i as usize].into(),
                &frac[p.j as usize].into(),
                p.shift,
            );
            (norm2(&r) < c * c).then_some((*p, Vector3::from(r)))
        })
    }

    /// Skin (V_p^(1/3)).
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// The interaction cutoff rule (without skin).
    pub fn cutoff_rule(&self) -> &PairCutoff {
        &self.rule
    }

    /// Number of builds so far (the first included).
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// The part of the skin used up since the last build (V_p^(1/3)):
    /// (1 - sigma_min(F)) (c + skin) + u_1 + u_2 + margin, see the module doc. Infinite if the
    /// grain count changed or a coordinate is not finite.
    pub fn skin_used(&self, cell: &Cell, frac: &[Vector3<f64>]) -> f64 {
        if frac.len() != self.ref_frac.len() {
            return f64::INFINITY;
        }
        let h = cell.h();
        let (mut u1, mut u2) = (0.0f64, 0.0f64);
        for (s, s0) in frac.iter().zip(&self.ref_frac) {
            let u = (h * (s - s0)).norm();
            if !u.is_finite() {
                return f64::INFINITY;
            }
            if u > u1 {
                u2 = u1;
                u1 = u;
            } else if u > u2 {
                u2 = u;
            }
        }
        let shrink = 1.0 - min_singular_value(&(h * self.ref_h_inv));
        let c = if shrink >= 0.0 { self.cmax } else { self.cmin };
        let margin = self.config.rounding_margin * (self.cmax + self.skin);
        shrink * (c + self.skin) + u1 + u2 + margin
    }

    /// True when the list may miss a pair: when [`NeighborList::skin_used`] exceeds the skin.
    pub fn needs_rebuild(&self, cell: &Cell, frac: &[Vector3<f64>]) -> bool {
        !(self.skin_used(cell, frac) <= self.skin)
    }
}
