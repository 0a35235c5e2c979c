//! dV/dr and dV/dθ of both grains against finite differences on random overlapping pairs.

use geom::{overlap, Overlap, Pose, Shape, ShapeKind};
use nalgebra::{Unit, UnitQuaternion};
use rand::RngExt;

use crate::common::*;

/// Relative tolerance of the gradient check (|fd - exact| <= REL |exact| + ABS): the exact
/// gradients are derivatives of the computed V, the FD reference is Richardson-combined
/// (truncation O(h⁴)), so the residual is rounding, ~ ε V / h ≈ 1e-12 relative.
const REL: f64 = 1e-6;
/// Absolute floor for tiny overlaps (gradients ~ V^(2/3) below 1e-8).
const ABS: f64 = 1e-10;
const PAIRS: usize = 1000;

#[test]
fn gradients_match_finite_differences_for_every_shape_pair() {
    let mut r = rng(0xFD);
    let mut failures = Vec::new();
    for (name, a, b) in all_pairs() {
        let mut worst = 0.0f64;
        for n in 0..PAIRS {
            let (pa, pb, o) = random_overlapping(&mut r, &a, &b);
            // Step below the overlap's thickness (so I cannot vanish inside the stencil) and
            // below the combinatorial cell of nearly parallel faces (~ tilt · L). 1e-5 keeps a
            // combinatorial change inside the stencil rare and harmless (its error ~ h²), while
            // rounding stays ~ ε V / h ~ 1e-11.
            let tilt = min_face_tilt(&a, &pa, &b, &pb, &o);
            let h = 1e-5f64.min(0.02 * o.depth()).min(0.01 * tilt);
            let fd = fd_gradients(&a, &pa, &b, &pb, h);
            let ex = analytic(&o);
            for k in 0..4 {
                let err = (fd[k] - ex[k]).norm();
                let lim = REL * ex[k].norm() + ABS;
                worst = worst.max(err / lim);
                if err > lim {
                    failures.push(format!(
                        "{name} #{n} grad {k}: exact {:?} fd {:?} err {err:.3e} V {:.3e} h {h:.1e} tilt {tilt:.1e}\n  pa {:?}\n  pb {:?}",
                        ex[k], fd[k], o.volume, pa, pb
                    ));
                }
            }
        }
        eprintln!("{name}: worst error / tolerance {worst:.3e}");
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures[..failures.len().min(10)].join("\n"));
}

#[test]
fn sphere_gradients_match_finite_differences() {
    let mut r = rng(0x5F);
    let s = sphere();
    for _ in 0..PAIRS {
        let (pa, pb, o) = random_overlapping(&mut r, &s, &s);
        // V depends on |r_B - r_A|: a kink at coincident centres, so h stays below the distance.
        let h = 1e-5f64.min(0.02 * o.depth()).min(0.1 * (pb.r - pa.r).norm());
        let fd = fd_gradients(&s, &pa, &s, &pb, h);
        let ex = analytic(&o);
        for k in 0..4 {
            let err = (fd[k] - ex[k]).norm();
            assert!(err <= REL * ex[k].norm() + ABS, "grad {k}: {:?} vs {:?}", ex[k], fd[k]);
        }
    }
}

/// Tilts of the facing faces in [`gradients_match_finite_differences_for_nearly_parallel_facing_faces`]:
/// all below `OverlapTol::near_parallel` (1e-2), so the two faces are split by the shared plane.
const NEAR_PARALLEL_TILTS: [f64; 5] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7];

/// Rounding floor of the near-parallel check, in units of V: the FD reference's error is at
/// most ~1.9 σ_V / h, σ_V the rounding noise of the computed V (coordinates ~ 3, I's surface
/// ~ 1: observed σ_V <= 6e-16). 1e-14 / h is 1.3e-9 at tilt 1e-3 and 1.1e-5 at tilt 1e-7.
const ROUND: f64 = 1e-14;

/// Round to a multiple of 2^-32: poses on that grid make the stencil's shifted centroids
/// r ± h, r ± h/2 (h a power of two >= 2^-31) exact, so the steps carry no rounding.
fn on_grid(v: V3) -> V3 {
    let g = 2f64.powi(32);
    v.map(|x| (x * g).round() / g)
}

/// Face f of A against the same face of B, B turned by π about the in-face axis from the
/// face's centroid to its first vertex (the face maps onto itself, reversed: faces flush, as
/// in a jammed face-face contact), then twisted about the normal (half the cases), tilted by
/// `tilt` about a random in-face axis and shifted laterally by 0.02-0.04 and 0.06-0.09 along
/// the face's first edge and the in-face normal to it (so parallel side faces stay >= 0.014
/// apart and their crossing lines far outside I). Depth at B's face centre: 0.003-0.02
/// (pressed; within the 3 near_parallel L reach of the shared split) or `tilt` × (-0.15..0.15)
/// (the faces cross inside the contact: I is a thin wedge split along the ill-conditioned line;
/// drawn again until [`crossing_line_clear`]).
fn facing_pair(r: &mut rand_chacha::ChaCha8Rng, s: &Shape, f: usize, tilt: f64, crossing: bool) -> (Pose, Pose, Overlap) {
    let p = poly(s);
    let (nf, d) = (p.planes[f].n, p.planes[f].d);
    let verts: Vec<V3> = p.faces[f].iter().map(|&v| p.vertices[v]).collect();
    let c = verts.iter().sum::<V3>() / verts.len() as f64;
    let flip = UnitQuaternion::from_axis_angle(&Unit::new_normalize(verts[0] - c), std::f64::consts::PI);
    let e1 = (verts[1] - verts[0]).normalize();
    let e2 = nf.cross(&e1);
    loop {
        let qa = random_rotation(r);
        let na = qa * nf;
        let twist = if r.random::<f64>() < 0.5 { 0.0 } else { r.random_range(0.0..std::f64::consts::TAU) };
        let w = random_unit(r);
        let w = Unit::new_normalize(w - na * na.dot(&w));
        let qb = UnitQuaternion::from_axis_angle(&w, tilt) * UnitQuaternion::from_axis_angle(&Unit::new_unchecked(na), twist) * qa * flip;
        let sign = |r: &mut rand_chacha::ChaCha8Rng| if r.random::<bool>() { 1.0 } else { -1.0 };
        let lateral = qa * (sign(r) * r.random_range(0.02..0.04) * e1 + sign(r) * r.random_range(0.06..0.09) * e2);
        let depth = if crossing { tilt * r.random_range(-0.15..0.15) } else { r.random_range(0.003..0.02) };
        let ra = on_grid(V3::new(r.random_range(-2.0..2.0), r.random_range(-2.0..2.0), r.random_range(-2.0..2.0)));
        let rb = on_grid(ra + (2.0 * d - depth) * na + lateral);
        let (pa, pb) = (Pose::new(ra, qa), Pose::new(rb, qb));
        if crossing && !crossing_line_clear(&verts, &pa, &pb, d, nf, e1, e2) {
            continue;
        }
        if let Some(o) = overlap(s, &pa, s, &pb).unwrap() {
            return (pa, pb, o);
        }
    }
}

/// Whether the line where the facing faces (face `verts` of A and the same face of B) cross
/// passes through their common area and stays >= 0.03 from its corners. The stencil moves
/// that line by up to h / tilt = 0.01; passing a corner makes V''' jump by ~ 1 / tilt², so a
/// corner inside the stencil costs the central difference O((h / tilt)²) ~ 1e-4 relative (seen
/// on the s = 0.5 shape's small faces), far above the rounding this test resolves. Works in
/// A's face plane (origin its centre, axes e1, e2 in A's body frame): the common area is A's
/// face polygon clipped by B's projected onto that plane (exact enough: I is ~tilt thin), and
/// the thickness of I at a point p of the plane is the linear τ(p) (> 0 where B's face lies
/// below A's), so a corner's distance to the line is |τ| / |∇τ|.
fn crossing_line_clear(verts: &[V3], pa: &Pose, pb: &Pose, d: f64, nf: V3, e1: V3, e2: V3) -> bool {
    let (na, u1, u2) = (pa.q * nf, pa.q * e1, pa.q * e2);
    let o = pa.r + d * na;
    let flat = |x: V3| [(x - o).dot(&u1), (x - o).dot(&u2)];
    let face_a: Vec<[f64; 2]> = verts.iter().map(|v| flat(pa.r + pa.q * v)).collect();
    let mut face_b: Vec<[f64; 2]> = verts.iter().map(|v| flat(pb.r + pb.q * v)).collect();
    // B's face is seen from its back: reverse it so both polygons run counter-clockwise.
    face_b.reverse();
    let mut poly2 = face_a;
    for k in 0..face_b.len() {
        let (p, q) = (face_b[k], face_b[(k + 1) % face_b.len()]);
        let side = |x: &[f64; 2]| (q[0] - p[0]) * (x[1] - p[1]) - (q[1] - p[1]) * (x[0] - p[0]);
        let mut out = Vec::new();
        for m in 0..poly2.len() {
            let (x, y) = (poly2[m], poly2[(m + 1) % poly2.len()]);
            let (sx, sy) = (side(&x), side(&y));
            if sx >= 0.0 {
                out.push(x);
            }
            if (sx >= 0.0) != (sy >= 0.0) {
                let t = sx / (sx - sy);
                out.push([x[0] + t * (y[0] - x[0]), x[1] + t * (y[1] - x[1])]);
            }
        }
        poly2 = out;
    }
    // τ(p) = n_B·(X(p) - x_B) / (n_B·n_A), X(p) = o + p_1 u1 + p_2 u2, x_B on B's face plane.
    let nb = pb.q * nf;
    let xb = pb.r + pb.q * verts[0];
    let den = nb.dot(&na);
    let tau = |p: &[f64; 2]| nb.dot(&(o + p[0] * u1 + p[1] * u2 - xb)) / den;
    let grad = (nb.dot(&u1).powi(2) + nb.dot(&u2).powi(2)).sqrt() / den.abs();
    let taus: Vec<f64> = poly2.iter().map(tau).collect();
    poly2.len() >= 3 && taus.iter().any(|&t| t > 0.0) && taus.iter().any(|&t| t < 0.0) && taus.iter().all(|t| t.abs() >= 0.03 * grad)
}

/// dV/dr and dV/dθ of both grains against finite differences for face-to-face contacts whose
/// faces are tilted by 1e-3 ... 1e-7 rad (jammed face-face contacts; random poses almost never
/// tilt below 1e-2, so the test above hardly reaches the shared-plane split). Tetrahedra,
/// cubes and the s = 0.5 octahedral shape (every face, square and triangular), pressed and
/// crossing faces, 4 cases per face and at least 32 per shape and tilt. The reference is
/// `fd_gradients` (Richardson-combined central differences) with h = the power of two
/// <= min(1e-5, 0.01 tilt): a step moves the facing faces' crossing line by at most ~0.01 of
/// the face (h / tilt), and crossing cases keep that line >= 0.03 from the corners of the
/// faces' common area, so V stays smooth inside the stencil (truncation O(h⁴)); I's thickness
/// (>= ~0.1 tilt crossing, >= 0.003 pressed) is >= 10 h, so I cannot vanish inside it; the
/// steps are exact (centroids on a 2^-32 grid). The exact gradients differentiate the
/// computed V, so what is left is the reference's rounding, err · h ≈ 1.9 σ_V whatever the
/// tilt (measured: err · h <= 1.2e-15). fd.rs's REL |grad| + ABS alone therefore fails from
/// tilt 1e-6 on for rounding alone (20-40x at tilt 1e-7, err ∝ 1/h), so the tolerance adds
/// the rounding floor [`ROUND`] / h (worst error / tolerance seen: 6e-3 at tilt 1e-3, where
/// REL dominates; 0.14 at tilt 1e-7).
#[test]
fn gradients_match_finite_differences_for_nearly_parallel_facing_faces() {
    let mut r = rng(0xFACE);
    let mut failures = Vec::new();
    for (name, kind) in [("tetra", ShapeKind::Tetrahedron), ("cube", ShapeKind::Cube), ("oct0.5", ShapeKind::Octahedral { s: 0.5 })] {
        let s = Shape::new(kind).unwrap();
        let nfaces = poly(&s).planes.len();
        for &tilt in &NEAR_PARALLEL_TILTS {
            let mut worst = 0.0f64;
            for n in 0..4 * nfaces.max(8) {
                let (f, crossing) = (n / 2 % nfaces, n % 2 == 1);
                let (pa, pb, o) = facing_pair(&mut r, &s, f, tilt, crossing);
                // The facing faces bound I (and are the near-parallel pair).
                assert!(o.faces_a & o.faces_b & (1 << f) != 0, "{name} face {f} tilt {tilt:e}: faces {:b} {:b}", o.faces_a, o.faces_b);
                let h = 2f64.powi(1e-5f64.min(0.01 * tilt).log2().floor() as i32);
                let fd = fd_gradients(&s, &pa, &s, &pb, h);
                let ex = analytic(&o);
                for k in 0..4 {
                    let err = (fd[k] - ex[k]).norm();
                    let lim = REL * ex[k].norm() + ABS + ROUND / h;
                    worst = worst.max(err / lim);
                    if err > lim {
                        failures.push(format!(
                            "{name} face {f} tilt {tilt:e} crossing {crossing} grad {k}: exact {:?} fd {:?} err {err:.3e} V {:.3e} h {h:.1e}\n  pa {:?}\n  pb {:?}",
                            ex[k], fd[k], o.volume, pa, pb
                        ));
                    }
                }
            }
            eprintln!("{name} tilt {tilt:e}: worst error / tolerance {worst:.3e}");
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures[..failures.len().min(10)].join("\n"));
}
