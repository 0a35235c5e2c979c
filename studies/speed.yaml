name: speed
description: "Speed against accuracy: phi_J and its error against CPU time over minimizers, tolerances, ladder lengths and L-BFGS memories"
shapes:
  - kind: tetrahedron
sizes: [100, 400]
seeds: [1, 2]
cells: [variable]
sweep:
  minimizer: [lbfgs, fire, cg]
  gradient_tolerance: [1.0e-3, 1.0e-4, 1.0e-5]   # force residual over p_ext d^2 (the engine stops on residuals)
  ladder_length: [2, 4, 6]     # the first k steps of the ladder
  lbfgs_memory: [10, 120, 250] # stored pairs (L-BFGS variants only); BENCHMARKS.md "L-BFGS memory"
figures: [speed, failure]
# Each minimization's budget: FIRE and CG reach it at N = 400 without converging (docs/methods.md),
# and 200 000 iterations of a method that fails would cost more CPU than every other study of the
# paper profile together; at 20 000 the failure figure still shows which methods and settings fail.
protocol:
  max_iterations: 20000
