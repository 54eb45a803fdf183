# Black ice on a curve: sumo_nets/s_curve, whose `bend_wide` edge (s = 738-1001 m) holds
# the R = 200 m left bend (s = 808-931 m). That edge is iced (mu 0.15) while the rest of
# the road is damp (mu 0.8). At 15 m/s the bend needs 1.125 m/s^2: 76 % of the icy
# friction, so the tyre's tangent stiffness drops to ~0.38 C there; the controllers'
# model still says 1.0 C. (SUMO keeps friction per lane, so the patch is the whole edge.)
name: icy_curve
seed: 0
duration_s: 50.0
initial_state: {e_y: 0.1, e_psi: 0.0}
road:
  kind: sumo
  net: sumo_nets/s_curve.net.xml
  start_offset_m: 400.0
  traffic: {enabled: true, vehicles_ahead: 4, ahead_spacing_m: 60.0}
  weather:
    initial: damp
    events:
      - {kind: surface, t_s: 0.0, state: ice, friction: 0.15, edges: [bend_wide], transition_s: 0.0}
v2x:
  enabled: true
  # a roadside unit before the bend measures the iced edge and warns below mu 0.8; black
  # ice is local, so no weather service knows of it
  rsus:
    - {name: rsu_bend, station_id: 201, at_s_m: 700.0, watches: [bend_wide], rate_hz: 2.0, warn_below_mu: 0.8}
  vehicles: {rate_hz: 10.0, equipped_share: 0.5}
  weather_service: null
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
