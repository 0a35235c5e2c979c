name: protocols-cubes
description: "The ladder's stop rule and the force tolerance against each other on the same realizations of cubes (N = 400; the variants at 1e-4 are the realizations of the paper profile's own study): rungs stopped on residuals or once settled, at tolerance 1e-4 and 5e-5 (docs/protocol.md)"
shapes:
  - kind: cube
sizes: [400]
seeds: [1, 2, 3, 4]
cells: [variable]
sweep:
  stop: [settled, residuals]
  gradient_tolerance: [1.0e-4, 5.0e-5]
figures: [speed]
