"""The scheduler interface: plain typed inputs in, lambda out (no Zenoh, no SUMO).

lambda_k = clip(lambda_nom * min_i g_i(signal_i), lambda_min, lambda_nom), then
rate-limited (DESIGN.md). Every g_i is monotone and <= 1: information can only
move authority toward the MPC; no, stale or rejected information gives g = 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class FrictionAhead:
    """Friction reported over V2X within the preview distance (the minimum over it)."""

    mu: float
    age_s: float
    confidence: float  # in [0, 1]
    distance_m: float = 0.0  # from the ego to the start of that worst stretch


@dataclass(frozen=True)
class WeatherNow:
    """The latest weather broadcast the ego accepted."""

    surface: str  # dry, damp, wet, flooded, snow, ice
    age_s: float


@dataclass(frozen=True)
class SchedulerInputs:
    t_s: float
    x: np.ndarray
    delta_prev_rad: float = 0.0
    kappa_prev: float = 0.0  # curvature the last step was taken on (for the model residual)
    friction_ahead: FrictionAhead | None = None
    weather: WeatherNow | None = None
    mu_true: float | None = None  # only the oracle may read it


class Scheduler(Protocol):
    name: str
    last_gains: dict[str, float]  # each signal's gain at the last update, for the trace

    def reset(self) -> None: ...

    def update(self, inputs: SchedulerInputs) -> float: ...


class FixedScheduler:
    """The degenerate schedule of the paper: lambda = lambda_nom at every step."""

    name = "fixed"

    def __init__(self, lambda_nom: float) -> None:
        if lambda_nom < 0:
            raise ValueError(f"lambda_nom must be >= 0, got {lambda_nom}")
        self.lambda_nom = lambda_nom
        self.last_gains: dict[str, float] = {}

    def reset(self) -> None:
        pass

    def update(self, inputs: SchedulerInputs) -> float:
        return self.lambda_nom
