# Stress map (scenarios/stress/README.md): high ego speed × high μ on the bend (up to dry), R = 120 m,
# nonlinear plant, adapted MPC off (controller.mpc.v2x_adapted: false).
# SAC seeds 0-4 (controller.sac.seed, the third grid key; the MPC, which runs no policy, is
# pinned to seed 0); the heatmaps pool the seeds.
# Run: cosim batch scenarios/stress/speed_mu_high.nonlinear.plain.yaml --out runs/stress/speed_mu_high.nonlinear.plain --workers 1 --heatmap failed,max_abs_ey
name: speed_mu_high-nonlinear-plain
seed: 0
scenarios: [curve.yaml]
set: {plant.model: nonlinear, controller.mpc.v2x_adapted: false, duration_s: 10.0}  # 10 s: past the bend at 20 m/s, inside the net at 35
variants:
  mpc: {controller.kind: mpc, controller.sac.seed: 0}  # pinned: runs at seed 0 only
  sac: {controller.kind: sac}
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
  controller.sac.seed: [0, 1, 2, 3, 4]  # first: seed 0's points keep the 2-D map's point numbers
  vehicle.vx_mps: [20.0, 24.0, 28.0, 32.0, 35.0]
  road.weather.events.0.friction: [0.6, 0.7, 0.8, 0.9, 1.0]
heatmap:
  axes: [vehicle.vx_mps, road.weather.events.0.friction]  # drawn; the seed axis is pooled
  limit: {speed: vehicle.vx_mps, radius: 120.0, mu: road.weather.events.0.friction, margin: 0.2}  # curve_r120
