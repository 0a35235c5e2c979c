name: tiny
description: two tetrahedron realizations down a two-step ladder
shapes:
  - kind: tetrahedron
sizes: [8]
seeds: [1, 2]
cells: [variable]
figures: [phi, order]
