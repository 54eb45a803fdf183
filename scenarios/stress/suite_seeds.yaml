# The suite's stress cases (scenarios/stress/suite/, picked by the selection rule) over SAC seeds 0-4:
# every scheduler against fixed λ, paired on the seed, with 95 % intervals (cosim batch's report).
# Run: cosim batch scenarios/stress/suite_seeds.yaml --out runs/stress/suite_seeds --workers 1
name: suite_seeds
seed: 0
scenarios: [suite/stress_speed_mu_high-linear-plain-p14.yaml, suite/stress_speed_mu_high-linear-adapted-p14.yaml,
            suite/stress_speed_mu_high-nonlinear-plain-p14.yaml, suite/stress_speed_mu_high-nonlinear-adapted-p14.yaml,
            suite/stress_speed_mu-linear-plain-p19.yaml, suite/stress_speed_mu-linear-adapted-p19.yaml,
            suite/stress_near-speed_mu_high-linear-plain-p5.yaml, suite/stress_near-speed_mu_high-linear-adapted-p5.yaml,
            suite/stress_near-speed_mu_high-nonlinear-plain-p12.yaml, suite/stress_near-speed_mu_high-nonlinear-adapted-p12.yaml,
            suite/stress_near-speed_mu-linear-plain-p24.yaml, suite/stress_near-speed_mu-linear-adapted-p24.yaml,
            suite/stress_near-speed_mu-nonlinear-plain-p24.yaml, suite/stress_near-speed_mu-nonlinear-adapted-p24.yaml]
variants:
  hybrid/fixed: {controller.kind: hybrid, scheduler.kind: fixed}
  hybrid/state: {controller.kind: hybrid, scheduler.kind: state}
  hybrid/v2x: {controller.kind: hybrid, scheduler.kind: v2x}
  hybrid/residual: {controller.kind: hybrid, scheduler.kind: residual}
  hybrid/all: {controller.kind: hybrid, scheduler.kind: all}
  hybrid/oracle: {controller.kind: hybrid, scheduler.kind: oracle}
  filter/fixed: {controller.kind: filter, scheduler.kind: fixed}
  filter/state: {controller.kind: filter, scheduler.kind: state}
  filter/v2x: {controller.kind: filter, scheduler.kind: v2x}
  filter/residual: {controller.kind: filter, scheduler.kind: residual}
  filter/all: {controller.kind: filter, scheduler.kind: all}
  filter/oracle: {controller.kind: filter, scheduler.kind: oracle}
reference: hybrid/fixed
grid:
  controller.sac.seed: [0, 1, 2, 3, 4]
