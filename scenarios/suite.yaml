# The ablation suite of `cosim ablate scenarios/suite.yaml`: the paper's straight nominal
# task, its corner initial conditions, and the adverse-surface / V2X scenarios (an insider last).
scenarios:
  - paper/nominal.yaml
  - corner_ics.yaml
  - wet_curve.yaml
  - icy_curve.yaml
  - rain_onset.yaml
  - blackout.yaml
  - spoofed.yaml
  - insider.yaml
