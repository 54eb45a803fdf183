"""lambda(V2X): lambda_nom times the smallest authority gain, clipped, then rate-limited.

lambda_k = clip(lambda_nom * min_i g_i, lambda_min, lambda_nom) is the target; the
output moves toward it by at most (lambda_nom - lambda_min) * dt / down_time_s per
step when authority goes to the MPC and (lambda_nom - lambda_min) * dt /
recovery_time_s when it comes back, so it is continuous and never exceeds nominal.
The first step starts at its target.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pydantic import Field, model_validator

from controllers.params import Params
from controllers.schedulers.base import SchedulerInputs

Gain = Callable[[SchedulerInputs], float]


class Shaping(Params):
    lambda_nom: float = Field(12.0, ge=0)
    lambda_min: float = Field(0.1, ge=0)
    down_time_s: float = Field(0.1, gt=0)  # full swing toward the MPC at most this fast
    recovery_time_s: float = Field(2.0, gt=0)  # full swing back to nominal

    @model_validator(mode="after")
    def _ordered(self) -> Shaping:
        if self.lambda_min > self.lambda_nom:
            raise ValueError("lambda_min must not exceed lambda_nom")
        return self


class GainScheduler:
    """Combines named gains (min) into a shaped lambda; `last_gains` records each for the trace."""

    def __init__(self, name: str, shaping: Shaping, dt_s: float, gains: dict[str, Gain],
                 on_reset: list[Callable[[], None]] | None = None) -> None:
        self.name, self.shaping, self.dt_s, self.gains = name, shaping, dt_s, gains
        span = shaping.lambda_nom - shaping.lambda_min
        self._down = span * dt_s / shaping.down_time_s
        self._up = span * dt_s / shaping.recovery_time_s
        self._on_reset = on_reset or []
        self.reset()

    def reset(self) -> None:
        self._lam: float | None = None
        self.last_gains: dict[str, float] = {}
        for hook in self._on_reset:
            hook()

    def target(self, inputs: SchedulerInputs) -> float:
        g = 1.0
        gains = {}
        for key, fn in self.gains.items():
            value = fn(inputs)
            value = 1.0 if not math.isfinite(value) else min(max(value, 0.0), 1.0)  # broken signal: nominal
            gains[f"g_{key}"] = value
            g = min(g, value)
        self.last_gains = gains
        s = self.shaping
        return min(max(s.lambda_nom * g, s.lambda_min), s.lambda_nom)

    def update(self, inputs: SchedulerInputs) -> float:
        target = self.target(inputs)
        if self._lam is None:
            self._lam = target
        else:
            lam = self._lam + min(max(target - self._lam, -self._down), self._up)
            # the rate limiter moves toward a target inside the band; clamp only its rounding
            self._lam = min(max(lam, self.shaping.lambda_min), self.shaping.lambda_nom)
        return self._lam
