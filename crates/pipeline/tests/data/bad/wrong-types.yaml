name: types
shapes:
  - kind: tetrahedron
sizes: [100, many]
seeds: [1]
cells: [variable, elastic]
ladder:
  p_jam: high
figures: [phi]
