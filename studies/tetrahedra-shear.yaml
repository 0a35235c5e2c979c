name: tetrahedra-shear
description: "Oscillatory shear-stress perturbation of 100 jammed tetrahedra, variable and fixed cell (Sec. III.A.2; Fig. 4)"
shapes:
  - kind: tetrahedron
sizes: [100]
seeds: [1]
cells: [variable, fixed]
ladder:
  steps: []            # shear starts from the jammed packing at p_jam; no ladder
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-3   # the fixed cell yields near Delta tau_xy / p = 5e-4 (paper); measured here (seed 1, this schedule): neither cell yields, strain jumps <= 0.05 (shear_summary)
    period: 1.0                # pseudo-time units
    steps_per_period: 40
    cycles: 3
figures: [fig4a, fig4b]
