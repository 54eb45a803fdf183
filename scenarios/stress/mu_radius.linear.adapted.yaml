# Stress map (scenarios/stress/README.md): μ on the bend × bend radius at 15 m/s,
# linear plant, adapted MPC on (controller.mpc.v2x_adapted: true).
# SAC seeds 0-4 (controller.sac.seed, the third grid key; the MPC, which runs no policy, is
# pinned to seed 0); the heatmaps pool the seeds.
# Run: cosim batch scenarios/stress/mu_radius.linear.adapted.yaml --out runs/stress/mu_radius.linear.adapted --workers 1 --heatmap failed,max_abs_ey
name: mu_radius-linear-adapted
seed: 0
scenarios: [curve.yaml]
set: {plant.model: linear, controller.mpc.v2x_adapted: true}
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
  road.net: [sumo_nets/curve_r40.net.xml, sumo_nets/curve_r60.net.xml, sumo_nets/curve_r90.net.xml,
             sumo_nets/curve_r120.net.xml, sumo_nets/curve_r200.net.xml]
  road.weather.events.0.friction: [0.1, 0.2, 0.3, 0.45, 0.7]
heatmap:
  axes: [road.net, road.weather.events.0.friction]  # drawn; the seed axis is pooled
  limit: {speed: 15.0, radius: road.net, mu: road.weather.events.0.friction, margin: 0.2}
