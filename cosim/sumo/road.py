"""The `sumo` road: the SUMO bridge behind the engine's `Road` interface.

advance(k) steps SUMO (k = 0 is the sample `start()` returns at t = 0), preview
reads the route's curvature at the ego's next positions, write_back puts the
ego's lateral offset and heading error into SUMO (moveToXY).
"""

from __future__ import annotations

import numpy as np

from cosim.render_log import RenderLog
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
        self.render_log = RenderLog()  # traffic and surface per step, for `cosim render` (cosim.render_log)

    def start(self) -> None:
        self.last = self.bridge.start()

    def advance(self, k: int) -> RoadSample:
        sample = self.last if k == 0 else self.bridge.step()
        self.last = sample
        self.render_log.record(k, sample, self.bridge)
        return RoadSample(t_s=sample.t_s, s_m=sample.s_m, kappa=float(sample.road_kappa_per_m),
                          mu_true=float(sample.friction),
                          extra={"x": sample.x_m, "y": sample.y_m, "vehicles_ahead": len(sample.traffic)})

    def preview(self, s_m: float, n: int) -> np.ndarray:
        return self.bridge.route.preview(s_m, n, self._ds_m)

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
