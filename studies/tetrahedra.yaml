name: tetrahedra
description: "Regular tetrahedra jammed hydrostatically in variable and fixed cells (Sec. III.A; Figs. 1c, 2, 3)"
shapes:
  - kind: tetrahedron
sizes: [100, 400, 1600]
seeds: [1, 2, 3, 4]
cells: [variable, fixed]
figures: [fig1c, fig2a, fig2b, fig3a, fig3b]
