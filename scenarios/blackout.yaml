# A V2X blackout over the critical section: the icy_curve road and sources, but every link
# is down from t = 15 s to t = 35 s, while the ego approaches and drives the iced R = 200 m
# bend (reached at t ~ 22.5 s). What the ego knew stays tied to the bend: surface reports
# keep their route position for minutes (DENM validity, v2x.world_model.friction_report_max_age_s),
# their confidence fading with age, until the ego has passed them; and losing every source after
# hazards were reported sets scheduler.link_loss.lam_degraded. After the blackout, fresh
# reports count again.
name: blackout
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
  channel:
    outages: [{t_start_s: 15.0, t_end_s: 35.0}]
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0, recovery_time_s: 2.0}
