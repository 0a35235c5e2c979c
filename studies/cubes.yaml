name: cubes
description: "Cubes jammed hydrostatically in a variable cell (Sec. III.B; Fig. 5)"
shapes:
  - kind: cube
sizes: [100, 400, 1600]
seeds: [1, 2, 3, 4]
seeds_by_size:
  1600: [1, 2, 3, 4, 5, 6, 7, 8]   # "six of eight 1600-cube realizations"
cells: [variable]
figures: [fig5a, fig5b]
