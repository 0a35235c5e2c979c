//! dV/dr and dV/dθ of both grains against finite differences on random overlapping pairs.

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

