//! Cross-check of overlapping / not overlapping against parry3d-f64's GJK-based intersection
//! test on random pairs. parry decides with tolerances of its own, so pairs within 1e-9 of
//! touching (by the kernel's volume or parry's contact depth) are not compared.

use geom::{overlap, Pose, Shape};
use parry3d_f64::math::{Pose as PPose, Rotation, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::ConvexPolyhedron;

use crate::common::*;

fn hull(s: &Shape) -> ConvexPolyhedron {
    let pts: Vec<Vector> = poly(s).vertices.iter().map(|v| Vector::new(v.x, v.y, v.z)).collect();
    ConvexPolyhedron::from_convex_hull(&pts).expect("hull")
}

fn ppose(p: &Pose) -> PPose {
    let q = p.q.quaternion();
    PPose::from_parts(Vector::new(p.r.x, p.r.y, p.r.z), Rotation::from_xyzw(q.i, q.j, q.k, q.w))
}

#[test]
fn overlapping_agrees_with_parry() {
    let mut r = rng(0xBA);
    let mut compared = 0;
    for (name, a, b) in all_pairs() {
        let (ha, hb) = (hull(&a), hull(&b));
        for _ in 0..500 {
            let (pa, pb) = random_pair(&mut r, &a, &b);
            let o = overlap(&a, &pa, &b, &pb).unwrap();
            let (p1, p2) = (ppose(&pa), ppose(&pb));
            let hit = query::intersection_test(&p1, &ha, &p2, &hb).unwrap().intersecting;
            let dist = query::distance(&p1, &ha, &p2, &hb).unwrap().distance;
            match o {
                Some(o) if o.volume > 1e-9 => {
                    assert!(hit, "{name}: V = {} but parry sees no intersection", o.volume);
                    compared += 1;
                }
                None if dist > 1e-9 => {
                    assert!(!hit, "{name}: disjoint (distance {dist}) but parry intersects");
                    compared += 1;
                }
                None => {
                    // Not separated by more than 1e-9: parry must see (near) contact too.
                    let c = query::contact(&p1, &ha, &p2, &hb, 0.0).unwrap();
                    let depth = c.map_or(0.0, |c| -c.dist);
                    assert!(depth <= 1e-9, "{name}: kernel says V = 0, parry's penetration {depth}");
                }
                Some(_) => {}
            }
        }
    }
    assert!(compared > 10_000);
}
