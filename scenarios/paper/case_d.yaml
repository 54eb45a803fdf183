# Case D (Table 4): tyre-stiffness mismatch; the plant has 0.8 C_f and 0.8 C_r,
# the controllers keep the nominal 80 000 N/rad.
name: case_d
steps: 400
initial_state: {e_y: 0.2, e_psi: 0.05}
road: {kind: straight}
plant: {stiffness_scale: 0.8}
controller: {kind: mpc}
