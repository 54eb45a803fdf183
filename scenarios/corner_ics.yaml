# The paper's corner initial conditions (+-0.4 m, +-0.10 rad) on the straight dry road:
# the edge of the SAC training box, where fixed lambda = 12 inherits SAC's divergences.
name: corner_ics
steps: 400
initial_state:
  e_y: [-0.4, 0.4]
  e_psi: [-0.10, 0.10]
road: {kind: straight}
controller: {kind: hybrid}
scheduler: {kind: all, lam_nom: 12.0}
