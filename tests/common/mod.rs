//! What the end-to-end tests of the binary share: the tiny pipeline file and output helpers.
#![allow(dead_code)] // each test crate uses part of it

use std::process::Output;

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
    format!("status {:?}\nstdout:\n{}\nstderr:\n{}", o.status.code(), String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}
