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
  - insider_alone.yaml
  # the stress maps' discriminating cases (scenarios/stress/README.md), written by the selection rule of
  # scenarios/stress/stress_report.py: tier 1 (holdable with a 20 % margin, a variant fails) first, then
  # tier 2 (0.8 < rho <= 1, the variants disagree)
  - stress/suite/stress_speed_mu_high-linear-plain-p14.yaml
  - stress/suite/stress_speed_mu_high-linear-adapted-p14.yaml
  - stress/suite/stress_speed_mu_high-nonlinear-plain-p14.yaml
  - stress/suite/stress_speed_mu_high-nonlinear-adapted-p14.yaml
  - stress/suite/stress_speed_mu-linear-plain-p19.yaml
  - stress/suite/stress_speed_mu-linear-adapted-p19.yaml
  - stress/suite/stress_near-speed_mu_high-linear-plain-p5.yaml
  - stress/suite/stress_near-speed_mu_high-linear-adapted-p5.yaml
  - stress/suite/stress_near-speed_mu_high-nonlinear-plain-p12.yaml
  - stress/suite/stress_near-speed_mu_high-nonlinear-adapted-p12.yaml
  - stress/suite/stress_near-speed_mu-linear-plain-p24.yaml
  - stress/suite/stress_near-speed_mu-linear-adapted-p24.yaml
  - stress/suite/stress_near-speed_mu-nonlinear-plain-p24.yaml
  - stress/suite/stress_near-speed_mu-nonlinear-adapted-p24.yaml
