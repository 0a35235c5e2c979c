name: spheres
description: "Frictionless spheres: the cheap validation scene with an analytic lens volume (phi_J near 0.64, Z near 6)"
shapes:
  - kind: sphere
sizes: [100, 400, 1600]
seeds: [1, 2, 3, 4]
cells: [variable, fixed]
figures: [spheres]
