name: sweep-problems
shapes: [{kind: tetrahedron}]
sizes: [10]
seeds: [1]
cells: [variable]
sweep:
  minimizer: [lbfgs, fire]
  lbfgs_memory: [0, 10, 10, 2000]
  stop: [settled, settled]
figures: [phi]
