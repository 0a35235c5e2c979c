# Counts past the documented maxima, and values the engine would refuse only at run time.
name: limits
shapes: [{kind: tetrahedron}]
sizes: [100000000000, 8]
seeds: [1]
cells: [variable]
ladder: {p_jam: 0, steps: [5.0e-5]}
protocol: {phi_init: 0.7, threads: 100000}
analysis: {rdf_bins: 2000000}
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-3
    period: 1.0
    steps_per_period: 3
    cycles: 100000000
  - name: ramp
    kind: ramp
    max_over_p: 0.05
    steps: 1000000
figures: [shear]
