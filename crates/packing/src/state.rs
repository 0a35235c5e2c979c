//! The packing state: N grains of one shape in a periodic cell, with the run's metadata.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};

use crate::PackingError;

/// How the cell is allowed to deform during a minimization (docs/design.md §3.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CellMode {
    /// All six independent entries of the metric g vary. File name `variable`.
    Variable,
    /// g = L² I: only the volume varies (the paper's fixed cubic cell, Sec. III.A.2).
    /// File name `fixed-shape`; `fixed` is accepted on reading (the CLI's `--cell fixed`).
    FixedShape,
}

impl CellMode {
    /// The name written to files: `variable` or `fixed-shape`.
    pub fn name(self) -> &'static str {
        match self {
            CellMode::Variable => "variable",
            CellMode::FixedShape => "fixed-shape",
        }
    }

    /// Parse `variable`, `fixed-shape` or its alias `fixed`.
    pub fn from_name(name: &str) -> Option<CellMode> {
        match name {
            "variable" => Some(CellMode::Variable),
            "fixed-shape" | "fixed" => Some(CellMode::FixedShape),
            _ => None,
        }
    }
}

/// Metadata of a packing: how it was made. Carried through files unchanged; none of it enters
/// [`crate::evaluate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    /// External pressure the packing was (or is to be) equilibrated at, unit Y, compression
    /// positive.
    pub p_ext: f64,
    /// Cell deformation mode of the run.
    pub cell_mode: CellMode,
    /// Seed of the ChaCha RNG that produced the initial state.
    pub seed: u64,
    /// Version of the code that wrote the packing (e.g. the crate version, or `unknown`).
    pub code_version: String,
    /// Free `key=value` pairs, kept in key order. Keys are `[A-Za-z0-9_.-]+` and must not
    /// collide with the format's reserved keys (see [`crate::xyz`]); values must not contain
    /// `"`, `\` or line breaks. Checked when written.
    pub extras: BTreeMap<String, String>,
}

impl Default for Meta {
    /// p_ext = 0, variable cell, seed 0, code version `unknown`, no extras.
    fn default() -> Self {
        Meta {
            p_ext: 0.0,
            cell_mode: CellMode::Variable,
            seed: 0,
            code_version: "unknown".to_string(),
            extras: BTreeMap::new(),
        }
    }
}

/// N grains of one shape in a periodic triclinic cell (docs/design.md §3.2).
///
/// Grain i sits at fractional (lattice) coordinates `s[i]`; its lab-frame centroid is
/// r_i = h~ s_i with h~ = g^(1/2) the symmetric cell matrix of `cell`. `q[i]` rotates body to
/// lab. Units: Y = 1, V_p = 1 by convention, lengths in V_p^(1/3).
#[derive(Clone, Debug)]
pub struct Packing {
    /// The common grain shape (unit volume).
    pub shape: geom::Shape,
    /// Elastic modulus Y of the overlap energy E_ab = 0.25 Y V_ab² / V_p (unit: the stress unit).
    pub y: f64,
    /// Grain volume V_p (unit volume; 1 for the shapes of `geom`).
    pub vp: f64,
    /// The periodic cell (metric g, symmetric cell matrix h~).
    pub cell: cell::Cell,
    /// Fractional coordinates s_i (dimensionless; not wrapped into [0, 1)).
    pub s: Vec<Vector3<f64>>,
    /// Orientations q_i, body -> lab.
    pub q: Vec<UnitQuaternion<f64>>,
    /// How the packing was made.
    pub meta: Meta,
}

impl Packing {
    /// A packing with Y = 1, V_p = 1 and default [`Meta`]; `s` and `q` must have the same length.
    pub fn new(
        shape: geom::Shape,
        cell: cell::Cell,
        s: Vec<Vector3<f64>>,
        q: Vec<UnitQuaternion<f64>>,
    ) -> Result<Packing, PackingError> {
        let p = Packing { shape, y: 1.0, vp: 1.0, cell, s, q, meta: Meta::default() };
        p.validate()?;
        Ok(p)
    }

    /// Check the invariants: as many orientations as positions, at least one grain, Y and V_p
    /// finite and positive, all coordinates finite.
    pub fn validate(&self) -> Result<(), PackingError> {
        if self.s.len() != self.q.len() {
            return Err(PackingError::LengthMismatch { positions: self.s.len(), orientations: self.q.len() });
        }
        if self.s.is_empty() {
            return Err(PackingError::Empty);
        }
        for (name, v) in [("Y", self.y), ("V_p", self.vp)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PackingError::BadParameter { name, value: v });
            }
        }
        for (i, (s, q)) in self.s.iter().zip(&self.q).enumerate() {
            if !(s.iter().all(|x| x.is_finite()) && q.coords.iter().all(|x| x.is_finite())) {
                return Err(PackingError::NonFinite { grain: i });
            }
        }
        Ok(())
    }

    /// Number of grains N.
    pub fn n(&self) -> usize {
        self.s.len()
    }

    /// Packing fraction φ = N V_p / V, V = sqrt(det g) the cell volume.
    pub fn phi(&self) -> f64 {
        self.n() as f64 * self.vp / self.cell.volume()
    }

    /// Lab-frame centroids r_i = h~ s_i (length unit V_p^(1/3)).
    pub fn positions(&self) -> Vec<Vector3<f64>> {
        self.s.iter().map(|s| self.cell.to_cartesian(s)).collect()
    }
}
