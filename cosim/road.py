"""Roads: where the ego is, the curvature ahead and the true friction under it.

A road is stepped once per control step, before the controller acts. `straight`
is the paper's analytic road; `sumo` (cosim.sumo) puts SUMO in the loop; `RemoteRoad`
(cosim.split) reads a world process's frames. All answer the same questions, so the
episode loop has no special case for any. A road is a context manager: entering starts
it (and closes it again if starting fails), leaving closes it.
"""

from __future__ import annotations

from typing import Any, Protocol, Self

import msgspec
import numpy as np


class RoadSample(msgspec.Struct, frozen=True):
    """The road at the ego after this step's advance (a C-built struct: made once per step)."""

    t_s: float
    s_m: float
    kappa: float
    mu_true: float
    extra: dict[str, Any] = msgspec.field(default_factory=dict)


class Road(Protocol):
    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...

    def start(self) -> None: ...

    def advance(self, k: int) -> RoadSample: ...

    def preview(self, s_m: float, n: int) -> np.ndarray:
        """Curvature at the ego's positions over the next n steps (s_m, s_m + v dt, ...)."""
        ...

    def write_back(self, x: np.ndarray) -> None: ...

    def close(self) -> None: ...

    def route_xy(self) -> np.ndarray | None:
        """The route polyline (n x 2, m) for the map plot, or None for an analytic road."""
        ...

    # roads with a route (RoadConfig.has_route) also have route_geometry(), the RouteGeometry V2X
    # locates messages on; local roads have mu_at(s_m), the true friction at a route position (the
    # nonlinear plant's axles)


class RoadLifetime:
    """`with road:` starts it and closes it; a start that fails closes what it had opened."""

    def __enter__(self) -> Self:
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class StraightRoad(RoadLifetime):
    """kappa = 0 everywhere, constant friction; s advances at v_x."""

    def __init__(self, mu: float, speed_mps: float, dt_s: float) -> None:
        self.mu, self.speed_mps, self.dt_s = mu, speed_mps, dt_s

    def start(self) -> None:
        pass

    def advance(self, k: int) -> RoadSample:
        t = k * self.dt_s
        return RoadSample(t_s=t, s_m=self.speed_mps * t, kappa=0.0, mu_true=self.mu)

    def preview(self, s_m: float, n: int) -> np.ndarray:
        return np.zeros(n)

    def mu_at(self, s_m: float) -> float:
        """True friction at route position s_m (the nonlinear plant's axles): constant here."""
        return self.mu

    def write_back(self, x: np.ndarray) -> None:
        pass

    def close(self) -> None:
        pass

    def route_xy(self) -> np.ndarray | None:
        return None
