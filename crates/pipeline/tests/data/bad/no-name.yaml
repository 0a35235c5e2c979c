# A complete study but for its name.
shapes: [{kind: tetrahedron}]
sizes: [8]
seeds: [1]
cells: [variable]
figures: [phi]
