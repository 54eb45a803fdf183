# Rain onset over a route with several curves (sumo_nets/s_curve: R = 150, -80 and 200 m):
# dry at t = 0, heavy rain (12 mm/h) sets in at t = 5 s and floods the whole road over
# 20 s (mu 1.0 -> ~0.38). The R = -80 m bend (2.8 m/s^2) is reached at t ~ 23 s, nearly
# flooded: 75 % of the friction in use.
name: rain_onset
seed: 0
duration_s: 60.0
initial_state: {e_y: 0.1, e_psi: 0.0}
road:
  kind: sumo
  net: sumo_nets/s_curve.net.xml
  start_offset_m: 100.0
  traffic: {enabled: true, vehicles_ahead: 4, ahead_spacing_m: 60.0}
  weather:
    initial: dry
    events:
      - {kind: rain, t_s: 5.0, intensity_mm_h: 12.0, transition_s: 20.0}
v2x:
  enabled: true
  # no roadside units: the vehicles ahead report their friction readings, the weather
  # service reports the rain and the surface state
  vehicles: {rate_hz: 10.0, equipped_share: 0.5}
  weather_service: {rate_hz: 0.2}
controller:
  kind: hybrid
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
