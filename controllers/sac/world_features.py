"""The observation of `cosim/World-v0`, built from plain data (no engine import).

o = (e_y, e_psi, v_y, r,                                      the paper's four errors
     K kappa(s_k), K kappa(s_{k+7}), K kappa(s_{k+14}),       curvature preview, K = 50 m
     mu_hat, d_hat / D, min(age_hat, 60 s) / A, c_hat)         V2X friction ahead, D = 100 m, A = 10 s

The curvature samples are the route's curvature at the ego's positions 0, 7 and 14 steps
ahead (at 15 m/s and 0.05 s: 0, 5.25 and 10.5 m), inside the MPC's 15-step preview, so a
controller fed the engine's `Observation` sees exactly what the environment trained on.
The friction block is the V2X world model's lowest fused friction within its preview
distance: value, distance ahead, age and confidence; with no estimate it reads
(1, 0, 0, 0): nominal dry road, no confidence. The scales bring every entry to O(1), the
range SB3's MLP learns fastest in (it does not normalise observations itself).
"""

from __future__ import annotations

import numpy as np

PREVIEW_STEPS = (0, 7, 14)
N_PREVIEW = PREVIEW_STEPS[-1] + 1  # curvature samples the features need
KAPPA_SCALE_M = 50.0
DISTANCE_SCALE_M = 100.0
AGE_SCALE_S = 10.0
AGE_CAP_S = 60.0
OBS_DIM = 4 + len(PREVIEW_STEPS) + 4
LAYOUT = "cosim/World-v0:errors4+kappa3+friction4"  # stored beside the weights: which policies read this


def world_features(x: np.ndarray, kappa_preview: np.ndarray, friction=None) -> np.ndarray:
    """The observation vector (float32, length OBS_DIM).

    Parameters
    ----------
    x : (e_y [m], e_psi [rad], v_y [m/s], r [rad/s]).
    kappa_preview : curvature [1/m] at the ego's next positions, at least N_PREVIEW samples
        (fewer: the last one is held).
    friction : an object with ``mu``, ``distance_m``, ``age_s``, ``confidence``, or None.
    """
    out = np.empty(OBS_DIM, dtype=np.float32)
    out[:4] = x
    last = len(kappa_preview) - 1
    for i, j in enumerate(PREVIEW_STEPS):
        out[4 + i] = KAPPA_SCALE_M * kappa_preview[min(j, last)]
    if friction is None:
        out[7:] = (1.0, 0.0, 0.0, 0.0)
    else:
        out[7] = friction.mu
        out[8] = friction.distance_m / DISTANCE_SCALE_M
        out[9] = min(friction.age_s, AGE_CAP_S) / AGE_SCALE_S
        out[10] = friction.confidence
    return out
