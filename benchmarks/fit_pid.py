"""Fit the PID gains to the paper's Table 2 PID row (the paper gives no gains).

Target: RMSE 0.0319 m, max|e_y| 0.250 m, mean|delta| 0.00279 rad on the nominal task.
Objective: sum of squared relative errors of the three metrics; bounded (>= 0) Nelder-Mead from
(K_p, K_i, K_d) = (0.34, 0, 0.06). Run: `python benchmarks/fit_pid.py`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from cosim.episode import run_episode
from cosim.scenario import load_scenario

TARGET = {"rmse_ey": 0.0319, "max_abs_ey": 0.250, "mean_abs_delta": 0.00279}


def metrics(gains: np.ndarray) -> dict:
    kp, ki, kd = (float(g) for g in gains)
    scenario = load_scenario("scenarios/paper/nominal.yaml",
                             ["controller.kind=pid", f"controller.pid.kp={kp}", f"controller.pid.ki={ki}",
                              f"controller.pid.kd={kd}"])
    return run_episode(scenario, scenario.episodes()[0]).metrics


def objective(gains: np.ndarray) -> float:
    m = metrics(gains)
    return sum(((m[k] - v) / v) ** 2 for k, v in TARGET.items())


def main() -> None:
    res = minimize(objective, x0=np.array([0.34, 0.0, 0.06]), method="Nelder-Mead", bounds=[(0, None)] * 3,
                   options={"xatol": 1e-5, "fatol": 1e-10, "maxiter": 2000})
    m = metrics(res.x)
    print("gains kp, ki, kd =", ", ".join(f"{g:.4f}" for g in res.x))
    for k, v in TARGET.items():
        print(f"  {k:15s} ours {m[k]:.5f}  paper {v:.5f}  rel.err {(m[k] - v) / v:+.2%}")


if __name__ == "__main__":
    main()
