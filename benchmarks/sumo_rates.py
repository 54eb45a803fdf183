"""Step-rate helpers for the benchmark harness (``benchmarks/``): bare SUMO vs the bridge, same traffic.

Both start the simulation the same way (same command line, warm-up, ego and
vehicles ahead); the bare loop then calls only ``simulationStep()``, the
bridge loop ``step()`` + ``set_lateral()`` (weather, context subscription,
friction readings, moveToXY); the write-back loop only ``moveToXY`` + ``simulationStep()``
with the poses computed beforehand, which is what SUMO itself spends on the ego's write-back.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from controllers.vehicle import VehicleParams
from cosim.errors import CosimError
from cosim.sumo.bridge import EGO_ID, KEEP_ROUTE, SumoBridge
from cosim.sumo.config import SumoRoadConfig

SPEED_MPS = VehicleParams.vx_mps  # the bridge's default ego speed, the paper's


@dataclass(frozen=True)
class StepRate:
    """Timed steps: how many, wall time (s), rate (steps/s), vehicles in the simulation at the end."""

    steps: int
    seconds: float
    steps_per_s: float
    vehicles_end: int


def _max_steps(bridge: SumoBridge, config: SumoRoadConfig, dt_s: float, steps: int) -> int:
    room_m = bridge.route.length_m - bridge.last.s_m - 2.0
    n = min(steps, int(room_m / (SPEED_MPS * dt_s)))
    if n <= 0:
        raise CosimError(f"road.start_offset_m: no room left on route {config.route_id!r} to time any step")
    return n


def _timed(config: SumoRoadConfig, steps: int, dt_s: float, seed: int, prepare) -> StepRate:
    """Start the bridge, ``loop = prepare(bridge, n)``, time ``loop()`` over ``n`` capped steps."""
    bridge = SumoBridge(config.model_copy(update={"gui": False}), dt_s, seed)
    bridge.start()
    try:
        n = _max_steps(bridge, config, dt_s, steps)
        loop = prepare(bridge, n)
        t0 = time.perf_counter()
        loop()
        elapsed = time.perf_counter() - t0
        assert bridge._api is not None
        vehicles = bridge._api.vehicle.getIDCount()
    finally:
        bridge.close()
    return StepRate(n, elapsed, n / elapsed, vehicles)


def bare_step_rate(config: SumoRoadConfig, steps: int = 2000, dt_s: float = 0.05, seed: int = 0) -> StepRate:
    """Rate of bare ``simulationStep()`` calls on ``config``'s net and traffic (libsumo, no bridge work).

    ``steps`` is capped so that the ego stays on its route.
    """
    def prepare(bridge: SumoBridge, n: int):
        step = bridge._api.simulationStep  # the bridge owns libsumo; the bare loop borrows it for timing only

        def loop() -> None:
            for _ in range(n):
                step()
        return loop

    return _timed(config, steps, dt_s, seed, prepare)


def write_back_step_rate(
    config: SumoRoadConfig, steps: int = 2000, dt_s: float = 0.05, seed: int = 0, e_y_m: float = 0.1
) -> StepRate:
    """Rate of ``moveToXY`` + ``simulationStep()`` alone: SUMO's share of writing the ego back each step.

    The poses (the ego ``e_y_m`` left of the road at each next s) are computed before the clock starts.
    """
    def prepare(bridge: SumoBridge, n: int):
        api, route, ds = bridge._api, bridge.route, SPEED_MPS * dt_s
        poses = []
        for k in range(1, n + 1):
            s = bridge.last.s_m + k * ds
            span = route.lane_at(s)
            x, y = route.offset_point(s, e_y_m)
            poses.append((span.edge_id, int(span.lane_id.rsplit("_", 1)[1]), x, y,
                          90.0 - math.degrees(route.heading_at(s))))
        move, step = api.vehicle.moveToXY, api.simulationStep

        def loop() -> None:
            for edge, lane, x, y, angle in poses:
                move(EGO_ID, edge, lane, x, y, angle, keepRoute=KEEP_ROUTE)
                step()
        return loop

    return _timed(config, steps, dt_s, seed, prepare)


def bridge_step_rate(
    config: SumoRoadConfig, steps: int = 2000, dt_s: float = 0.05, seed: int = 0, e_y_m: float = 0.1
) -> StepRate:
    """Rate of ``step()`` + ``set_lateral(e_y_m, 0)`` of the bridge on the same set-up as ``bare_step_rate``."""
    def prepare(bridge: SumoBridge, n: int):
        def loop() -> None:
            for _ in range(n):
                bridge.step()
                bridge.set_lateral(e_y_m, 0.0)
        return loop

    return _timed(config, steps, dt_s, seed, prepare)
