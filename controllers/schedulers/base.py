"""The scheduler interface: plain typed inputs in, lambda out (no Zenoh, no SUMO).

lambda_k = clip(lam_nom * min_i g_i(signal_i), lam_min, lam_nom), then
rate-limited (docs/architecture.md, "The λ scheduler"). Every g_i is monotone and <= 1: information can only
move authority toward the MPC; no, stale or rejected information gives g = 1.
Losing every V2X source after hazards were reported lowers lambda to a degraded
value (`signals.LinkLossSignal`); a road where V2X never spoke keeps it nominal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import msgspec
import numpy as np

if TYPE_CHECKING:
    from controllers.schedulers.residual import KalmanResidual


class FrictionAhead(msgspec.Struct, frozen=True):
    """Friction reported over V2X within the preview distance (the minimum over it)."""

    mu: float
    age_s: float
    confidence: float  # in [0, 1]
    distance_m: float = 0.0  # from the ego to the start of that worst stretch


class WeatherNow(msgspec.Struct, frozen=True):
    """The latest weather broadcast the ego accepted."""

    surface: str  # a surface state's label (the engine passes v2x.messages.SurfaceState.label)
    age_s: float


class SchedulerInputs(msgspec.Struct, frozen=True):
    t_s: float
    x: np.ndarray
    delta_prev_rad: float = 0.0
    kappa_prev: float = 0.0  # curvature the last step was taken on (for the model residual)
    friction_ahead: FrictionAhead | None = None
    weather: WeatherNow | None = None
    mu_true: float | None = None  # only the oracle may read it
    v2x_silent_s: float | None = None  # time since any V2X source was last heard (accepted); None: never heard


class Scheduler(Protocol):
    name: str
    last_gains: dict[str, float]  # each signal's gain at the last update, for the trace
    residual: KalmanResidual | None  # the model-residual filter it updates each step, for others to share

    @property
    def counters(self) -> dict[str, int]:
        """Per-episode count of every fallback (a broken signal read as nominal), zeroed by reset()."""
        ...

    def reset(self) -> None: ...

    def update(self, inputs: SchedulerInputs) -> float: ...


class FixedScheduler:
    """The degenerate schedule of the paper: lambda = lam_nom at every step."""

    name = "fixed"
    residual = None  # no model residual

    def __init__(self, lam_nom: float) -> None:
        if lam_nom < 0:
            raise ValueError(f"lam_nom must be >= 0, got {lam_nom}")
        self.lam_nom = lam_nom
        self.last_gains: dict[str, float] = {}

    @property
    def counters(self) -> dict[str, int]:
        return {}  # nothing to fall back from

    def reset(self) -> None:
        pass

    def update(self, inputs: SchedulerInputs) -> float:
        return self.lam_nom
