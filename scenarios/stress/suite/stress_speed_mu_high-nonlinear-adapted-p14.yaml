# Picked by scenarios/stress/stress_report.py (rule: cosim/stress_select.py, tier 1) from study speed_mu_high.nonlinear.adapted.yaml, point 14:
# rho = v^2/(R mu g) = 0.666; failing there: sac, hybrid/fixed, hybrid/v2x, filter/fixed, filter/v2x.
name: stress_speed_mu_high-nonlinear-adapted-p14
seed: 0
duration_s: 10.0
initial_state:
  e_y: 0.0
  e_psi: 0.0
road:
  kind: sumo
  net: sumo_nets/curve_r120.net.xml
  start_offset_m: 70.0
  traffic:
    enabled: false
  weather:
    initial: dry
    events:
    - kind: surface
      t_s: 0.0
      state: wet
      friction: 1.0
      edges:
      - curve
      transition_s: 0.0
v2x:
  enabled: true
  rsus:
  - name: rsu_curve
    station_id: 201
    at_s_m: 100.0
    watches:
    - curve
    rate_hz: 2.0
    warn_below_mu: 0.8
  vehicles: null
  weather_service: null
controller:
  kind: hybrid
  mpc:
    v2x_adapted: true
scheduler:
  kind: all
  lam_nom: 12.0
plant:
  model: nonlinear
vehicle:
  vx_mps: 28.0
