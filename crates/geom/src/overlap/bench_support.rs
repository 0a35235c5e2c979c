//! Timing the overlap kernel without criterion (for `jamflow bench overlap`).
//!
//! [`sample_pairs`] draws a fixed, seeded set of pose pairs of a shape pair in three classes,
//! and [`time_pairs`] reports nanoseconds per [`overlap`] call on each class, one thread:
//!
//! - `overlapping`: V_ab > 0, B's centroid uniform (in volume) in the ball of radius
//!   R_A + R_B about A's (circumradii), uniformly random orientations;
//! - `contact`: overlapping with depth δ = V/|S| below 1 % of the circumradius sum: the
//!   shallow overlaps of a packing near jamming;
//! - `rejected`: bounding spheres overlap (|r_B - r_A| < R_A + R_B) but V_ab = 0: the pairs
//!   a neighbour list hands to the kernel that it must reject.
//!
//! ```no_run
//! # use geom::{Shape, ShapeKind};
//! let cube = Shape::new(ShapeKind::Cube).unwrap();
//! let t = geom::overlap::bench_support::time_pairs(&cube, &cube, 1000, 7, 0.2).unwrap();
//! println!("{:.0} ns per overlapping pair, {:.0} ns per rejection", t.overlapping_ns, t.rejected_ns);
//! ```

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::overlap;
use crate::{GeomError, Pose, Shape};

/// Seeded pose pairs of one shape pair, by class (see the module doc). Poses in the lab frame,
/// A's centroid at the origin.
#[derive(Clone, Debug, Default)]
pub struct PairSample {
    /// V_ab > 0.
    pub overlapping: Vec<(Pose, Pose)>,
    /// V_ab > 0 and δ < 0.01 (R_A + R_B).
    pub contact: Vec<(Pose, Pose)>,
    /// Bounding spheres overlap, V_ab = 0.
    pub rejected: Vec<(Pose, Pose)>,
}

/// Nanoseconds per [`overlap`] call (wall clock, one thread, the best of several passes over
/// the sample, so that other load on the machine inflates it as little as possible).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTiming {
    /// ns per call on overlapping pairs (volume and all gradients).
    pub overlapping_ns: f64,
    /// ns per call on shallow contacts.
    pub contact_ns: f64,
    /// ns per call on rejected pairs.
    pub rejected_ns: f64,
    /// Pairs per class in the sample.
    pub pairs: usize,
}

/// SplitMix64: a tiny deterministic generator, so that timing needs no RNG dependency.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform random rotation (Shoemake).
    fn rotation(&mut self) -> UnitQuaternion<f64> {
        let (u1, u2, u3) = (self.unit(), self.unit(), self.unit());
        let tau = std::f64::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        UnitQuaternion::new_normalize(Quaternion::new(
            b * (tau * u3).cos(),
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
        ))
    }
    /// Uniform in the unit ball.
    fn in_ball(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(2.0 * self.unit() - 1.0, 2.0 * self.unit() - 1.0, 2.0 * self.unit() - 1.0);
            if v.norm_squared() <= 1.0 {
                return v;
            }
        }
    }
}

/// Draw `n` pose pairs per class for shapes `a`, `b` from `seed` (deterministic). Stops trying
/// after 10^4 n draws, so a class that is (nearly) impossible for this pair comes back short.
pub fn sample_pairs(a: &Shape, b: &Shape, n: usize, seed: u64) -> Result<PairSample, GeomError> {
    let mut g = SplitMix(seed);
    let reach = a.circumradius() + b.circumradius();
    let mut s = PairSample::default();
    let mut tries = 0usize;
    while (s.overlapping.len() < n || s.contact.len() < n || s.rejected.len() < n) && tries < 10_000 * n.max(1) {
        tries += 1;
        let pa = Pose::new(Vector3::zeros(), g.rotation());
        let pb = Pose::new(reach * g.in_ball(), g.rotation());
        match overlap(a, &pa, b, &pb)? {
            Some(o) => {
                if s.overlapping.len() < n {
                    s.overlapping.push((pa, pb));
                }
                if o.depth() < 0.01 * reach && s.contact.len() < n {
                    s.contact.push((pa, pb));
                }
            }
            None => {
                if s.rejected.len() < n {
                    s.rejected.push((pa, pb));
                }
            }
        }
    }
    Ok(s)
}

/// Pairs per timed chunk: short enough (~10-100 µs) that most chunks run without being
/// preempted on a shared machine.
const CHUNK: usize = 32;

/// ns per call of [`overlap`] over `pairs`. The list is cut into chunks of 32 pairs; each
/// chunk is timed repeatedly (wall clock) and its fastest run kept, then the chunk minima are
/// summed: interference from other processes only ever adds time, so the minimum of many short
/// runs estimates the undisturbed cost. Rounds repeat for at least `seconds` (and at least 3).
/// NaN for an empty list.
pub fn time_list(a: &Shape, b: &Shape, pairs: &[(Pose, Pose)], seconds: f64) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    let chunks: Vec<&[(Pose, Pose)]> = pairs.chunks(CHUNK).collect();
    let mut best = vec![f64::INFINITY; chunks.len()];
    let start = Instant::now();
    let mut rounds = 0;
    while rounds < 3 || start.elapsed().as_secs_f64() < seconds {
        rounds += 1;
        for (c, chunk) in chunks.iter().enumerate() {
            let t0 = Instant::now();
            for (pa, pb) in *chunk {
                let _ = black_box(overlap(black_box(a), black_box(pa), black_box(b), black_box(pb)));
            }
            best[c] = best[c].min(t0.elapsed().as_nanos() as f64);
        }
    }
    best.iter().sum::<f64>() / pairs.len() as f64
}

/// Time the kernel on shapes `a`, `b`: `n` seeded pairs per class, each class timed for at
/// least `seconds_per_class` seconds. See [`PairTiming`].
pub fn time_pairs(a: &Shape, b: &Shape, n: usize, seed: u64, seconds_per_class: f64) -> Result<PairTiming, GeomError> {
    let s = sample_pairs(a, b, n, seed)?;
    Ok(PairTiming {
        overlapping_ns: time_list(a, b, &s.overlapping, seconds_per_class),
        contact_ns: time_list(a, b, &s.contact, seconds_per_class),
        rejected_ns: time_list(a, b, &s.rejected, seconds_per_class),
        pairs: n,
    })
}
