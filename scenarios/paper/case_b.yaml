# Case B (Table 4): large initial heading error, x0 = (0.2, 0.10, 0, 0).
name: case_b
steps: 400
initial_state: {e_y: 0.2, e_psi: 0.10}
road: {kind: straight}
controller: {kind: mpc}
