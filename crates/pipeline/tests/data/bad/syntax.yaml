name: broken
shapes:
  - kind: tetrahedron
seeds: [1]
sizes: [100, 400]]
cells: [variable]
