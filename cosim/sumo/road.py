"""The `sumo` road: the SUMO bridge behind the engine's `Road` interface.

advance(k) steps SUMO (k = 0 is the sample `start()` returns at t = 0), preview
reads the route's curvature at the ego's next positions, write_back puts the
ego's lateral offset and heading error into SUMO (moveToXY).
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from cosim.road import RoadSample
from cosim.sumo.config import SumoRoadConfig


class SumoRoad:
    """One episode of SUMO in the loop; `last` is the bridge's latest ego sample (traffic included)."""

    def __init__(self, config: SumoRoadConfig, dt_s: float, seed: int) -> None:
        from cosim.sumo.bridge import SumoBridge

        self.config, self.dt_s = config, dt_s
        self.bridge = SumoBridge(config, dt_s, seed)
        self._ds_m = config.ego_speed_mps * dt_s
        self.last = None
        self._lanes: tuple[list[float], list[str]] | None = None  # route lane starts and ids, for mu_at
        self._frictions = None

    def start(self) -> None:
        self.last = self.bridge.start()

    def advance(self, k: int) -> RoadSample:
        sample = self.last if k == 0 else self.bridge.step()
        self.last = sample
        return RoadSample(t_s=sample.t_s, s_m=sample.s_m, kappa=float(sample.road_kappa_per_m),
                          mu_true=float(sample.friction),
                          extra={"x": sample.x_m, "y": sample.y_m, "vehicles_ahead": len(sample.traffic)})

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

    def route_xy(self) -> np.ndarray | None:
        try:
            return np.asarray(self.bridge.route.points_m)
        except Exception:  # the bridge never started: no route to draw
            return None
