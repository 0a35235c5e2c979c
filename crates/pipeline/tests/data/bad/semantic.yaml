name: Bad Name
shapes:
  - kind: tetrahedron
    s: [0.5]
  - kind: octahedral
    s: [0.0, 1.5, 0.0]
sizes: [100, 0, 100]
seeds: [1, 2]
seeds_by_size: {400: [1]}
cells: [variable]
ladder:
  p_jam: 1.0e-4
  steps: [5.0e-5, 6.0e-5, -1.0e-6]
  fit_points: 7
protocol:
  phi_init: 1.5
  lbfgs_memory: 5000
  tolerances: {gradient: 0.0}
analysis: {theta_ff_deg: 120}
figures: [phi, fig99]
