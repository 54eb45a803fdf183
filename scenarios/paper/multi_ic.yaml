# The multi-IC ensemble (Table 5): the 5 x 5 grid e_y x e_psi, 25 episodes.
name: multi_ic
steps: 400
initial_state:
  e_y: [-0.4, -0.2, 0.0, 0.2, 0.4]
  e_psi: [-0.10, -0.05, 0.0, 0.05, 0.10]
road: {kind: straight}
controller: {kind: mpc}
