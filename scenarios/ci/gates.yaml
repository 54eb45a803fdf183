# What the project promises, as gates on the CI study (study.yaml):
#   cosim batch scenarios/ci/study.yaml --check scenarios/ci/gates.yaml
# Exit 1 when any gate fails; every gate also fails on a group holding an errored episode.
gates:
  # the paper's Table 2 MPC row: RMSE 0.0283 m, max|e_y| 0.2375 m, mean|delta| 0.00155 rad
  - {name: "paper MPC row: RMSE(e_y) rounds to 0.0283 m (high)", where: {scenario: nominal, variant: mpc},
     check: "mean(rmse_ey) < 0.02835"}
  - {name: "paper MPC row: RMSE(e_y) rounds to 0.0283 m (low)", where: {scenario: nominal, variant: mpc},
     check: "mean(rmse_ey) >= 0.02825"}
  - {name: "paper MPC row: max|e_y| rounds to 0.2375 m", where: {scenario: nominal, variant: mpc},
     check: "max(max_abs_ey) < 0.23755"}
  - {name: "paper MPC row: mean|delta| rounds to 0.00155 rad (high)", where: {scenario: nominal, variant: mpc},
     check: "mean(mean_abs_delta) < 0.001555"}
  - {name: "paper MPC row: mean|delta| rounds to 0.00155 rad (low)", where: {scenario: nominal, variant: mpc},
     check: "mean(mean_abs_delta) >= 0.001545"}
  # the paper's hybrid (lambda = 12): RMSE 0.0171 +- 0.0006 m over the SAC seeds
  - {name: "paper hybrid row: RMSE(e_y) within the paper's spread", where: {scenario: nominal, variant: hybrid/fixed},
     check: "upper95(mean(rmse_ey)) <= 0.0177"}
  - {name: "combined scheduler costs at most 1 mm of RMSE on the nominal task (paired)", where: {scenario: nominal},
     check: "upper95(paired(rmse_ey, hybrid/all - hybrid/fixed)) <= 0.001"}
  # the corner initial states (+-0.4 m, +-0.10 rad) x 5 SAC seeds
  - {name: "hybrid/all never diverges on the corner states", where: {scenario: corner_ics, variant: hybrid/all},
     check: "rate(diverged) <= 0"}
  - {name: "MPC never diverges on the corner states", where: {scenario: corner_ics, variant: mpc},
     check: "rate(diverged) <= 0"}
  # spoofed "dry road" messages, signed with an untrusted key, change nothing
  - {name: "spoofing changes nothing: RMSE(e_y) (upper)", check: "upper95(paired(rmse_ey, spoofed - icy_curve)) <= 0"}
  - {name: "spoofing changes nothing: RMSE(e_y) (lower)", check: "lower95(paired(rmse_ey, spoofed - icy_curve)) >= 0"}
  - {name: "spoofing changes nothing: mean|delta| (upper)",
     check: "upper95(paired(mean_abs_delta, spoofed - icy_curve)) <= 0"}
  - {name: "spoofing changes nothing: mean|delta| (lower)",
     check: "lower95(paired(mean_abs_delta, spoofed - icy_curve)) >= 0"}
  - {name: "the spoofer's messages are seen and rejected", where: {scenario: spoofed},
     check: "lower95(rate(v2x_rejected)) >= 0.3"}
  - {name: "no genuine V2X message is rejected", where: {scenario: icy_curve}, check: "rate(v2x_rejected) <= 0"}
  # nothing fails silently
  - {name: "no errored episode", check: "rate(error) <= 0"}
  - {name: "no OSQP fallback", check: "rate(solver_fallback) <= 0"}
