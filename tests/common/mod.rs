//! What the end-to-end tests of the binary share: the tiny pipeline file and output helpers.
#![allow(dead_code)] // each test crate uses part of it

use std::path::Path;
use std::process::{Command, Output};

/// The tiny study of [`tiny_setup`]: spheres and tetrahedra, N = 20, one seed, variable cell.
pub const TINY_STUDY: &str = r#"name: tiny
description: spheres and tetrahedra, N = 20, down a two-step ladder
shapes:
  - kind: sphere
  - kind: tetrahedron
sizes: [20]
seeds: [1]
cells: [variable]
figures: [fig2b, spheres]
"#;

/// Run the binary in `dir`.
pub fn jamflow(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("jamflow runs")
}

/// A temporary directory with the tiny pipeline (ladder 5e-4, 2e-4, fit over 3 points, Fig. 2b
/// and the spheres figure) and [`TINY_STUDY`].
pub fn tiny_setup() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("studies")).unwrap();
    std::fs::write(
        d.path().join("pipeline.yaml"),
        tiny_pipeline(
            "tiny end-to-end pipeline",
            "  fig2b: \"T against phi_J\"\n",
            "5.0e-4, 2.0e-4",
            3,
        ),
    )
    .unwrap();
    std::fs::write(d.path().join("studies/tiny.yaml"), TINY_STUDY).unwrap();
    d
}

/// A tiny pipeline.yaml (profile `tiny`, studies/tiny.yaml, spheres figure always): `title` is
/// its comment line, `extra_figures` more lines of the `figures:` map (each
/// `  id: "description"\n`), `steps` the ladder pressures below p_jam = 1e-3 and `fit_points`
/// the points of the φ_J fit.
pub fn tiny_pipeline(title: &str, extra_figures: &str, steps: &str, fit_points: u32) -> String {
    format!(
        r#"# {title}
version: 1
cache_dir: cache
reports_dir: reports
default_profile: tiny
studies:
  - studies/tiny.yaml
figures:
{extra_figures}  spheres: "phi_J and Z of spheres"
defaults:
  ladder: {{p_jam: 1.0e-3, steps: [{steps}], fit_points: {fit_points}}}
  protocol:
    phi_init: 0.01
    minimizer: lbfgs
    lbfgs_memory: 10
    preconditioning: true
    tolerances: {{gradient: 1.0e-3, stress: 1.0e-3, energy: 1.0e-15}}
    max_iterations: 5000
    threads: 1
    trace_every: 0
  analysis:
    at: jammed
    theta_ff_deg: 1.0
    rdf_bins: 50
    rdf_r_max: 4.0
    kde_bandwidth_deg: 0.5
    random_baseline: false
profiles:
  tiny:
    description: the test scale
"#
    )
}

/// Exit code, stdout and stderr of a finished command, for assertion messages.
pub fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
