version: 2
default_profile: nope
studies:
  - ../good/studies/tiny.yaml
  - ../good/studies/tiny.yaml
  - no-such-study.yaml
figures:
  phi: "phi_J"
  Bad-Id: "not a valid id"
profiles:
  small:
    studies:
      tinny: {seeds: [1]}
