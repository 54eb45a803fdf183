# Spoofed "dry road" messages in the icy section: the icy_curve road and sources, plus an
# attacker beside the iced bend that broadcasts friction reports of mu = 1.0 for it at
# 20 Hz, signed with a key that is not in the ego's trust list. They must be rejected
# (untrusted_key) and change nothing: the metrics equal those of icy_curve.
name: spoofed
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
  rsus:
    - {name: rsu_bend, station_id: 201, at_s_m: 700.0, watches: [bend_wide], rate_hz: 2.0, warn_below_mu: 0.8}
  vehicles: {rate_hz: 10.0, equipped_share: 0.5}
  weather_service: null
  spoofers:
    - {name: spoofer, station_id: 666, s_range_m: [740.0, 1000.0], mu: 1.0, rate_hz: 20.0}
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
