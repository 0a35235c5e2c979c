//! Energy, forces, torques and internal stress of a packing (docs/design.md §3.3, §3.4).
//!
//! For every overlapping pair of periodic images (a grain's own images in a thin cell
//! included), with V_ab the intersection volume from [`geom::overlap`]:
//!
//! - energy E_ab = 0.25 Y V_ab² / V_p, U = Σ E_ab;
//! - force on a, F_{a<-b} = -(0.5 Y V_ab / V_p) dV/dr_a, and F_{b<-a} = -F_{a<-b};
//! - torque on a (about a's centroid, lab frame) T_a = -(0.5 Y V_ab / V_p) dV/dθ_a, likewise b;
//! - internal stress, compression positive, σ_int = (1/V) Σ F_{a<-b} ⊗ (r_a - r_b), with the
//!   image-resolved branch vector r_a - r_b (so (σ_int)_kl = (1/V) Σ F_k (r_a - r_b)_l).
//!
//! Each unordered image pair is counted once: grain i and the image of j shifted by the
//! lattice vector n (separation h~ (s_j + n - s_i)). For i = j the images +n and -n are the
//! same contact, so it appears once; both its "a" and "b" force and torque act on grain i.
//!
//! Determinism: the per-pair kernel calls run in parallel (rayon, over chunks of a fixed number
//! of consecutive pairs, whatever the thread count) into per-chunk buffers in pair order; every
//! sum is then accumulated serially in that order, so results are bit-identical for any number
//! of threads.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use cell::ImagePair;
use geom::{Overlap, Pose};

use crate::{Packing, PackingError};

/// One overlapping image pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Grain a (index into the packing).
    pub i: usize,
    /// Grain b (index into the packing); `j == i` for a contact with an own image.
    pub j: usize,
    /// Lattice shift n of b's image: r_b = r_a + h~ ((s_j - s_i) + n).
    pub shift: [i32; 3],
    /// Branch vector r_a - r_b = -h~ ((s_j - s_i) + n), lab frame, length unit V_p^(1/3).
    pub branch: Vector3<f64>,
    /// The kernel's result for a at r_a = h~ s_i and b at r_b (lab frame).
    pub overlap: Overlap,
}

impl Contact {
    /// Energy E_ab = 0.25 Y V_ab² / V_p (unit Y V_p).
    pub fn energy(&self, y: f64, vp: f64) -> f64 {
        self.overlap.energy(y, vp)
    }

    /// Force on a from b, F_{a<-b} = -(0.5 Y V_ab / V_p) dV/dr_a (lab frame, unit Y V_p^(2/3)).
    pub fn force_on_a(&self, y: f64, vp: f64) -> Vector3<f64> {
        self.overlap.force_on_a(y, vp)
    }

    /// Torque on a about a's centroid, -(0.5 Y V_ab / V_p) dV/dθ_a (lab frame, unit Y V_p).
    pub fn torque_on_a(&self, y: f64, vp: f64) -> Vector3<f64> {
        self.overlap.torque_on_a(y, vp)
    }

    /// Torque on b about b's centroid, -(0.5 Y V_ab / V_p) dV/dθ_b (lab frame, unit Y V_p).
    pub fn torque_on_b(&self, y: f64, vp: f64) -> Vector3<f64> {
        self.overlap.torque_on_b(y, vp)
    }

    /// Contact depth δ_ab = V_ab / |S_ab|, S_ab = dV/dr_a the contact's area vector (length
    /// unit V_p^(1/3)); infinite when |S_ab| = 0, i.e. one grain lies wholly inside the other.
    pub fn depth(&self) -> f64 {
        self.overlap.depth()
    }
}

/// The contacts of an [`Evaluation`], in the order of the pair list: the parallel phase's
/// per-chunk lists, read in chunk order, rather than one vector. Why: copying them into one
/// vector was ~20 % of an evaluation's serial time at N = 1600 (1.6 MB per call, main thread
/// only, while the other threads wait). Iterate with [`Contacts::iter`] (or `for c in &ev.contacts`);
/// `ev.contacts[k]` indexes in pair order.
#[derive(Clone, Debug, Default)]
pub struct Contacts {
    /// Per-chunk lists; only the first `used` belong to the evaluation (the rest keep their
    /// capacity for the next one).
    chunks: Vec<Vec<Contact>>,
    used: usize,
    /// Index of each used chunk's first contact in pair order (`starts[k]` for chunk k).
    starts: Vec<usize>,
    len: usize,
}

impl Contacts {
    /// Number of contacts N_c.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there is no contact.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The contacts in pair order.
    pub fn iter(&self) -> std::iter::Flatten<std::slice::Iter<'_, Vec<Contact>>> {
        self.chunks[..self.used].iter().flatten()
    }

    /// Contact `k` in pair order, if `k < len()`.
    pub fn get(&self, k: usize) -> Option<&Contact> {
        if k >= self.len {
            return None;
        }
        // The last chunk starting at or before k holds it: an empty chunk shares its start
        // with the next one, so it is never the last such chunk while k < len.
        let c = self.starts[..self.used].partition_point(|&s| s <= k) - 1;
        self.chunks[c].get(k - self.starts[c])
    }

    /// Mark the first `used` chunk lists as the contacts and index them.
    fn set_used(&mut self, used: usize) {
        self.used = used;
        self.starts.clear();
        let mut total = 0;
        for c in &self.chunks[..used] {
            self.starts.push(total);
            total += c.len();
        }
        self.len = total;
    }
}

impl PartialEq for Contacts {
    /// The same contacts in the same order (however they are split into chunks).
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len && self.iter().eq(other.iter())
    }
}

impl std::ops::Index<usize> for Contacts {
    type Output = Contact;

    fn index(&self, k: usize) -> &Contact {
        match self.get(k) {
            Some(c) => c,
            None => panic!("contact index {k} out of range ({} contacts)", self.len),
        }
    }
}

impl<'a> IntoIterator for &'a Contacts {
    type Item = &'a Contact;
    type IntoIter = std::iter::Flatten<std::slice::Iter<'a, Vec<Contact>>>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// Everything [`evaluate`] computes. Lab frame; units Y = 1, V_p = 1, lengths V_p^(1/3).
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The overlapping image pairs, in the order of the pair list.
    pub contacts: Contacts,
    /// Total energy U = Σ 0.25 Y V_ab² / V_p (unit Y V_p).
    pub energy: f64,
    /// Net contact force on each grain, F_i = Σ_b F_{i<-b} = -dU/dr_i (unit Y V_p^(2/3)).
    pub forces: Vec<Vector3<f64>>,
    /// Net contact torque on each grain about its centroid, T_i = -dU/dθ_i (unit Y V_p).
    pub torques: Vec<Vector3<f64>>,
    /// Internal stress σ_int = (1/V) Σ F_{a<-b} ⊗ (r_a - r_b), compression positive, unit Y.
    /// Not symmetric away from torque balance.
    pub stress: Matrix3<f64>,
    /// Symmetric part (σ_int + σ_int^T) / 2 (unit Y).
    pub stress_sym: Matrix3<f64>,
    /// Frobenius norm of the antisymmetric part, |(σ_int - σ_int^T) / 2|_F (unit Y).
    pub stress_antisym_norm: f64,
    /// Internal pressure p_int = tr(σ_int) / 3 (unit Y, compression positive).
    pub p_int: f64,
    /// Maximum shear stress τ_max = (λ_max - λ_min) / 2 over the eigenvalues λ of
    /// `stress_sym` (unit Y).
    pub tau_max: f64,
    /// Number of overlapping image pairs N_c.
    pub n_contacts: usize,
    /// Mean contact number Z = 2 N_c / N (rattlers included).
    pub z: f64,
    /// Mean contact depth ⟨δ⟩ = (1/N_c) Σ V_ab / |S_ab| (length unit V_p^(1/3)); 0 without
    /// contacts, infinite if a grain lies wholly inside another.
    pub mean_depth: f64,
    /// Per-chunk work buffers reused by [`Evaluation::update_from_pairs`] (not part of the
    /// result: ignored by `==`, not cloned, not printed).
    buffers: ChunkBuffers,
}

/// Per-contact terms of the sums, computed in the parallel phase so the serial phase only adds
/// (the same products in the same order, hence the same bits as computing them serially).
#[derive(Clone, Copy, Debug)]
struct Terms {
    /// The contact's grains (copied from it so that the serial phase reads the terms alone).
    i: u32,
    j: u32,
    energy: f64,
    force_a: Vector3<f64>,
    torque_a: Vector3<f64>,
    torque_b: Vector3<f64>,
    virial: Matrix3<f64>,
    depth: f64,
}

/// The terms of each chunk's contacts (the contacts themselves live in [`Contacts`]).
#[derive(Default)]
struct ChunkBuffers {
    terms: Vec<Vec<Terms>>,
}

impl PartialEq for ChunkBuffers {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Clone for ChunkBuffers {
    fn clone(&self) -> Self {
        ChunkBuffers::default()
    }
}

impl std::fmt::Debug for ChunkBuffers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ChunkBuffers")
    }
}

/// The centroid distance below which two grains of `shape` may overlap: 2 × circumradius
/// (V_p^(1/3)), the cutoff of [`candidate_pairs`].
pub(crate) fn pair_cutoff(shape: &geom::Shape) -> f64 {
    2.0 * shape.circumradius()
}

/// Every pair of periodic images whose centroids are closer than 2 × circumradius (the only
/// pairs that can overlap), own images included; each unordered image pair once.
pub fn candidate_pairs(p: &Packing) -> Result<Vec<ImagePair>, PackingError> {
    cell::try_pairs_within(&p.cell, &p.s, pair_cutoff(&p.shape)).map_err(PackingError::Cell)
}

/// Evaluate the packing over all image pairs within 2 × circumradius (see the module doc).
pub fn evaluate(p: &Packing) -> Result<Evaluation, PackingError> {
    p.validate()?;
    let pairs = candidate_pairs(p)?;
    evaluate_pairs(p, &pairs)
}

/// Evaluate the packing over a given pair list (e.g. an engine's neighbour list, which may
/// hold pairs beyond contact range: those are skipped). Each unordered image pair must appear
/// at most once, or its contact is counted twice. A pair whose index is out of range, or a
/// grain paired with itself without a lattice shift, is an error.
pub fn evaluate_pairs(p: &Packing, pairs: &[ImagePair]) -> Result<Evaluation, PackingError> {
    let mut out = Evaluation::default();
    out.update_from_pairs(p, pairs)?;
    Ok(out)
}

/// Pairs per chunk of the parallel phase: a constant, so the work split (and anything derived
/// from it) is the same for every thread count. Small enough that rayon's adaptive splitting
/// balances two threads to within a chunk (64 kernel calls, a few µs to tens of µs).
const CHUNK: usize = 64;

impl Evaluation {
    /// [`evaluate_pairs`] into `self`, reusing its buffers (contacts, forces, torques and the
    /// per-chunk work lists), so a caller that evaluates many times (a minimizer) allocates
    /// nothing per call once they have grown. The result is bit-identical to
    /// [`evaluate_pairs`]'s for any thread count. On error `self` holds no meaningful
    /// evaluation.
    ///
    /// Parallel phase: the pair list is cut into fixed chunks of `CHUNK` = 64 consecutive
    /// pairs; each chunk checks its pairs and collects its contacts in pair order (rayon, any
    /// thread may take any chunk). Serial phase: one pass over the chunks in order accumulates
    /// every sum in contact order, and their contacts are copied into `self.contacts`; the
    /// first error in pair order wins. Each contact's terms (energy, force, torques, virial
    /// term, depth) are computed in the parallel phase; the serial phase only adds them.
    pub fn update_from_pairs(&mut self, p: &Packing, pairs: &[ImagePair]) -> Result<(), PackingError> {
        p.validate()?;
        let n = p.n();
        let h = p.cell.h();
        let cutoff = 2.0 * p.shape.circumradius();
        let cutoff2 = cutoff * cutoff;

        // One chunk of consecutive pairs: its contacts in pair order into `buf`, or its first
        // error.
        let (y, vp) = (p.y, p.vp);
        let chunk_contacts = |chunk: &[ImagePair], buf: &mut Vec<Contact>, terms: &mut Vec<Terms>| -> Option<PackingError> {
            buf.clear();
            terms.clear();
            for pr in chunk {
                let (i, j) = (pr.i as usize, pr.j as usize);
                if i >= n || j >= n {
                    return Some(PackingError::PairIndex { i, j, n });
                }
                if i == j && pr.shift == [0, 0, 0] {
                    return Some(PackingError::SelfPair { i });
                }
                // Same rounding as `ImagePair::separation`: h~ ((s_j - s_i) + n).
                let d = h * pr.fractional_separation(&p.s);
                if d.norm_squared() >= cutoff2 {
                    continue;
                }
                let ri = h * p.s[i];
                let pa = Pose::new(ri, p.q[i]);
                let pb = Pose::new(ri + d, p.q[j]);
                match geom::overlap(&p.shape, &pa, &p.shape, &pb) {
                    Ok(None) => {}
                    Ok(Some(overlap)) => {
                        let c = Contact { i, j, shift: pr.shift, branch: -d, overlap };
                        let f = c.force_on_a(y, vp);
                        terms.push(Terms {
                            i: i as u32,
                            j: j as u32,
                            energy: c.energy(y, vp),
                            force_a: f,
                            torque_a: c.torque_on_a(y, vp),
                            torque_b: c.torque_on_b(y, vp),
                            virial: f * c.branch.transpose(),
                            depth: c.depth(),
                        });
                        buf.push(c);
                    }
                    Err(error) => return Some(PackingError::Kernel { i, j, shift: pr.shift, error }),
                }
            }
            None
        };

        let nchunks = pairs.len().div_ceil(CHUNK);
        let mut b = std::mem::take(&mut self.buffers);
        let mut cs = std::mem::take(&mut self.contacts.chunks);
        if cs.len() < nchunks {
            cs.resize_with(nchunks, Vec::new);
        }
        if b.terms.len() < nchunks {
            b.terms.resize_with(nchunks, Vec::new);
        }
        let (bufs, terms) = (&mut cs[..nchunks], &mut b.terms[..nchunks]);
        let first_error = if rayon::current_num_threads() <= 1 {
            pairs.chunks(CHUNK).zip(bufs.iter_mut()).zip(terms.iter_mut()).find_map(|((chunk, buf), t)| chunk_contacts(chunk, buf, t))
        } else {
            // `find_map_first`: the error of the earliest chunk in pair order, whichever thread
            // met it first.
            pairs
                .par_chunks(CHUNK)
                .zip(bufs.par_iter_mut())
                .zip(terms.par_iter_mut())
                .find_map_first(|((chunk, buf), t)| chunk_contacts(chunk, buf, t))
        };
        self.contacts.chunks = cs;
        if let Some(e) = first_error {
            self.contacts.set_used(0);
            self.buffers = b;
            return Err(e);
        }
        self.contacts.set_used(nchunks);
        accumulate(p, &b.terms[..nchunks], self);
        self.buffers = b;
        Ok(())
    }
}

impl Default for Evaluation {
    /// No contacts, no grains, zero stress (the state before any evaluation).
    fn default() -> Self {
        Evaluation {
            contacts: Contacts::default(),
            energy: 0.0,
            forces: Vec::new(),
            torques: Vec::new(),
            stress: Matrix3::zeros(),
            stress_sym: Matrix3::zeros(),
            stress_antisym_norm: 0.0,
            p_int: 0.0,
            tau_max: 0.0,
            n_contacts: 0,
            z: 0.0,
            mean_depth: 0.0,
            buffers: ChunkBuffers::default(),
        }
    }
}

/// Add up the contacts' terms serially, in contact order: `U = Σ E`, `F_i += F_{a<-b}`,
/// `F_j -= F_{a<-b}`, torques, `Σ F ⊗ (r_a - r_b)`, `Σ δ` (`terms[k]` are the terms of chunk
/// k's contacts, in order).
#[inline(never)]
fn accumulate(p: &Packing, terms: &[Vec<Terms>], out: &mut Evaluation) {
    let n = p.n();
    let mut energy = 0.0;
    out.forces.clear();
    out.forces.resize(n, Vector3::zeros());
    out.torques.clear();
    out.torques.resize(n, Vector3::zeros());
    let (forces, torques) = (&mut out.forces, &mut out.torques);
    let mut virial = Matrix3::zeros();
    let mut depth_sum = 0.0;
    for t in terms.iter().flatten() {
        let (i, j) = (t.i as usize, t.j as usize);
        energy += t.energy;
        forces[i] += t.force_a;
        forces[j] -= t.force_a;
        torques[i] += t.torque_a;
        torques[j] += t.torque_b;
        virial += t.virial;
        depth_sum += t.depth;
    }
    let stress = virial / p.cell.volume();
    let stress_sym = (stress + stress.transpose()) * 0.5;
    let eig = stress_sym.symmetric_eigenvalues();
    let n_contacts = out.contacts.len();
    out.energy = energy;
    out.stress = stress;
    out.stress_sym = stress_sym;
    out.stress_antisym_norm = ((stress - stress.transpose()) * 0.5).norm();
    out.p_int = stress.trace() / 3.0;
    out.tau_max = 0.5 * (eig.max() - eig.min());
    out.n_contacts = n_contacts;
    out.z = 2.0 * n_contacts as f64 / n as f64;
    out.mean_depth = if n_contacts > 0 { depth_sum / n_contacts as f64 } else { 0.0 };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{random_packing, sheared};
    use geom::ShapeKind;
    use nalgebra::UnitQuaternion;

    fn packing_at(kind: ShapeKind, cell: cell::Cell, s: Vec<Vector3<f64>>, q: Vec<UnitQuaternion<f64>>) -> Packing {
        Packing::new(geom::Shape::new(kind).unwrap(), cell, s, q).unwrap()
    }

    /// Energy with grain i moved by `dr` (lab frame) and rotated by the lab rotation vector `dth`.
    fn energy_moved(p: &Packing, i: usize, dr: Vector3<f64>, dth: Vector3<f64>) -> f64 {
        let mut m = p.clone();
        m.s[i] = m.cell.to_fractional(&(m.cell.to_cartesian(&p.s[i]) + dr));
        m.q[i] = UnitQuaternion::from_scaled_axis(dth) * p.q[i];
        evaluate(&m).unwrap().energy
    }

    /// Central difference of f along a unit step, Richardson-combined over steps h and h/2
    /// (truncation ~h^4 instead of ~h^2; docs/design.md §3.3 on nearly parallel faces).
    fn richardson(f: impl Fn(f64) -> f64, h: f64) -> f64 {
        let d1 = (f(h) - f(-h)) / (2.0 * h);
        let d2 = (f(0.5 * h) - f(-0.5 * h)) / h;
        (4.0 * d2 - d1) / 3.0
    }

    fn check_gradients(p: &Packing) {
        let ev = evaluate(p).unwrap();
        assert!(ev.n_contacts > 0, "test packing must have contacts");
        let h = 1e-5;
        for i in 0..p.n() {
            for k in 0..3 {
                let e = Vector3::ith(k, 1.0);
                let du_dr = richardson(|t| energy_moved(p, i, e * t, Vector3::zeros()), h);
                let du_dth = richardson(|t| energy_moved(p, i, Vector3::zeros(), e * t), h);
                // Tolerance: Richardson truncation ~h^4 plus rounding ~eps U / h; observed <= 3e-11.
                let (f, t) = (ev.forces[i][k], ev.torques[i][k]);
                assert!((f + du_dr).abs() <= 1e-9 + 1e-7 * f.abs(), "grain {i} force_{k}: {f} vs -dU/dr {}", -du_dr);
                assert!((t + du_dth).abs() <= 1e-9 + 1e-7 * t.abs(), "grain {i} torque_{k}: {t} vs -dU/dθ {}", -du_dth);
            }
        }
    }

    #[test]
    fn forces_and_torques_are_minus_the_energy_gradient() {
        // Dense enough for several contacts per grain; sheared cell so branch vectors matter.
        for (kind, l, seed) in [
            (ShapeKind::Sphere, 2.4, 1),
            (ShapeKind::Tetrahedron, 2.6, 2),
            (ShapeKind::Cube, 2.4, 3),
            (ShapeKind::Octahedral { s: 0.5 }, 2.4, 4),
        ] {
            check_gradients(&random_packing(kind, 8, sheared(l, 0.4), seed));
        }
    }

    #[test]
    fn forces_sum_to_zero() {
        let p = random_packing(ShapeKind::Tetrahedron, 24, sheared(3.4, 0.7), 11);
        let ev = evaluate(&p).unwrap();
        assert!(ev.n_contacts > 10);
        let sum: Vector3<f64> = ev.forces.iter().sum();
        let scale: f64 = ev.forces.iter().map(|f| f.norm()).sum();
        assert!(sum.norm() <= 1e-13 * scale, "net force {sum} (scale {scale})");
        // Torque balance about the origin: Σ (T_i + r_i x F_i) over the contacts of each
        // pair is zero, so the total is zero up to rounding when image offsets are resolved
        // per contact.
        let mut net = Vector3::zeros();
        for c in &ev.contacts {
            let f = c.force_on_a(p.y, p.vp);
            net += c.torque_on_a(p.y, p.vp) + c.torque_on_b(p.y, p.vp) + c.branch.cross(&f);
        }
        let tscale: f64 = ev.torques.iter().map(|t| t.norm()).sum();
        assert!(net.norm() <= 1e-12 * tscale.max(1e-300), "net angular momentum source {net}");
    }

    #[test]
    fn stress_of_two_aligned_cubes_matches_hand_computation() {
        // Unit cubes, faces along the axes, b 0.8 further along x than a: the intersection is
        // a 0.2 x 1 x 1 slab. V = 0.2, dV/dr_a = (1, 0, 0), F_a = -(0.5 V) x = (-0.1, 0, 0),
        // branch r_a - r_b = (-0.8, 0, 0): σ_xx = 0.08 / L^3, all else 0. Placed across the
        // periodic boundary so the branch vector must be image-resolved.
        let l = 5.0;
        let sa = Vector3::new(0.02, 0.5, 0.5);
        let sb = Vector3::new(0.02 + 0.8 / l + 0.0, 0.5, 0.5);
        for (sa, sb) in [(sa, sb), (Vector3::new(0.98, 0.3, 0.1), Vector3::new(0.98 + 0.8 / l - 1.0, 0.3, 0.1))] {
            let p = packing_at(ShapeKind::Cube, cell::Cell::cubic(l), vec![sa, sb], vec![UnitQuaternion::identity(); 2]);
            let ev = evaluate(&p).unwrap();
            assert_eq!(ev.n_contacts, 1);
            let v = l * l * l;
            assert!((ev.energy - 0.25 * 0.04).abs() < 1e-12);
            assert!((ev.forces[0] - Vector3::new(-0.1, 0.0, 0.0)).norm() < 1e-12, "{}", ev.forces[0]);
            assert!((ev.forces[1] - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12);
            assert!(ev.torques.iter().all(|t| t.norm() < 1e-12));
            let mut expect = Matrix3::zeros();
            expect[(0, 0)] = 0.08 / v;
            assert!((ev.stress - expect).norm() < 1e-14, "{}", ev.stress);
            assert!((ev.p_int - 0.08 / v / 3.0).abs() < 1e-15);
            assert!((ev.tau_max - 0.04 / v).abs() < 1e-15);
            assert!(ev.stress_antisym_norm < 1e-15);
            assert!((ev.z - 1.0).abs() == 0.0);
            assert!((ev.mean_depth - 0.2).abs() < 1e-12);
        }
    }

    #[test]
    fn stress_of_two_spheres_matches_the_lens_formula() {
        // Lens of two spheres of radius R at distance d: V = π (4R + d)(2R - d)² / 12,
        // dV/dd = -π (4R² - d²) / 4. Force on a along the branch r_a - r_b = -d u:
        // |F| = 0.5 V |dV/dd|, so σ = |F| d u u^T / L³.
        let r = (3.0 / (4.0 * std::f64::consts::PI)).cbrt();
        let (d, l) = (1.1, 4.0);
        let u = Vector3::new(1.0, 2.0, -0.5).normalize();
        let sa = Vector3::new(0.3, 0.4, 0.6);
        let sb = sa + u * (d / l);
        let p = packing_at(ShapeKind::Sphere, cell::Cell::cubic(l), vec![sa, sb], vec![UnitQuaternion::identity(); 2]);
        let ev = evaluate(&p).unwrap();
        let pi = std::f64::consts::PI;
        let vol = pi * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
        let fmag = 0.5 * vol * pi * (4.0 * r * r - d * d) / 4.0;
        let expect = u * u.transpose() * (fmag * d / l.powi(3));
        assert_eq!(ev.n_contacts, 1);
        assert!((ev.energy - 0.25 * vol * vol).abs() < 1e-12);
        assert!((ev.forces[0] + u * fmag).norm() < 1e-12);
        assert!((ev.stress - expect).norm() < 1e-13 * expect.norm(), "{} vs {}", ev.stress, expect);
        assert!((ev.p_int - fmag * d / l.powi(3) / 3.0).abs() < 1e-14);
    }

    #[test]
    fn own_image_contact_in_a_thin_cell() {
        // An aligned unit cube in a cell 0.9 wide along x overlaps its own images at ±0.9 x:
        // one contact (the ±x images are the same unordered pair), V = 0.1, U = 0.25 V²,
        // zero net force, σ_xx = 0.5 V · 0.9 / (0.9 · 3 · 3).
        let g = Matrix3::from_diagonal(&Vector3::new(0.81, 9.0, 9.0));
        let p = packing_at(ShapeKind::Cube, cell::Cell::from_metric(g).unwrap(), vec![Vector3::new(0.5, 0.5, 0.5)], vec![UnitQuaternion::identity()]);
        let ev = evaluate(&p).unwrap();
        assert_eq!(ev.n_contacts, 1);
        let c = &ev.contacts[0];
        assert_eq!((c.i, c.j), (0, 0));
        assert_eq!(c.shift[0].abs(), 1);
        assert_eq!((c.shift[1], c.shift[2]), (0, 0));
        assert!((c.overlap.volume - 0.1).abs() < 1e-12);
        assert!((ev.energy - 0.0025).abs() < 1e-14);
        assert!(ev.forces[0].norm() < 1e-14);
        assert!((ev.stress[(0, 0)] - 0.5 * 0.1 * 0.9 / 8.1).abs() < 1e-14);
        assert!((ev.z - 2.0).abs() == 0.0); // both neighbours along x are images of itself
    }

    #[test]
    fn thin_cell_agrees_with_its_supercell() {
        // Independent check of own-image handling: a thin sheared cell (one lattice vector
        // shorter than a grain) and the same packing replicated 3 times along that vector,
        // where every contact is between distinct grains along it: U triples, σ and Z agree.
        let mut lat = sheared(2.6, 0.3);
        lat.set_column(0, &Vector3::new(0.85, 0.1, 0.0));
        let p = random_packing(ShapeKind::Tetrahedron, 4, lat, 21);
        let mut big = lat;
        big.set_column(0, &(lat.column(0) * 3.0));
        // Each cell's h~ = sqrt(g) is its lattice rotated by its own R (h~ = R lattice), so
        // orientations and stresses map from the thin cell's frame to the big one's by
        // R_big R_thin^T.
        let (_, r_thin) = cell::Cell::from_lattice_vectors_with_rotation(lat).unwrap();
        let (big_cell, r_big) = cell::Cell::from_lattice_vectors_with_rotation(big).unwrap();
        let rot = r_big * r_thin.transpose();
        let qrot = UnitQuaternion::from_matrix(&rot);
        let mut s = Vec::new();
        let mut q = Vec::new();
        for k in 0..3 {
            for (si, qi) in p.s.iter().zip(&p.q) {
                s.push(Vector3::new((si.x + k as f64) / 3.0, si.y, si.z));
                q.push(qrot * qi);
            }
        }
        let ps = Packing::new(p.shape.clone(), big_cell, s, q).unwrap();
        let (e1, e3) = (evaluate(&p).unwrap(), evaluate(&ps).unwrap());
        assert!(e1.contacts.iter().any(|c| c.i == c.j), "the thin cell must have an own-image contact");
        assert_eq!(3 * e1.n_contacts, e3.n_contacts);
        assert!((3.0 * e1.energy - e3.energy).abs() <= 1e-12 * e3.energy);
        let mapped = rot * e1.stress * rot.transpose();
        assert!((mapped - e3.stress).norm() <= 1e-11 * e3.stress.norm(), "{mapped} vs {}", e3.stress);
        assert!((e1.mean_depth - e3.mean_depth).abs() <= 1e-12 * e1.mean_depth);
        assert_eq!(e1.z, e3.z);
        for (i, f) in e1.forces.iter().enumerate() {
            for k in 0..3 {
                assert!((rot * f - e3.forces[i + 4 * k]).norm() <= 1e-11 * (1.0 + f.norm()));
            }
        }
    }

    /// Torques (and forces) are -dU/dθ (-dU/dr) when a grain overlaps its own periodic images,
    /// which `forces_and_torques_are_minus_the_energy_gradient` never meets: the thin sheared
    /// 4-tetrahedron cell of `thin_cell_agrees_with_its_supercell` (that test checks forces,
    /// σ and U against a supercell, not torques). An own-image contact's two torques both act
    /// on grain i (rotating i rotates its image too), so a torque that dropped or doubled
    /// either half fails the finite difference of U. The own-image torque must be non-trivial
    /// (at least 1 % of the largest grain torque) for the check to mean anything.
    #[test]
    fn torques_are_minus_the_energy_gradient_with_own_image_contacts() {
        let mut lat = sheared(2.6, 0.3);
        lat.set_column(0, &Vector3::new(0.85, 0.1, 0.0));
        let p = random_packing(ShapeKind::Tetrahedron, 4, lat, 21);
        let ev = evaluate(&p).unwrap();
        let own: Vec<&Contact> = ev.contacts.iter().filter(|c| c.i == c.j).collect();
        assert!(!own.is_empty(), "the thin cell must have an own-image contact");
        let tmax = ev.torques.iter().map(|t| t.norm()).fold(0.0, f64::max);
        let town = own.iter().map(|c| (c.torque_on_a(p.y, p.vp) + c.torque_on_b(p.y, p.vp)).norm()).fold(0.0, f64::max);
        assert!(town >= 0.01 * tmax && town > 0.0, "own-image torque {town:e} vs largest grain torque {tmax:e}");
        check_gradients(&p);
    }

    /// One rotated cube in a cell whose first lattice vector a is 0.9 long (the others about
    /// 3): its only contact is with its own images ±a (i == j). Both are the same cube
    /// translated, so in the body frame I is the box of sides 1 - |t_k|, t = Rᵀ a:
    /// V = Π_k (1 - |t_k|). Rotating the grain by θ turns both copies, t -> Rᵀ exp(-θ) a, so
    /// dV/dθ = (R G) × a with G_k = ∂V/∂t_k = -sign(t_k) V / (1 - |t_k|), and the net torque is
    /// T = -(V/2) (R G) × a; the net force is zero. Checked in closed form and against the
    /// finite difference of U = 0.25 V².
    #[test]
    fn torque_of_a_cube_on_its_own_images_in_a_thin_cell() {
        let lat = Matrix3::from_columns(&[Vector3::new(1.0, 0.3, -0.2).normalize() * 0.9, Vector3::new(0.4, 3.0, 0.0), Vector3::new(-0.3, 0.5, 3.1)]);
        let cell = cell::Cell::from_lattice_vectors(lat).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(77);
        let q = crate::testutil::random_rotation(&mut rng);
        let p = packing_at(ShapeKind::Cube, cell, vec![Vector3::new(0.3, 0.6, 0.2)], vec![q]);
        let ev = evaluate(&p).unwrap();
        assert_eq!(ev.n_contacts, 1);
        let c = &ev.contacts[0];
        assert_eq!((c.i, c.j), (0, 0), "an own-image contact");
        assert_eq!((c.shift[0].abs(), c.shift[1], c.shift[2]), (1, 0, 0));
        let a = p.cell.h().column(0).into_owned();
        assert!((a.norm() - 0.9).abs() < 1e-14);
        let rot = q.to_rotation_matrix().into_inner();
        let t = rot.transpose() * a;
        // No face pair of the two copies is coincident (V would have a kink there).
        assert!(t.iter().all(|x| x.abs() > 0.05), "t = {t}");
        let v: f64 = t.iter().map(|x| 1.0 - x.abs()).product();
        let g = t.map(|x| -x.signum() * v / (1.0 - x.abs()));
        let torque = -(0.5 * v) * (rot * g).cross(&a);
        assert!((c.overlap.volume - v).abs() < 1e-14, "V {} vs {v}", c.overlap.volume);
        assert!((ev.energy - 0.25 * v * v).abs() < 1e-15);
        assert!(ev.forces[0].norm() < 1e-15);
        assert!(torque.norm() > 1e-3, "a non-trivial torque: {torque}");
        assert!((ev.torques[0] - torque).norm() < 1e-13, "{} vs {torque}", ev.torques[0]);
        check_gradients(&p);
    }

    /// τ_max and ⟨δ⟩ for a non-trivial σ: two unit spheres at distance d, σ = c u uᵀ with
    /// c = |F| d / L³ (see `stress_of_two_spheres_matches_the_lens_formula`), whose eigenvalues
    /// are c, 0, 0, so τ_max = (λ_max - λ_min) / 2 = c / 2; σ is symmetric (antisymmetric
    /// norm 0). ⟨δ⟩ = V / |S| with |S| = π a² the lens's circle, a² = R² - (d/2)².
    #[test]
    fn tau_max_and_mean_depth_of_two_spheres() {
        let r = (3.0 / (4.0 * std::f64::consts::PI)).cbrt();
        let pi = std::f64::consts::PI;
        for (d, l) in [(1.1, 4.0), (0.7, 3.5)] {
            let u = Vector3::new(-0.2, 0.9, 0.4).normalize();
            let sa = Vector3::new(0.3, 0.4, 0.6);
            let p = packing_at(ShapeKind::Sphere, cell::Cell::cubic(l), vec![sa, sa + u * (d / l)], vec![UnitQuaternion::identity(); 2]);
            let ev = evaluate(&p).unwrap();
            assert_eq!(ev.n_contacts, 1);
            let vol = pi * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
            let a2 = r * r - 0.25 * d * d;
            let c = 0.5 * vol * pi * a2 * d / l.powi(3);
            assert!((ev.tau_max - 0.5 * c).abs() <= 1e-13 * c, "τ_max {} vs {}", ev.tau_max, 0.5 * c);
            assert!(ev.stress_antisym_norm <= 1e-15 * c);
            let depth = vol / (pi * a2);
            assert!((ev.mean_depth - depth).abs() <= 1e-13 * depth, "⟨δ⟩ {} vs {depth}", ev.mean_depth);
        }
    }

    /// The antisymmetric part of σ for an off-axis vertex-into-face pair: a vertex of cube B
    /// pushed a depth d into the top face of cube A at lateral offset (p_x, p_y)
    /// (closed form in geom's tests/overlap/closed_forms.rs: S = (3√3/2) d² e_z,
    /// dV/dθ_A = |S| (p_y, -p_x, 0), dV/dθ_B = 0, V = (√3/2) d³). σ = F ⊗ b / V_c with
    /// b = r_a - r_b, so W = (σ - σᵀ)/2 = (F bᵀ - b Fᵀ) / (2 V_c) has |W|_F = |F × b| / (√2 V_c);
    /// per contact T_a + T_b + b × F = 0 (angular momentum), so
    /// |W|_F = |T_a + T_b| / (√2 V_c): checked against the torques the evaluation returns and
    /// against the closed form (V/2) |S| |p| / (√2 L³).
    #[test]
    fn antisymmetric_stress_of_an_off_axis_vertex_in_a_face() {
        let l = 5.0;
        let diag = Vector3::new(1.0, 1.0, 1.0).normalize();
        let qb = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3) * UnitQuaternion::rotation_between(&diag, &Vector3::z()).unwrap();
        for (d, px, py) in [(0.1, 0.1, -0.07), (0.05, -0.2, 0.15)] {
            let sa = Vector3::new(0.4, 0.5, 0.3);
            let off = Vector3::new(px, py, 0.5 + 0.75f64.sqrt() - d);
            let p = packing_at(ShapeKind::Cube, cell::Cell::cubic(l), vec![sa, sa + off / l], vec![UnitQuaternion::identity(), qb]);
            let ev = evaluate(&p).unwrap();
            assert_eq!(ev.n_contacts, 1);
            let vol = 3f64.sqrt() / 2.0 * d * d * d;
            let area = 1.5 * 3f64.sqrt() * d * d;
            // The closed-form torques (B's vanishes: its cap's net force passes its centroid).
            let ta = -(0.5 * vol) * area * Vector3::new(py, -px, 0.0);
            let (i, j) = (ev.contacts[0].i, ev.contacts[0].j);
            assert_eq!((i, j), (0, 1));
            assert!((ev.torques[0] - ta).norm() <= 1e-12 * ta.norm(), "T_a {} vs {ta}", ev.torques[0]);
            assert!(ev.torques[1].norm() <= 1e-12 * ta.norm(), "T_b {}", ev.torques[1]);
            let vc = l * l * l;
            let from_torques = (ev.torques[0] + ev.torques[1]).norm() / (2f64.sqrt() * vc);
            let closed = 0.5 * vol * area * (px * px + py * py).sqrt() / (2f64.sqrt() * vc);
            assert!(ev.stress_antisym_norm > 0.0);
            assert!((ev.stress_antisym_norm - from_torques).abs() <= 1e-12 * from_torques, "|W| {} vs |T_a + T_b| / (√2 V) {from_torques}", ev.stress_antisym_norm);
            assert!((ev.stress_antisym_norm - closed).abs() <= 1e-12 * closed, "|W| {} vs closed form {closed}", ev.stress_antisym_norm);
        }
    }

    #[test]
    fn bit_identical_for_one_and_two_threads() {
        let p = random_packing(ShapeKind::Octahedral { s: 0.5 }, 64, sheared(4.6, 0.5), 5);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| evaluate(&p).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert!(a.n_contacts > 50);
        assert_eq!(a.energy.to_bits(), b.energy.to_bits());
        for (x, y) in a.forces.iter().zip(&b.forces).chain(a.torques.iter().zip(&b.torques)) {
            assert!(x.iter().zip(y.iter()).all(|(u, v)| u.to_bits() == v.to_bits()));
        }
        assert!(a.stress.iter().zip(b.stress.iter()).all(|(u, v)| u.to_bits() == v.to_bits()));
        assert_eq!(a, b);
    }

    /// The chunked, parallel evaluation is bit for bit the plain serial loop over the pairs
    /// (kernel call, then every sum in pair order), on one and two threads.
    #[test]
    fn parallel_chunks_equal_the_plain_serial_loop_bit_for_bit() {
        let p = random_packing(ShapeKind::Tetrahedron, 48, sheared(4.6, 0.4), 41);
        let pairs = candidate_pairs(&p).unwrap();
        assert!(pairs.len() > 4 * CHUNK);
        let h = p.cell.h();
        let (mut e, mut vir, mut dsum) = (0.0, Matrix3::zeros(), 0.0);
        let mut f = vec![Vector3::zeros(); p.n()];
        let mut t = vec![Vector3::zeros(); p.n()];
        let mut nc = 0;
        for pr in &pairs {
            let (i, j) = (pr.i as usize, pr.j as usize);
            let d = h * pr.fractional_separation(&p.s);
            let ri = h * p.s[i];
            let Some(o) = geom::overlap(&p.shape, &Pose::new(ri, p.q[i]), &p.shape, &Pose::new(ri + d, p.q[j])).unwrap() else { continue };
            nc += 1;
            e += o.energy(p.y, p.vp);
            let fa = o.force_on_a(p.y, p.vp);
            f[i] += fa;
            f[j] -= fa;
            t[i] += o.torque_on_a(p.y, p.vp);
            t[j] += o.torque_on_b(p.y, p.vp);
            vir += fa * (-d).transpose();
            dsum += o.depth();
        }
        assert!(nc > 20);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let ev = pool.install(|| evaluate_pairs(&p, &pairs)).unwrap();
            assert_eq!(ev.n_contacts, nc);
            assert_eq!(ev.energy.to_bits(), e.to_bits());
            assert_eq!(ev.forces, f);
            assert_eq!(ev.torques, t);
            assert_eq!(ev.stress, vir / p.cell.volume());
            assert_eq!(ev.mean_depth.to_bits(), (dsum / nc as f64).to_bits());
        }
    }

    /// Reusing an evaluation's buffers (contacts, forces, per-chunk lists) across packings of different
    /// sizes gives exactly the fresh result, on one and two threads; a bad pair in a late chunk
    /// is still reported.
    #[test]
    fn reused_buffers_give_the_fresh_result() {
        let big = random_packing(ShapeKind::Tetrahedron, 40, sheared(4.2, 0.3), 31);
        let small = random_packing(ShapeKind::Cube, 10, sheared(2.9, 0.5), 32);
        let mut out = Evaluation::default();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for p in [&big, &small, &big] {
                let pairs = candidate_pairs(p).unwrap();
                assert!(pairs.len() > CHUNK || p.n() == 10, "several chunks");
                pool.install(|| out.update_from_pairs(p, &pairs)).unwrap();
                let fresh = evaluate_pairs(p, &pairs).unwrap();
                assert!(fresh.n_contacts > 0);
                assert_eq!(out, fresh);
                assert_eq!(out.energy.to_bits(), fresh.energy.to_bits());
            }
            let mut pairs = candidate_pairs(&big).unwrap();
            let last = pairs.len() - 1;
            pairs[last].j = 99;
            let err = pool.install(|| out.update_from_pairs(&big, &pairs));
            assert!(matches!(err, Err(PackingError::PairIndex { j: 99, .. })), "{err:?}");
        }
    }

    #[test]
    fn given_pair_list_matches_the_own_search_and_rejects_bad_indices() {
        let p = random_packing(ShapeKind::Cube, 12, sheared(3.0, 0.6), 8);
        // A neighbour list with a skin holds extra pairs beyond contact range: same result.
        let wide = cell::pairs_within(&p.cell, &p.s, 2.0 * p.shape.circumradius() + 0.5);
        let (a, b) = (evaluate(&p).unwrap(), evaluate_pairs(&p, &wide).unwrap());
        assert_eq!(a.n_contacts, b.n_contacts);
        assert!((a.energy - b.energy).abs() <= 1e-14 * a.energy);
        let bad = [ImagePair { i: 0, j: 12, shift: [0, 0, 0] }];
        assert!(matches!(evaluate_pairs(&p, &bad), Err(PackingError::PairIndex { .. })));
        let itself = [ImagePair { i: 3, j: 3, shift: [0, 0, 0] }];
        assert!(matches!(evaluate_pairs(&p, &itself), Err(PackingError::SelfPair { i: 3 })));
    }
}
