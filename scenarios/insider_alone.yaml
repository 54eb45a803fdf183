# An insider alone: insider.yaml with no equipped vehicle (equipped_share 0), so the compromised
# roadside unit (a valid key, mu 1.0 claimed on the black-ice bend_wide, s = 738-1001 m) is the only
# voice about the bend. The report-consistency check has no peers to judge it by; the ego's own
# residual does, once the ego is on the ice (v2x.world_model.misbehaviour.own,
# controllers/friction_evidence.py). `--set v2x.world_model.misbehaviour.own.enabled=false` shows
# the lie at work.
name: insider_alone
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
  vehicles: {rate_hz: 10.0, equipped_share: 0.0}
  weather_service: null
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
