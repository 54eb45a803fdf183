"""Model-residual monitor: a Kalman filter on the nominal model and its windowed NIS.

Predict with the controllers' nominal model x^-_k = A x_{k-1} + B delta_{k-1} + E kappa_{k-1},
measure the full state, and test the normalized innovation squared
NIS_k = nu_k' S_k^-1 nu_k summed over a window of W steps against the chi^2(4W)
level: a plant that behaves like the model (noise included) stays below it, a
stiffness or friction mismatch shows up as a large innovation during transients.

The covariance recursion does not depend on the data, so its gains are computed once, up to
the step where P settles (steady state, to 1e-12 relative), and each update is only the
state's share.

One filter can serve several readers of the same step (the scheduler's `residual` signal and the
ego's own friction evidence, `controllers.friction_evidence`): `update_at` folds a step in once
and hands the second reader of that step the same ratio.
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


def filter_gains(a: np.ndarray, qw: np.ndarray, rv: np.ndarray, p0: np.ndarray, rtol: float = 1e-12,
                 max_steps: int = 10_000) -> list[tuple[np.ndarray, np.ndarray]]:
    """(S_k^-1, K_k) of the Kalman filter's updates k = 1, 2, ... until P_k settles; the last pair then holds.

    P^-_k = A P_{k-1} A' + Q, S_k = P^-_k + R, K_k = P^-_k S_k^-1, P_k = (I - K_k) P^-_k.
    """
    gains, p, eye = [], p0, np.eye(len(p0))
    for _ in range(max_steps):
        p_pred = a @ p @ a.T + qw
        s_inv = np.linalg.inv(p_pred + rv)
        gain = p_pred @ s_inv
        gains.append((s_inv, gain))
        p_next = (eye - gain) @ p_pred
        if np.max(np.abs(p_next - p)) <= rtol * np.max(np.abs(p)):
            break
        p = p_next
    return gains


class KalmanResidual:
    """Recursive filter state plus the NIS window; `update` returns the windowed NIS / chi^2 level."""

    def __init__(self, model: DiscreteModel, params: ResidualSignal = ResidualSignal()) -> None:
        self.model, self.params = model, params
        rv = np.diag(np.square(params.measurement_sigma))
        self._gains = filter_gains(model.A, np.diag(np.square(params.process_sigma)), rv, rv)
        self.level = float(chi2.ppf(params.confidence, 4 * params.window_steps))
        self.reset()

    def reset(self) -> None:
        self._x: np.ndarray | None = None
        self._k = 0
        self._step: tuple[float, np.ndarray, float, float, float] | None = None  # update_at's last (t, inputs, ratio)
        self._window: deque[float] = deque(maxlen=self.params.window_steps)
        self.nis = 0.0

    def update(self, x_meas: np.ndarray, delta_prev: float, kappa_prev: float) -> float:
        if self._x is None:
            self._x = np.array(x_meas, dtype=float)
            return 0.0
        s_inv, gain = self._gains[min(self._k, len(self._gains) - 1)]
        self._k += 1
        x_pred = self.model.step(self._x, delta_prev, kappa_prev)
        nu = x_meas - x_pred
        self.nis = float(np.dot(np.dot(nu, s_inv), nu))  # np.dot: @'s BLAS calls without the gufunc set-up
        self._x = x_pred + np.dot(gain, nu)
        self._window.append(self.nis if np.isfinite(self.nis) else 0.0)
        return sum(self._window) / self.level if len(self._window) == self._window.maxlen else 0.0

    def update_at(self, t_s: float, x_meas: np.ndarray, delta_prev: float, kappa_prev: float) -> float:
        """`update` once per step time ``t_s``: a second call for the same step returns the same ratio.

        Raises ValueError if that second call brings other measurements (two readers that disagree
        on what the step measured cannot share one filter).
        """
        last = self._step
        if last is not None and last[0] == t_s:
            _, x_last, d_last, k_last, ratio = last
            if not ((x_meas is x_last or np.array_equal(x_meas, x_last)) and delta_prev == d_last
                    and kappa_prev == k_last):
                raise ValueError(f"residual at t={t_s}: a second reader brought other measurements")
            return ratio
        ratio = self.update(x_meas, delta_prev, kappa_prev)
        self._step = (t_s, x_meas, delta_prev, kappa_prev, ratio)
        return ratio

    def serves(self, model: DiscreteModel, params: ResidualSignal) -> bool:
        """True if this filter is the one a reader of ``model`` with ``params`` would build (it can share it)."""
        mine = self.model
        return (params == self.params and mine.dt_s == model.dt_s
                and all(np.array_equal(a, b) for a, b in ((mine.A, model.A), (mine.B, model.B), (mine.E, model.E)))
                and (mine.d is None) == (model.d is None) and (model.d is None or np.array_equal(mine.d, model.d)))

    def gain(self, ratio: float) -> float:
        return ramp_down(ratio, 1.0, self.params.ratio_zero)

    def of(self, inputs) -> float:
        """The `residual` signal: update the filter with the measured state, the gain of its windowed NIS."""
        return self.gain(self.update_at(inputs.t_s, inputs.x, inputs.delta_prev_rad, inputs.kappa_prev))
