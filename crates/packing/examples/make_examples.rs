//! Writes the example packings of `examples/packings/` (deterministic: same files every run).
//!
//! Run: `cargo run --release -p packing --example make_examples`
//!
//! No jamming engine is involved: grains are put on the sites of a lattice (one site per
//! unit of a "site cell", jittered) with uniformly random orientations, one at a time; each
//! grain gets up to `TRIES` draws of jitter and orientation (ChaCha8 seeded by the example's
//! seed) and keeps the first whose largest overlap with the grains already placed (own
//! images included) is at most `vmax`, else the draw with the smallest such overlap. The
//! result overlaps but not absurdly (every overlap below a few percent of V_p, except the
//! thin cell's deliberate own-image overlaps). They are not mechanically equilibrated.

use std::path::PathBuf;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use geom::ShapeKind;
use packing::{CellMode, Packing};

const TRIES: usize = 200;

struct Spec {
    name: &'static str,
    kind: ShapeKind,
    /// Sites along each lattice vector.
    sites: [usize; 3],
    /// Columns: the lattice vectors of one site cell (V_p^(1/3)).
    site_cell: Matrix3<f64>,
    /// Jitter amplitude in site-cell fractional units.
    jitter: f64,
    /// Largest accepted overlap volume of a new grain (V_p).
    vmax: f64,
    seed: u64,
    /// What the example shows.
    note: &'static str,
}

fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    // Shoemake: uniform on SO(3) from three uniforms.
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(Quaternion::new(b * (tau * u3).cos(), a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin()))
}

/// Largest overlap volume of the contacts of grain `k` in `p`.
fn max_overlap_of(p: &Packing, k: usize) -> f64 {
    let ev = packing::evaluate(p).expect("evaluation of a generated packing");
    ev.contacts.iter().filter(|c| c.i == k || c.j == k).map(|c| c.overlap.volume).fold(0.0, f64::max)
}

fn build(spec: &Spec) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let [nx, ny, nz] = spec.sites;
    let mut lattice = spec.site_cell;
    for (k, n) in spec.sites.iter().enumerate() {
        let c = lattice.column(k) * (*n as f64);
        lattice.set_column(k, &c);
    }
    let cell = cell::Cell::from_lattice_vectors(lattice).expect("example lattice");
    let shape = geom::Shape::new(spec.kind).expect("example shape");
    let mut p = Packing::new(shape, cell, vec![Vector3::zeros()], vec![UnitQuaternion::identity()]).unwrap();
    p.s.clear();
    p.q.clear();
    for ix in 0..nx {
        for iy in 0..ny {
            for iz in 0..nz {
                let site = Vector3::new(ix as f64 + 0.5, iy as f64 + 0.5, iz as f64 + 0.5);
                let mut best: Option<(f64, Vector3<f64>, UnitQuaternion<f64>)> = None;
                for _ in 0..TRIES {
                    let j = Vector3::from_fn(|_, _| spec.jitter * (2.0 * rng.random::<f64>() - 1.0));
                    let s = (site + j).component_div(&Vector3::new(nx as f64, ny as f64, nz as f64));
                    let q = random_rotation(&mut rng);
                    p.s.push(s);
                    p.q.push(q);
                    let v = max_overlap_of(&p, p.n() - 1);
                    p.s.pop();
                    p.q.pop();
                    if best.is_none_or(|(bv, _, _)| v < bv) {
                        best = Some((v, s, q));
                    }
                    if v <= spec.vmax {
                        break;
                    }
                }
                let (_, s, q) = best.unwrap();
                p.s.push(s);
                p.q.push(q);
            }
        }
    }
    p.meta.p_ext = 1e-4;
    p.meta.cell_mode = CellMode::Variable;
    p.meta.seed = spec.seed;
    p.meta.code_version = env!("CARGO_PKG_VERSION").to_string();
    p.meta.extras.insert("generator".into(), "packing/examples/make_examples.rs".into());
    p.meta.extras.insert("state".into(), "unrelaxed".into());
    p.meta.extras.insert("note".into(), spec.note.into());
    p
}

fn main() {
    let specs = [
        Spec {
            name: "tetrahedra-27-triclinic",
            kind: ShapeKind::Tetrahedron,
            sites: [3, 3, 3],
            site_cell: Matrix3::new(1.45, 0.4, 0.3, 0.0, 1.4, 0.35, 0.0, 0.0, 1.4),
            jitter: 0.1,
            vmax: 0.03,
            seed: 1,
            note: "27 tetrahedra in a triclinic cell",
        },
        Spec {
            name: "cubes-8-sheared",
            kind: ShapeKind::Cube,
            sites: [2, 2, 2],
            // a2 tilted by 45 degrees towards a1.
            site_cell: Matrix3::new(1.1, 1.1, 0.0, 0.0, 1.1, 0.0, 0.0, 0.0, 1.1),
            jitter: 0.1,
            vmax: 0.03,
            seed: 2,
            note: "8 cubes in a cell sheared by 45 degrees",
        },
        Spec {
            name: "cuboctahedra-27",
            kind: ShapeKind::Octahedral { s: 0.5 },
            sites: [3, 3, 3],
            site_cell: Matrix3::from_diagonal_element(1.2),
            jitter: 0.1,
            vmax: 0.03,
            seed: 3,
            note: "27 octahedral-family grains at s = 0.5 (cuboctahedra), cubic cell",
        },
        Spec {
            name: "spheres-64",
            kind: ShapeKind::Sphere,
            sites: [4, 4, 4],
            site_cell: Matrix3::from_diagonal_element(1.2),
            jitter: 0.02,
            vmax: 0.06,
            seed: 4,
            note: "64 spheres on a jittered simple-cubic lattice, spacing just below the diameter",
        },
        Spec {
            name: "cubes-8-thin",
            kind: ShapeKind::Cube,
            sites: [1, 2, 4],
            // 0.9 < 1 = the smallest width of a unit cube: every grain overlaps its own images
            // along a1, whatever its orientation.
            site_cell: Matrix3::new(0.9, 0.0, 0.0, 0.0, 1.25, 0.0, 0.0, 0.0, 1.25),
            jitter: 0.05,
            vmax: 0.14,
            seed: 5,
            note: "8 cubes in a cell 0.9 wide: each overlaps its own periodic images",
        },
    ];
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/packings");
    std::fs::create_dir_all(&dir).expect("create examples/packings");
    for spec in &specs {
        let p = build(spec);
        let ev = packing::evaluate(&p).unwrap();
        let vmax = ev.contacts.iter().map(|c| c.overlap.volume).fold(0.0, f64::max);
        let own = ev.contacts.iter().filter(|c| c.i == c.j).count();
        let path = dir.join(format!("{}.xyz", spec.name));
        std::fs::write(&path, packing::xyz::to_xyz(&p).unwrap()).expect("write example");
        println!(
            "{:<26} N = {:>2}  phi = {:.4}  contacts = {:>3} (own-image {:>2})  Z = {:.3}  max V_ab = {:.4}  U = {:.4e}  p_int = {:.4e}",
            spec.name,
            p.n(),
            p.phi(),
            ev.n_contacts,
            own,
            ev.z,
            vmax,
            ev.energy,
            ev.p_int
        );
    }
}
