name: shear-problems
shapes: [{kind: cube}]
sizes: [10]
seeds: [1]
cells: [variable]
ladder: {steps: []}
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-3
    max_over_p: 0.05
    steps_per_period: 1
    cycles: 2
  - name: osc
    kind: ramp
    cycles: 3
    steps: 0
figures: [shear]
