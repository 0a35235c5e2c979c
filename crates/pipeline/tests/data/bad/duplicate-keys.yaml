# Keys given twice: each is reported at the repeat.
name: dups
shapes: [{kind: tetrahedron}]
sizes: [8]
seeds: [1]
seeds_by_size: {8: [1], 8: [2]}
cells: [variable]
figures: [phi]
sizes: [9]
