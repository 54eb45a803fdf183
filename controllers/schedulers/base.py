"""The scheduler interface: plain typed inputs in, lambda out (no Zenoh, no SUMO)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class FrictionAhead:
    """Friction reported over V2X within the preview distance."""

    mu: float
    age_s: float
    confidence: float  # in [0, 1]


@dataclass(frozen=True)
class SchedulerInputs:
    t_s: float
    x: np.ndarray
    delta_prev_rad: float = 0.0
    friction_ahead: FrictionAhead | None = None
    mu_true: float | None = None  # only the oracle may read it


class Scheduler(Protocol):
    name: str

    def reset(self) -> None: ...

    def update(self, inputs: SchedulerInputs) -> float: ...


class FixedScheduler:
    """The degenerate schedule of the paper: lambda = lambda_nom at every step."""

    name = "fixed"

    def __init__(self, lambda_nom: float) -> None:
        if lambda_nom < 0:
            raise ValueError(f"lambda_nom must be >= 0, got {lambda_nom}")
        self.lambda_nom = lambda_nom

    def reset(self) -> None:
        pass

    def update(self, inputs: SchedulerInputs) -> float:
        return self.lambda_nom
