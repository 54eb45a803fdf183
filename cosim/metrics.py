"""Episode metrics exactly as the paper's Experimental Setup.

RMSE(e_y) over the post-step states x_1..x_T (this reproduces the paper's MPC row;
over x_0..x_{T-1} it does not), max|e_y| over the same states, mean|delta| over
the T applied commands, e_y(T), and divergence = max|e_y| > 1.0 m.
"""

from __future__ import annotations

import numpy as np

DIVERGENCE_EY_M = 1.0


def episode_metrics(e_y_post: np.ndarray, delta: np.ndarray) -> dict[str, float | bool]:
    """Metrics from e_y(1..T) and delta(0..T-1)."""
    e = np.asarray(e_y_post, dtype=float)
    if not np.all(np.isfinite(e)):
        max_abs = float("inf")
        rmse = float("inf")
    else:
        max_abs = float(np.max(np.abs(e)))
        rmse = float(np.sqrt(np.mean(e**2)))
    return {
        "rmse_ey": rmse,
        "max_abs_ey": max_abs,
        "mean_abs_delta": float(np.mean(np.abs(delta))),
        "final_ey": float(e[-1]),
        "diverged": bool(max_abs > DIVERGENCE_EY_M),
    }


def lam_score(rmse_ey: float, max_abs_ey: float, mean_abs_delta: float) -> float:
    """Eq. (lamscore): J = RMSE + 0.5 max|e_y| + 0.5 mean|delta|."""
    return rmse_ey + 0.5 * max_abs_ey + 0.5 * mean_abs_delta
