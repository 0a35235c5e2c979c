name: octahedral
description: "The octahedral shape family over s: octahedron (0) to cube (1) (Sec. III.C; Figs. 7, 8)"
shapes:
  - kind: octahedral
    s: [0.0, 0.25, 0.5, 0.625, 0.75, 0.875, 1.0]
sizes: [1600]
seeds: [1, 2, 3, 4, 5, 6, 7, 8]
cells: [variable]
figures: [fig7a, fig7b, fig8a, fig8b, fig8c]
