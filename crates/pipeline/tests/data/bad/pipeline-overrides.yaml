# Profile overrides that the study cannot use (no octahedral shape, no shear schedule, no
# ladder steps) are errors, not silently ignored; so is an override of an unknown study.
version: 1
default_profile: small
studies:
  - ../good/studies/tiny.yaml
  - ../good/studies/tiny-shear.yaml
figures:
  phi: "phi_J"
  order: "T against phi_J"
  shear: "strain under oscillatory shear"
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
      tiny:
        s: [0.3]
        shear: {cycles: 9}
      tiny-shear:
        ladder: {fit_points: 99}
        shear: {steps: 5}
      tinny: {seeds: [1]}
