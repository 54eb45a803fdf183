# Picked by scenarios/stress/stress_report.py (rule: cosim/stress_select.py, tier 2) from study speed_mu_high.linear.plain.yaml, point 5:
# rho = v^2/(R mu g) = 0.815; failing there: sac, hybrid/fixed, hybrid/v2x.
name: stress_near-speed_mu_high-linear-plain-p5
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
      friction: 0.6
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
    v2x_adapted: false
scheduler:
  kind: all
  lam_nom: 12.0
plant:
  model: linear
vehicle:
  vx_mps: 24.0
