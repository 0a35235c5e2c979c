# jamflow: the studies that reproduce every figure of the paper, and the profiles that size them.
#
# Units: pressures and stresses in Y (the grains' elastic modulus; compression positive),
# lengths in V_p^(1/3) (grain volume V_p = 1), angles in degrees, *_over_p = ratio to p_ext.
#
# A value's precedence, highest first: the profile's per-study override, the study file, the
# profile's defaults, the defaults below. `jamflow check` validates everything without running.
version: 1
cache_dir: cache
reports_dir: reports
default_profile: quick

studies:
  - studies/tetrahedra.yaml
  - studies/tetrahedra-shear.yaml
  - studies/cubes.yaml
  - studies/cubes-shear.yaml
  - studies/octahedral.yaml
  - studies/spheres.yaml
  - studies/speed.yaml
  - studies/protocols-tetrahedra.yaml
  - studies/protocols-cubes.yaml

# Figure ids studies may feed; every one must be fed in every profile.
figures:
  fig1c: "phi, p_int/p_ext and H against iteration while jamming 1600 tetrahedra at p_ext = 1e-4"
  fig2a: "RDF of hydrostatically jammed tetrahedra"
  fig2b: "translational order T against phi_J, N = 100, 400, 1600, 4 seeds; face-face cluster thumbnails"
  fig3a: "Z_ff against T, fixed against variable cell"
  fig3b: "T against tau_max, fixed against variable cell"
  fig4a: "eps_xy and eps_V against pseudo-time under oscillatory shear, 100 tetrahedra, both cells"
  fig4b: "Lissajous curves eps_xy against Delta tau_xy"
  fig5a: "nematic order S2 against phi_J for cubes, with thumbnails"
  fig5b: "Z_ff against S2 for cubes"
  fig6: "eps_V, Z_ff and S2 against tau_xy/p for 1600 cubes, up to yield and back"
  fig7a: "the octahedral shape family against s"
  fig7b: "phi_J against s, N = 1600, 8 seeds"
  fig8a: "PDF of theta_ff per s"
  fig8b: "Z_ff against s per seed, with cluster thumbnails"
  fig8c: "Z_ff against l_e/l_f and against S2"
  spheres: "validation: phi_J and Z of frictionless spheres against the literature"
  speed: "speed against accuracy: phi_J error against CPU time over minimizers, tolerances, ladder lengths, L-BFGS memories, N"
  failure: "where the methods fail: non-converged minimizations and iteration caps over the same sweep"

defaults:
  ladder:
    p_jam: 1.0e-4                                        # the paper's jamming pressure
    steps: [5.0e-5, 2.0e-5, 1.0e-5, 5.0e-6, 2.0e-6, 1.0e-6]
    fit_points: 4                                        # phi_J from the 4 lowest pressures
  protocol:
    phi_init: 0.001                                      # dilute random start (paper)
    minimizer: lbfgs                                     # preconditioned L-BFGS (paper)
    lbfgs_memory: 120                                    # stored pairs; BENCHMARKS.md "L-BFGS memory"
    preconditioning: true
    tolerances:
      gradient: 1.0e-4                                   # max net grain force / (p_ext V_p^(2/3)), torque alike
      stress: 1.0e-4                                     # max |sigma_int - sigma_ext| / p_ext (and |p_int/p_ext - 1|)
      energy: 1.0e-15                                    # relative change of H per iteration (not used by the engine: it stops on residuals only)
    max_iterations: 200000
    threads: 1                                           # cores one minimization uses
    trace_every: 10                                      # phi, p_int/p_ext, H every 10 iterations
    stop: settled                                        # ladder rungs also stop once phi and <delta> settle (sim::protocol::Settle; jams stop on residuals); BENCHMARKS.md "settled rungs"
  analysis:
    at: jammed                                           # analyze the packing at p_jam
    theta_ff_deg: 1.0                                    # face-face threshold (paper)
    rdf_bins: 300
    rdf_r_max: 4.0                                       # T integrates from R_min to 4 R_min
    kde_bandwidth_deg: 0.25
    random_baseline: true

profiles:
  quick:
    description: "every figure at reduced scale (target: about 15 minutes on 2 cores)"
    defaults:
      ladder: {steps: [5.0e-5, 2.0e-5, 1.0e-5], fit_points: 3}
      # the engine's documented jam criterion (residuals <= 1e-3); measured: 50 tetrahedra jam in ~3 s
      protocol: {max_iterations: 20000, tolerances: {gradient: 1.0e-3, stress: 1.0e-3}}
    studies:
      tetrahedra: {sizes: [50, 100, 200], seeds: [1, 2, 3]}
      tetrahedra-shear: {shear: {steps_per_period: 20, cycles: 2}}
      cubes: {sizes: [50, 100, 200], seeds: [1, 2, 3], seeds_by_size: {}}
      cubes-shear: {sizes: [100], shear: {steps: 20}}
      octahedral: {s: [0.0, 0.25, 0.5, 0.75, 1.0], sizes: [100], seeds: [1, 2]}
      spheres: {sizes: [100, 400], seeds: [1, 2]}
      speed:
        sizes: [50]
        seeds: [1]
        sweep: {minimizer: [lbfgs, fire, cg], gradient_tolerance: [1.0e-2, 1.0e-3], ladder_length: [1, 3], lbfgs_memory: [10, 120, 250]}
      protocols-tetrahedra: {sizes: [50], seeds: [1, 2], sweep: {stop: [settled, residuals], gradient_tolerance: [1.0e-3, 5.0e-4]}}
      protocols-cubes: {sizes: [50], seeds: [1, 2], sweep: {stop: [settled, residuals], gradient_tolerance: [1.0e-3, 5.0e-4]}}
  paper:
    description: "the paper's sizes and seeds; hours on 2 cores, resumable from the cache; published to reports/paper/ (the committed release)"
    reports_dir: reports/paper
  paper-residuals:
    description: "the paper profile with every ladder rung stopped on its residuals alone (the protocol before the settle rule); run it with --target on phi_j tasks to compare the two protocols on the same jams (BENCHMARKS.md, settled rungs)"
    reports_dir: reports/paper-residuals
    defaults:
      protocol: {stop: residuals}
