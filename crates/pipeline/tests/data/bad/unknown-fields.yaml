name: typos
shapes:
  - kind: tetrahedron
    colour: red
sizez: [100]
seeds: [1]
cells: [variable]
protocol:
  minimiser: lbfgs
figures: [phi]
