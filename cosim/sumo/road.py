"""The `sumo` road: the SUMO bridge behind the engine's `Road` interface.

advance(k) steps SUMO (k = 0 is the sample `start()` returns at t = 0), preview
reads the route's curvature at the ego's next positions, write_back puts the
ego's lateral offset and heading error into SUMO (moveToXY).

Step listeners (as TraCI's ``addStepListener``): whatever must happen with each new
SUMO sample (the world side of V2X) registers ``listener(k, sample) -> columns`` and is
called by `advance` with the bridge's sample; the columns it returns join the road
sample's trace columns, and a column two sources both write is an error.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable, Mapping

import numpy as np

from cosim.errors import CosimError
from cosim.render_log import RenderLog
from cosim.road import RoadLifetime, RoadSample
from cosim.sumo.config import SumoRoadConfig
from cosim.sumo.samples import EgoSample

StepListener = Callable[[int, EgoSample], Mapping[str, float]]


class SumoRoad(RoadLifetime):
    """One episode of SUMO in the loop, the ego at ``speed_mps``."""

    def __init__(self, config: SumoRoadConfig, speed_mps: float, dt_s: float, seed: int, episode: int = 0) -> None:
        """``episode`` names the SUMO output files of later episodes of a run (`road.sumo_outputs`)."""
        from cosim.sumo.bridge import SumoBridge

        self.bridge = SumoBridge(config, dt_s, seed, speed_mps=speed_mps, episode=episode)
        self._ds_m = speed_mps * dt_s
        self._listeners: list[StepListener] = []
        self._last: EgoSample | None = None
        self._lanes: tuple[list[float], list[str]] | None = None  # route lane starts and ids, for mu_at
        self._frictions: Mapping[str, float] | None = None
        self.render_log = RenderLog()  # traffic and surface per step, for `cosim render` (cosim.render_log)

    def add_step_listener(self, listener: StepListener) -> None:
        """Call ``listener(k, sample)`` at every advance, after SUMO's step; its columns join the sample's."""
        self._listeners.append(listener)

    def start(self) -> None:
        self._last = self.bridge.start()

    def advance(self, k: int) -> RoadSample:
        sample = self._last if k == 0 else self.bridge.step()
        self._last = sample
        self.render_log.record(k, sample, self.bridge)
        extra = {"x": sample.x_m, "y": sample.y_m, "vehicles_ahead": len(sample.traffic)}
        for listener in self._listeners:
            columns = listener(k, sample)
            if extra.keys() & columns.keys():
                raise CosimError(f"trace columns {sorted(extra.keys() & columns.keys())} written twice "
                                 f"(road and step listener {listener!r})")
            extra.update(columns)
        return RoadSample(t_s=sample.t_s, s_m=sample.s_m, kappa=float(sample.road_kappa_per_m),
                          mu_true=float(sample.friction), extra=extra)

    def preview(self, s_m: float, n: int) -> np.ndarray:
        return self.bridge.route.preview(s_m, n, self._ds_m)

    def mu_at(self, s_m: float) -> float:
        """True μ of the route lane at arc length s_m, as SUMO holds it now (the bridge's lane-friction view)."""
        if self._lanes is None:
            spans = self.bridge.route.lanes
            self._lanes = ([span.s0_m for span in spans], [span.lane_id for span in spans])
            self._frictions = self.bridge.lane_frictions()
        starts, ids = self._lanes
        return float(self._frictions[ids[max(bisect_right(starts, s_m) - 1, 0)]])

    def write_back(self, x: np.ndarray) -> None:
        self.bridge.set_lateral(float(x[0]), float(x[1]))

    def close(self) -> None:
        self.bridge.close()

    def route_geometry(self):
        return self.bridge.route

    def lane_frictions(self) -> Mapping[str, float]:
        """Live read-only view of every route lane's friction (what the roadside units measure)."""
        return self.bridge.lane_frictions()

    def route_xy(self) -> np.ndarray | None:
        try:
            return np.asarray(self.bridge.route.points_m)
        except CosimError:  # the bridge never started: no route to draw
            return None
