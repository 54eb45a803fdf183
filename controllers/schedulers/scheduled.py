"""lambda(V2X): lam_nom times the smallest authority gain, clipped, then rate-limited.

lambda_k = clip(lam_nom * min_i g_i, lam_min, lam_nom) is the target; the
output moves toward it by at most (lam_nom - lam_min) * dt / down_time_s per
step when authority goes to the MPC and (lam_nom - lam_min) * dt /
recovery_time_s when it comes back, so it is continuous and never exceeds nominal.
The first step starts at its target.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pydantic import Field, model_validator

from controllers.params import Params
from controllers.schedulers.base import SchedulerInputs
from controllers.schedulers.residual import KalmanResidual

Gain = Callable[[SchedulerInputs], float]


class Shaping(Params):
    lam_nom: float = Field(12.0, ge=0)
    lam_min: float = Field(0.1, ge=0)
    down_time_s: float = Field(0.1, gt=0)  # full swing toward the MPC at most this fast
    recovery_time_s: float = Field(2.0, gt=0)  # full swing back to nominal

    @model_validator(mode="after")
    def _ordered(self) -> Shaping:
        if self.lam_min > self.lam_nom:
            raise ValueError("lam_min must not exceed lam_nom")
        return self


class GainScheduler:
    """Combines named gains (min) into a shaped lambda; `last_gains` records each for the trace.

    ``residual``: the model-residual filter one of the gains updates each step (None: no gain does),
    for other readers of the same residual to share.
    """

    def __init__(self, name: str, shaping: Shaping, dt_s: float, gains: dict[str, Gain],
                 on_reset: list[Callable[[], None]] | None = None, residual: KalmanResidual | None = None) -> None:
        self.name, self.shaping, self.dt_s, self.gains = name, shaping, dt_s, gains
        self.residual = residual
        span = shaping.lam_nom - shaping.lam_min
        self._down = span * dt_s / shaping.down_time_s
        self._up = span * dt_s / shaping.recovery_time_s
        self._on_reset = on_reset or []
        self.reset()

    @property
    def counters(self) -> dict[str, int]:
        return {"scheduler_broken_signals": self._broken}

    def reset(self) -> None:
        self._lam: float | None = None
        self._broken = 0  # signal evaluations that were not finite and counted as nominal
        self.last_gains: dict[str, float] = {}
        for hook in self._on_reset:
            hook()

    def target(self, inputs: SchedulerInputs) -> float:
        g = 1.0
        gains = {}
        for key, fn in self.gains.items():
            value = fn(inputs)
            if math.isfinite(value):
                value = min(max(value, 0.0), 1.0)
            else:  # a broken signal: nominal, and counted
                value = 1.0
                self._broken += 1
            gains[f"g_{key}"] = value
            g = min(g, value)
        self.last_gains = gains
        s = self.shaping
        return min(max(s.lam_nom * g, s.lam_min), s.lam_nom)

    def update(self, inputs: SchedulerInputs) -> float:
        target = self.target(inputs)
        if self._lam is None:
            self._lam = target
        else:
            lam = self._lam + min(max(target - self._lam, -self._down), self._up)
            # the rate limiter moves toward a target inside the band; clamp only its rounding
            self._lam = min(max(lam, self.shaping.lam_min), self.shaping.lam_nom)
        return self._lam
