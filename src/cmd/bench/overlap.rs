//! `jamflow bench overlap`: ns per overlap-kernel call per shape pair and class.

use std::time::Instant;

use anyhow::Context;

use geom::overlap::bench_support::{sample_pairs, time_list, PairSample};
use geom::{Shape, ShapeKind};

use super::harness::{Row, Section, Target};
use super::Args;

/// The kernel's speed targets (ns per overlapping pair with gradients, one thread;
/// BENCHMARKS.md, "overlap").
fn overlap_target(label: &str) -> Option<Target> {
    match label {
        "tetra-tetra" => Some(Target::AtMost(500.0)),
        "cube-cube" => Some(Target::AtMost(1500.0)),
        "s0.5-s0.5" => Some(Target::AtMost(4000.0)),
        _ => None,
    }
}

/// The kernel's speed target for rejected pairs (ns).
const REJECTION_TARGET_NS: f64 = 60.0;

fn overlap_pairs() -> anyhow::Result<Vec<(&'static str, Shape, Shape)>> {
    let oct = |s: f64| Shape::new(ShapeKind::Octahedral { s });
    Ok(vec![
        ("tetra-tetra", Shape::new(ShapeKind::Tetrahedron)?, Shape::new(ShapeKind::Tetrahedron)?),
        ("cube-cube", Shape::new(ShapeKind::Cube)?, Shape::new(ShapeKind::Cube)?),
        ("s0.5-s0.5", oct(0.5)?, oct(0.5)?),
        ("s0-s0", oct(0.0)?, oct(0.0)?),
        ("s0.25-s0.25", oct(0.25)?, oct(0.25)?),
        ("s0.75-s0.75", oct(0.75)?, oct(0.75)?),
        ("sphere-sphere", Shape::new(ShapeKind::Sphere)?, Shape::new(ShapeKind::Sphere)?),
        ("tetra-cube", Shape::new(ShapeKind::Tetrahedron)?, Shape::new(ShapeKind::Cube)?),
    ])
}

pub(super) fn bench_overlap(a: &Args) -> anyhow::Result<Section> {
    let t0 = Instant::now();
    let pairs = overlap_pairs()?;
    let samples: Vec<PairSample> = pairs
        .iter()
        .map(|(_, sa, sb)| sample_pairs(sa, sb, a.pairs, a.seed))
        .collect::<Result<_, _>>()
        .context("sampling pose pairs")?;
    // times[pair][class] over repeats; classes: overlapping, contact, rejected.
    let mut times = vec![[Vec::new(), Vec::new(), Vec::new()]; pairs.len()];
    for _ in 0..a.repeats {
        for (k, ((_, sa, sb), s)) in pairs.iter().zip(&samples).enumerate() {
            for (c, list) in [&s.overlapping, &s.contact, &s.rejected].into_iter().enumerate() {
                times[k][c].push(time_list(sa, sb, list, a.seconds));
            }
        }
    }
    let mut rows = Vec::new();
    for (k, (label, _, _)) in pairs.iter().enumerate() {
        let s = &samples[k];
        let mut overlapping_row = Row::new(*label, "overlapping", &times[k][0], "ns")
            .note(format!("{} pairs", s.overlapping.len()));
        if let Some(t) = overlap_target(label) {
            overlapping_row = overlapping_row.target(t);
        }
        rows.push(overlapping_row);
        rows.push(
            Row::new(*label, "contact (δ < 1% reach)", &times[k][1], "ns")
                .note(format!("{} pairs", s.contact.len())),
        );
        rows.push(
            Row::new(*label, "rejected", &times[k][2], "ns")
                .target(Target::AtMost(REJECTION_TARGET_NS))
                .note(if s.rejected.is_empty() && label.starts_with("sphere") {
                    "none: a sphere is its own bounding sphere".to_string()
                } else {
                    format!("{} pairs", s.rejected.len())
                }),
        );
    }
    Ok(Section {
        name: "overlap",
        notes: vec![
            format!(
                "geom::overlap::bench_support: {} seeded pose pairs per class (seed {}), one thread; each sample is \
                 the per-chunk minimum over >= {} s of passes (bench_support::time_list); median over {} repeats, shape pairs interleaved",
                a.pairs, a.seed, a.seconds, a.repeats
            ),
            "overlapping: V > 0 with B's centroid uniform in the ball of radius R_A + R_B; contact: its shallow subset \
             (depth < 1% of R_A + R_B); rejected: bounding spheres overlap, V = 0. sN = octahedral family s = N"
                .into(),
        ],
        rows,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}
