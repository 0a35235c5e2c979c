name: cubes-shear
description: "Ramped shear stress on 1600 jammed cubes, up to yield and back from there (Sec. III.B; Fig. 6)"
shapes:
  - kind: cube
sizes: [1600]
seeds: [1]
cells: [variable]
ladder:
  steps: []
shear:
  - name: ramp
    kind: ramp
    max_over_p: 0.05     # beyond the paper's yield at tau_xy / p ~ 0.035
    steps: 50            # minimizations up, stopping at the first unstable step (yield); as many back down
figures: [fig6]
