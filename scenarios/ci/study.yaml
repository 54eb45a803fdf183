# The CI study (`.ci/run`): what the project promises, as gates (gates.yaml) on a small
# study. The paper's straight nominal task and its corner initial conditions; the black
# ice curve with and without the spoofer (the same road, sources and seeds). Every
# variant on every scenario and all five committed SAC seeds (the MPC does not use them:
# its five cells per scenario must agree, and the gates read them as five repeats).
name: ci
seed: 0
scenarios: [../paper/nominal.yaml, ../corner_ics.yaml, ../icy_curve.yaml, ../spoofed.yaml]
variants:
  mpc: {controller.kind: mpc}
  hybrid/fixed: {controller.kind: hybrid, scheduler.kind: fixed}
  hybrid/all: {controller.kind: hybrid, scheduler.kind: all}
reference: hybrid/fixed
grid:
  controller.sac.seed: [0, 1, 2, 3, 4]
