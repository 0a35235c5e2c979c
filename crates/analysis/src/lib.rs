//! Structure and mechanics observables of a packing (the paper's Sec. III; docs/design.md §5).
//!
//! Everything here works on plain inputs — a cell matrix, fractional positions, orientations,
//! a contact list with the faces bounding each overlap, a stress tensor — collected in a
//! [`Snapshot`], and returns plain structs that serialise under documented names (the `--json`
//! output of `jamflow analyze`). [`adapt`] builds a [`Snapshot`] from a `packing::Packing` and
//! its evaluation.
//!
//! | observable | module | definition |
//! | --- | --- | --- |
//! | g(r), T, T_literal, T's random baseline | [`rdf`], [`poisson`] | ideal-gas shell normalisation (N pairs per grain), r in units of R_min |
//! | θ_ff, Z_ff, Z, rattlers | [`contacts`] | min angle between n_f and -n_f' over bounding faces |
//! | PDF of θ_ff | [`kde`] | reflection KDE on [0, θ_max], Silverman bandwidth |
//! | face-face clusters, percolation | [`clusters`] | components, lattice winding rank |
//! | S2, S2', S2_literal, random baseline | [`nematic`] | {100} axes sorted among three directors |
//! | σ_int summary, ε, ε_V, G, loop area | [`mechanics`] | compression positive, Lagrangian ε |
//!
//! Units (the project's contract): Y = 1, V_p = 1, lengths in V_p^(1/3), stresses in Y
//! (compression positive); angles in degrees where a name ends in `_deg`. Frames: `h` has the
//! lattice vectors as columns, positions are fractional `s` with r = h s, orientations map
//! body to lab. Everything is sequential and deterministic (the random baseline uses a fixed
//! ChaCha8 seed).
//!
//! ```
//! use analysis::{analyze, contacts::{ContactGeometry, GrainGeometry}, Settings, Snapshot};
//! use nalgebra::{Matrix3, UnitQuaternion, Vector3};
//! // two unit cubes face to face along x in a 2 x 4 x 4 cell, touching across the boundary too
//! let geometry = GrainGeometry::cube_for_tests();
//! let snap = Snapshot {
//!     h: Matrix3::from_diagonal(&Vector3::new(1.98, 4.0, 4.0)),
//!     s: vec![Vector3::new(0.0, 0.5, 0.5), Vector3::new(0.5, 0.5, 0.5)],
//!     q: vec![UnitQuaternion::identity(); 2],
//!     contacts: vec![
//!         ContactGeometry { i: 0, j: 1, shift: [0, 0, 0], faces_a: 0b01, faces_b: 0b10, volume: 0.01 },
//!         ContactGeometry { i: 1, j: 0, shift: [1, 0, 0], faces_a: 0b01, faces_b: 0b10, volume: 0.01 },
//!     ],
//!     stress: None,
//!     reference_cell: None,
//! };
//! let a = analyze(&geometry, &snap, &Settings::default()).unwrap();
//! assert_eq!(a.contacts.n_face_face, 2);
//! assert_eq!(a.clusters.clusters[0].winding_basis, vec![[1, 0, 0]]); // a ring around the cell
//! ```

pub mod adapt;
pub mod clusters;
pub mod contacts;
pub mod error;
pub mod kde;
pub mod mechanics;
pub mod nematic;
pub mod periodic;
pub mod poisson;
pub mod random;
pub mod rdf;
pub mod synthetic;

pub use error::{AnalysisError, Result};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use contacts::{ContactGeometry, ContactSettings, ContactStats, GrainGeometry};

/// Version of the serialised [`Analysis`] layout; bump when a field changes meaning or name.
pub const SCHEMA_VERSION: u32 = 2;

/// The state to analyse (one shape for every grain).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Cell matrix h~ = g^(1/2), columns the lattice vectors (length unit V_p^(1/3)).
    pub h: Matrix3<f64>,
    /// Fractional centroid positions (any real values; wrapped as needed).
    pub s: Vec<Vector3<f64>>,
    /// Orientations, body -> lab.
    pub q: Vec<UnitQuaternion<f64>>,
    /// Overlapping pairs with the faces bounding each intersection.
    pub contacts: Vec<ContactGeometry>,
    /// Internal stress σ_int (units of Y, compression positive), when known.
    pub stress: Option<Matrix3<f64>>,
    /// Reference cell matrix h_0 for the strain, when known.
    pub reference_cell: Option<Matrix3<f64>>,
}

/// Every setting of the analysis, each with a documented default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// g(r) and T.
    pub rdf: rdf::RdfSettings,
    /// Contacts, face-face threshold and rattlers.
    pub contacts: ContactSettings,
    /// PDF of θ_ff (degrees).
    pub theta_pdf: kde::KdeSettings,
    /// Nematic sorting and baseline.
    pub nematic: nematic::NematicSettings,
}

/// Every observable of one packing. Field names are the `--json` names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Shape name.
    pub shape: String,
    /// Number of grains N.
    pub n: usize,
    /// Cell volume V (units of V_p).
    pub volume: f64,
    /// Packing fraction φ = N V_p / V.
    pub phi: f64,
    /// g(r) of centroids, r in units of R_min.
    pub rdf: rdf::Rdf,
    /// T (main reading) and T_literal.
    pub translational_order: rdf::TranslationalOrder,
    /// Contact numbers, θ_ff, rattlers.
    pub contacts: ContactStats,
    /// PDF of θ_ff (degrees) by bounded KDE.
    pub theta_ff_pdf: kde::Kde,
    /// Face-face clusters and percolation.
    pub clusters: clusters::Clusters,
    /// Nematic order, for cubic-symmetry shapes.
    pub nematic: Option<nematic::Nematic>,
    /// Internal stress summary, when the snapshot carries σ_int.
    pub stress: Option<mechanics::StressSummary>,
    /// Strain against the reference cell, when the snapshot carries h_0.
    pub strain: Option<mechanics::Strain>,
}

impl GrainGeometry {
    /// A unit cube (faces ±x, ±y, ±z in that order, R_min = 1), for examples and tests that
    /// must not depend on the shape constructors.
    pub fn cube_for_tests() -> Self {
        GrainGeometry {
            name: "cube".into(),
            face_normals: vec![
                Vector3::x(),
                -Vector3::x(),
                Vector3::y(),
                -Vector3::y(),
                Vector3::z(),
                -Vector3::z(),
            ],
            axes_100: Some([Vector3::x(), Vector3::y(), Vector3::z()]),
            r_min: 1.0,
        }
    }
}

/// Run every analysis on `snap`.
pub fn analyze(geometry: &GrainGeometry, snap: &Snapshot, settings: &Settings) -> Result<Analysis> {
    let n = snap.s.len();
    if snap.q.len() != n {
        return Err(AnalysisError::LengthMismatch {
            what: "orientations",
            expected: n,
            got: snap.q.len(),
        });
    }
    for (i, q) in snap.q.iter().enumerate() {
        if !q.coords.iter().all(|x| x.is_finite()) {
            return Err(AnalysisError::NonFinite { what: "orientation", index: i });
        }
    }
    let cell = periodic::CellGeom::new(snap.h)?;
    let g = rdf::rdf(&cell, &snap.s, geometry.r_min, &settings.rdf)?;
    let t = rdf::translational_orders(
        &rdf::rdf(&cell, &snap.s, geometry.r_min, &settings.rdf.for_t())?,
        &settings.rdf,
    );
    let cs = contacts::contact_stats(geometry, &snap.q, &snap.contacts, &settings.contacts)?;
    let thetas: Vec<f64> = cs.theta_ff_deg.iter().flatten().copied().collect();
    let pdf = kde::bounded_kde(&thetas, &settings.theta_pdf)?;
    let ff_edges: Vec<(usize, usize, [i32; 3])> = snap
        .contacts
        .iter()
        .zip(&cs.theta_ff_deg)
        .filter(|(_, t)| matches!(t, Some(t) if *t < settings.contacts.face_face_deg))
        .map(|(c, _)| (c.i, c.j, c.shift))
        .collect();
    let cl = clusters::clusters(&clusters::face_face_graph(n, &ff_edges));
    let nematic = match (&geometry.axes_100, n) {
        (Some(axes), n) if n > 0 => Some(nematic::nematic(&snap.q, axes, &settings.nematic)?),
        _ => None,
    };
    let stress = snap.stress.as_ref().map(mechanics::stress_summary).transpose()?;
    let strain = match &snap.reference_cell {
        Some(h0) => Some(mechanics::strain(&(snap.h.transpose() * snap.h), h0)?),
        None => None,
    };
    Ok(Analysis {
        schema_version: SCHEMA_VERSION,
        shape: geometry.name.clone(),
        n,
        volume: cell.volume,
        phi: n as f64 / cell.volume,
        rdf: g,
        translational_order: t,
        contacts: cs,
        theta_ff_pdf: pdf,
        clusters: cl,
        nematic,
        stress,
        strain,
    })
}
