# The stress maps' base scenario (scenarios/stress/README.md): a straight approach and one left
# bend of radius R (sumo_nets/curve_r<R>, built by sumo_nets/build.py; the bend is the edge
# `curve`, s = 100-240 m; the arc s = 140-200 m), dry (μ 1.0) except the bend, whose friction the study sets
# (road.weather.events.0.friction). The ego starts 40 m before the bend's first clothoid, on
# the lane centre, and the episode ends 14 s later (past the bend at 12 m/s and up). No
# traffic: a roadside unit at the bend entrance measures the bend and warns below μ 0.8.
name: stress_curve
seed: 0
duration_s: 14.0
initial_state: {e_y: 0.0, e_psi: 0.0}
road:
  kind: sumo
  net: sumo_nets/curve_r120.net.xml  # the bundled net (as the other scenarios name theirs)
  start_offset_m: 70.0
  traffic: {enabled: false}
  weather:
    initial: dry
    events:
      - {kind: surface, t_s: 0.0, state: wet, friction: 0.3, edges: [curve], transition_s: 0.0}
v2x:
  enabled: true
  rsus:
    - {name: rsu_curve, station_id: 201, at_s_m: 100.0, watches: [curve], rate_hz: 2.0, warn_below_mu: 0.8}
  vehicles: null
  weather_service: null
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
