# The paper's nominal task on the SUMO `straight` net: must give the analytic road's metrics.
name: nominal_sumo_straight
steps: 400
initial_state: {e_y: 0.2, e_psi: 0.05}
road:
  kind: sumo
  net: sumo_nets/straight.net.xml
  start_offset_m: 100.0
  traffic: {enabled: true, vehicles_ahead: 3}
controller: {kind: mpc}
