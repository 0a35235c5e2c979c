name: tiny-shear
description: oscillatory shear of the jammed packings, both cell modes
shapes: [{kind: tetrahedron}]
sizes: [8]
seeds: [1]
cells: [variable, fixed]
ladder: {steps: []}
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-3
    period: 1.0
    steps_per_period: 4
    cycles: 2
figures: [shear]
