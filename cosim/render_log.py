"""What a video of a run needs beyond the trace, recorded by the SUMO road as it steps (no pygame here).

Per step: the traffic around the ego (position; the heading is the route's at the vehicle's
arc length); every ``MU_EVERY`` steps: the true friction of each lane span of the route. Saved
beside the trace as ``render_<episode>.npz`` (a compact side file: a few hundred kB), with the
route polyline and its lane spans, so `cosim render RUN_DIR` needs nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from controllers.files import atomic_write

MU_EVERY = 5  # steps between friction snapshots (0.25 s at 0.05 s: weather changes over seconds)
MAX_STEPS = 72_000  # an hour of simulated time at 0.05 s: the video of a longer run shows its first hour


class TrafficPoint(NamedTuple):
    """A vehicle as the video draws it (what split mode's road frames carry of the bridge's samples)."""

    x_m: float
    y_m: float
    s_m: float


class RenderLog:
    """Appends references per step (no copies, no numpy in the hot path); arrays only when saved."""

    def __init__(self) -> None:
        self.traffic: list[tuple] = []  # the bridge's immutable VehicleSample tuples, one entry per step
        self.mu: list[Sequence[float]] = []  # lane-span friction every MU_EVERY steps

    def record(self, k: int, sample, bridge) -> None:
        if k >= MAX_STEPS:  # bounded memory: a run of any length keeps at most this much
            return
        self.traffic.append(sample.traffic + sample.behind if sample.behind else sample.traffic)
        if k % MU_EVERY == 0:
            self.mu.append(bridge.span_frictions())

    def add(self, k: int, traffic: list[tuple[float, float, float]], span_mu: list[float] | None) -> None:
        """Record a step another process recorded (split mode: from the road frame)."""
        if k >= MAX_STEPS:
            return
        self.traffic.append(tuple(TrafficPoint(*v) for v in traffic))
        if span_mu is not None:
            self.mu.append(np.asarray(span_mu))

    def arrays(self, route) -> dict[str, np.ndarray]:
        counts = np.array([len(t) for t in self.traffic], dtype=np.int32)
        flat = [v for t in self.traffic for v in t]
        s = np.array([v.s_m for v in flat], dtype=float)
        xyh = np.column_stack([[v.x_m for v in flat], [v.y_m for v in flat],
                               route.heading_at(s) if len(s) else np.zeros(0)]) if flat else np.zeros((0, 3))
        return {
            "route_xy": np.asarray(route.points_m, dtype=float),
            "route_s": np.asarray(route.s_m, dtype=float),
            "heading_step_m": np.array(route.grid_step_m), "heading_grid": np.asarray(route.heading_grid_rad),
            "span_s": np.array([(sp.s0_m, sp.s1_m) for sp in route.lanes], dtype=float),
            "traffic_counts": counts, "traffic_xyh": xyh.astype(np.float32),
            "mu_every": np.array(MU_EVERY), "span_mu": np.array(self.mu, dtype=np.float32),
        }


def save(path: Path, log: RenderLog, route) -> None:
    arrays = log.arrays(route)
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays))


def side_file(run_dir: Path, episode: int) -> Path:
    return run_dir / f"render_{episode}.npz"
