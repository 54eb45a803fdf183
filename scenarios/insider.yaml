# An insider: the roadside unit before the iced bend of icy_curve (sumo_nets/s_curve, black ice
# mu 0.15 on edge bend_wide, s = 738-1001 m) is compromised. Its key is valid, its DENMs pass
# every signature and plausibility check, and it claims a dry bend (mu 1.0) at 2 Hz. The vehicles
# ahead read the ice through their friction devices. The ego's misbehaviour check compares each
# report with the other senders' in the same place (v2x.world_model.misbehaviour) and stops
# trusting the unit; `--set v2x.world_model.misbehaviour.enabled=false` shows the lie at work.
name: insider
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
    - {name: rsu_bend, station_id: 201, at_s_m: 700.0, watches: [bend_wide], rate_hz: 2.0, reports_mu: 1.0}
  vehicles: {rate_hz: 10.0, equipped_share: 0.5}
  weather_service: null
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
