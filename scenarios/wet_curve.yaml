# The main job: a wet curve with SUMO in the loop.
# sumo_nets/wet_curve: 280 m straight approach, 60 m clothoid, R = 60 m arc over 90 deg
# (s = 360-454 m), clothoid, exit. Rain sets in on the curve edge at t = 0 and wets it
# (mu 1.0 -> ~0.52) over 8 s, before the ego arrives there (t ~ 10 s). At 15 m/s the
# curve demands 3.75 m/s^2 of lateral acceleration: 38 % of the dry friction, 73 % of
# the wet one, so the brush tyre's tangent stiffness drops to ~0.4 C.
name: wet_curve
seed: 0
duration_s: 30.0
dt_s: 0.05
initial_state: {e_y: 0.1, e_psi: 0.0}
road:
  kind: sumo
  net: sumo_nets/wet_curve.net.xml
  start_offset_m: 150.0
  traffic: {enabled: true, vehicles_ahead: 4, ahead_spacing_m: 60.0, context_radius_m: 300.0}
  weather:
    initial: dry
    events:
      - {kind: rain, t_s: 0.0, intensity_mm_h: 6.0, edges: [curve], transition_s: 8.0}
v2x:
  enabled: true
  preview_m: 150.0
  # a roadside unit at the curve entry measures the curve's friction and warns below mu 0.8
  rsus:
    - {name: rsu_curve, station_id: 101, at_s_m: 290.0, watches: [curve], rate_hz: 2.0, warn_below_mu: 0.8}
  vehicles: {rate_hz: 10.0, equipped_share: 0.5}
  weather_service: {rate_hz: 0.2}
controller:
  kind: hybrid
  sac: {seed: 0}
  mpc: {v2x_adapted: true}
scheduler: {kind: all, lam_nom: 12.0}
