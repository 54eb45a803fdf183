# The paper's nominal initial-error recovery task (Table 2): straight dry road,
# x0 = (0.2, 0.05, 0, 0), 400 steps of 0.05 s, Table 1 vehicle.
name: nominal
seed: 0
steps: 400
dt_s: 0.05
initial_state: {e_y: 0.2, e_psi: 0.05, v_y: 0.0, r: 0.0}
road: {kind: straight, mu: 1.0}
controller:
  kind: mpc
scheduler: {kind: fixed, lam_nom: 12.0}
