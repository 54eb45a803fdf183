# Case C (Table 4): zero-mean Gaussian process noise on every state at every step,
# sigma = (1e-3 m, 5e-4 rad, 5e-3 m/s, 2e-3 rad/s); 20 noise seeds (seed .. seed+19).
name: case_c
seed: 0
repeats: 20
steps: 400
initial_state: {e_y: 0.2, e_psi: 0.05}
road: {kind: straight}
plant:
  process_noise_std: [1.0e-3, 5.0e-4, 5.0e-3, 2.0e-3]
controller: {kind: mpc}
