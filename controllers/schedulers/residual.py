"""Model-residual monitor: a Kalman filter on the nominal model and its windowed NIS.

Predict with the controllers' nominal model x^-_k = A x_{k-1} + B delta_{k-1} + E kappa_{k-1},
measure the full state, and test the normalized innovation squared
NIS_k = nu_k' S_k^-1 nu_k summed over a window of W steps against the chi^2(4W)
level: a plant that behaves like the model (noise included) stays below it, a
stiffness or friction mismatch shows up as a large innovation during transients.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from pydantic import Field
from scipy.stats import chi2

from controllers.params import Params
from controllers.schedulers.signals import ramp_down
from controllers.vehicle import DiscreteModel

CASE_C_SIGMA = (1e-3, 5e-4, 5e-3, 2e-3)


class ResidualSignal(Params):
    """Window, chi^2 level and the noise the nominal model is allowed."""

    window_steps: int = Field(10, ge=1)
    confidence: float = Field(0.999, gt=0, lt=1)
    process_sigma: tuple[float, float, float, float] = CASE_C_SIGMA
    measurement_sigma: tuple[float, float, float, float] = (1e-4, 1e-4, 1e-4, 1e-4)
    ratio_zero: float = Field(4.0, gt=1)  # windowed NIS / chi^2 level at which authority reaches the MPC


class KalmanResidual:
    """Recursive filter state plus the NIS window; `update` returns the windowed NIS / chi^2 level."""

    def __init__(self, model: DiscreteModel, params: ResidualSignal = ResidualSignal()) -> None:
        self.model, self.params = model, params
        self._qw = np.diag(np.square(params.process_sigma))
        self._rv = np.diag(np.square(params.measurement_sigma))
        self.level = float(chi2.ppf(params.confidence, 4 * params.window_steps))
        self.reset()

    def reset(self) -> None:
        self._x: np.ndarray | None = None
        self._p = self._rv.copy()
        self._window: deque[float] = deque(maxlen=self.params.window_steps)
        self.nis = 0.0

    def update(self, x_meas: np.ndarray, delta_prev: float, kappa_prev: float) -> float:
        if self._x is None:
            self._x = np.array(x_meas, dtype=float)
            return 0.0
        a = self.model.A
        x_pred = self.model.step(self._x, delta_prev, kappa_prev)
        p_pred = a @ self._p @ a.T + self._qw
        s = p_pred + self._rv
        nu = x_meas - x_pred
        s_inv_nu = np.linalg.solve(s, nu)
        self.nis = float(nu @ s_inv_nu)
        gain = p_pred @ np.linalg.inv(s)
        self._x = x_pred + gain @ nu
        self._p = (np.eye(4) - gain) @ p_pred
        self._window.append(self.nis if np.isfinite(self.nis) else 0.0)
        return sum(self._window) / self.level if len(self._window) == self._window.maxlen else 0.0

    def gain(self, ratio: float) -> float:
        return ramp_down(ratio, 1.0, self.params.ratio_zero)
