"""The controller interface: every controller has `reset()` and `act(obs) -> (delta, info)`."""

from __future__ import annotations

from typing import Any, Protocol

import msgspec
import numpy as np


class Observation(msgspec.Struct, frozen=True):
    """What a controller sees at step k.

    Attributes
    ----------
    x : state (e_y [m], e_psi [rad], v_y [m/s], r [rad/s]) at step k.
    delta_prev_rad : the command applied at step k-1 (0 at the first step).
    kappa_preview : road curvature [1/m] at steps k, k+1, ... (at least one entry).
    lam : the scheduler's lambda at step k (read by the controllers whose kind is `scheduled`).
    mu_estimate : friction ahead reported over V2X, or None (used by the V2X-adapted MPC).
    friction_ahead : the V2X friction ahead in full (mu, age_s, confidence, distance_m), or None
        (used by the SAC policies trained in `cosim/World-v0`).
    """

    x: np.ndarray
    delta_prev_rad: float = 0.0
    kappa_preview: np.ndarray = msgspec.field(default_factory=lambda: np.zeros(1))
    lam: float = 0.0
    mu_estimate: float | None = None
    friction_ahead: Any = None  # controllers.schedulers.base.FrictionAhead


Info = dict[str, Any]


class Controller(Protocol):
    """A lateral controller; `info` carries its internals for the trace (floats/bools).

    ``counters`` counts, per episode (``reset()`` zeroes them), every fallback and solver
    failure the controller applied, so none is silent: the engine writes them into
    ``metrics.json``; the step's own flags go into ``info`` and so into the trace.
    """

    name: str

    def reset(self) -> None: ...

    def act(self, obs: Observation) -> tuple[float, Info]: ...

    @property
    def counters(self) -> dict[str, int]: ...


def saturate(delta: float, limit: float) -> float:
    """sat_{delta_max}(u) = max(-delta_max, min(u, delta_max)) of Eq. (hybridcmd)."""
    return limit if delta > limit else -limit if delta < -limit else delta
