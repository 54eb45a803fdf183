# Case A (Table 4): large initial lateral error, x0 = (0.4, 0.05, 0, 0).
name: case_a
steps: 400
initial_state: {e_y: 0.4, e_psi: 0.05}
road: {kind: straight}
controller: {kind: mpc}
