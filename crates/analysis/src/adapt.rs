//! Adapters from the packing crate's types to a [`Snapshot`].
//!
//! The contact list, its bounding-face masks and σ_int come from `packing::evaluate`, whose
//! image convention (grain j's image at `s_j + n` touches grain i at `s_i`) is this crate's.

use nalgebra::Matrix3;

use crate::contacts::{ContactGeometry, GrainGeometry};
use crate::{Analysis, Result, Settings, Snapshot};

/// The snapshot of a packing and its evaluation; `reference_cell` is h_0 for the strain
/// (e.g. the jammed cell a shear protocol started from), if any.
pub fn snapshot(
    p: &packing::Packing,
    ev: &packing::Evaluation,
    reference_cell: Option<Matrix3<f64>>,
) -> Snapshot {
    Snapshot {
        h: *p.cell.h(),
        s: p.s.clone(),
        q: p.q.clone(),
        contacts: ev
            .contacts
            .iter()
            .map(|c| ContactGeometry {
                i: c.i,
                j: c.j,
                shift: c.shift,
                faces_a: c.overlap.faces_a,
                faces_b: c.overlap.faces_b,
                volume: c.overlap.volume,
            })
            .collect(),
        stress: Some(ev.stress),
        reference_cell,
    }
}

/// Evaluate a packing's contacts and run every analysis on it.
pub fn analyze_packing(
    p: &packing::Packing,
    reference_cell: Option<Matrix3<f64>>,
    settings: &Settings,
) -> Result<Analysis> {
    let ev = packing::evaluate(p)?;
    let geometry = GrainGeometry::from_shape(&p.shape);
    crate::analyze(&geometry, &snapshot(p, &ev, reference_cell), settings)
}
