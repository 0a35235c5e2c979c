//! A synthetic packing of cubes for benchmarks and end-to-end tests of the analysis.
//!
//! It is not a jammed packing (no minimisation): unit cubes on a jittered simple cubic lattice
//! of spacing slightly below the edge, half of them near the lab orientation and half uniformly
//! random, with a contact for every pair of centroids closer than 1.15 edges. Each contact's
//! bounding faces are the face of each grain whose normal is closest to the branch vector
//! (toward the other grain), so θ_ff follows from the orientations as it would for a real
//! face-to-face overlap. It exercises every code path at realistic sizes (Z ≈ 6, many
//! face-face contacts and percolating clusters); [`bench_analysis`] times the whole analysis.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::contacts::{ContactGeometry, GrainGeometry};
use crate::periodic::{for_each_pair_within, CellGeom};
use crate::{Settings, Snapshot};

/// A synthetic snapshot of `n` cubes from `seed`: the first n sites of an m^3 lattice,
/// m = ceil(n^(1/3)) (the remaining sites stay empty).
pub fn cube_snapshot(n: usize, seed: u64) -> (GrainGeometry, Snapshot) {
    let geometry = GrainGeometry::cube_for_tests();
    let m = (n as f64).cbrt().ceil().max(1.0) as usize;
    let spacing = 1.02;
    let l = m as f64 * spacing;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = Vec::with_capacity(m * m * m);
    let mut q = Vec::with_capacity(m * m * m);
    for a in 0..m {
        for b in 0..m {
            for c in 0..m {
                let jitter = Vector3::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                ) * 0.1;
                s.push((Vector3::new(a as f64, b as f64, c as f64) * spacing + jitter) / l);
                if rng.random::<f64>() < 0.5 {
                    let tilt = Vector3::new(
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                    ) * 0.02;
                    q.push(UnitQuaternion::from_scaled_axis(tilt));
                } else {
                    q.push(crate::random::uniform_rotation(&mut rng));
                }
            }
        }
    }
    s.truncate(n);
    q.truncate(n);
    let h = Matrix3::identity() * l;
    let cell = CellGeom::new(h).expect("positive cell");
    let mut contacts = Vec::new();
    for_each_pair_within(&cell, &s, 1.15, |i, j, shift, r2| {
        let sh = Vector3::new(shift[0] as f64, shift[1] as f64, shift[2] as f64);
        let branch = h * (s[j] + sh - s[i]);
        let best_face = |qq: &UnitQuaternion<f64>, dir: &Vector3<f64>| {
            let mut best = (0, f64::NEG_INFINITY);
            for (f, nf) in geometry.face_normals.iter().enumerate() {
                let d = (qq * nf).dot(dir);
                if d > best.1 {
                    best = (f, d);
                }
            }
            1u64 << best.0
        };
        contacts.push(ContactGeometry {
            i,
            j,
            shift,
            faces_a: best_face(&q[i], &branch),
            faces_b: best_face(&q[j], &(-branch)),
            volume: 1e-3 * (1.2 - r2.sqrt()),
        });
    });
    let stress = Matrix3::new(1.1e-4, 2e-6, 0.0, 2e-6, 0.9e-4, -1e-6, 0.0, -1e-6, 1.0e-4);
    let snap =
        Snapshot { h, s, q, contacts, stress: Some(stress), reference_cell: Some(h * 0.999) };
    (geometry, snap)
}

/// Time one full analysis (default settings) of the synthetic packing of `n` cubes; returns
/// the wall time in seconds and the analysis. The snapshot is built before the clock starts.
/// The first call for a given `n` includes computing the random S2 baseline; later calls
/// find it memoised ([`crate::nematic::random_baseline_cached`]).
pub fn bench_analysis(n: usize, seed: u64) -> (f64, crate::Result<crate::Analysis>) {
    let (geometry, snap) = cube_snapshot(n, seed);
    let t0 = std::time::Instant::now();
    let a = crate::analyze(&geometry, &snap, &Settings::default());
    (t0.elapsed().as_secs_f64(), a)
}
