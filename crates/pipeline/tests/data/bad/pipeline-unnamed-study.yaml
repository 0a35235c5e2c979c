# A study that fails to load (a directory, no name) may be the one a profile overrides: no
# "unknown study" error follows.
version: 1
default_profile: small
studies:
  - ../good/studies
  - no-name.yaml
figures:
  phi: "phi_J"
defaults:
  ladder: {p_jam: 1.0e-4, steps: [5.0e-5, 2.0e-5], fit_points: 2}
  protocol:
    phi_init: 0.001
    minimizer: lbfgs
    lbfgs_memory: 8
    preconditioning: true
    tolerances: {gradient: 1.0e-10, stress: 1.0e-6, energy: 1.0e-14}
    max_iterations: 1000
    threads: 1
    trace_every: 0
  analysis: {at: jammed, theta_ff_deg: 1.0, rdf_bins: 50, rdf_r_max: 4.0, kde_bandwidth_deg: 0.5, random_baseline: false}
profiles:
  small:
    studies:
      cubes: {seeds: [1]}
