# N too small for the jam's dilute initial cell at this phi_init (the engine's rule).
name: dilute
shapes:
  - kind: cube
  - kind: tetrahedron
  - kind: octahedral
    s: [0.5]
sizes: [12, 400]
seeds: [1]
cells: [variable]
protocol: {phi_init: 0.3}
figures: [phi]
