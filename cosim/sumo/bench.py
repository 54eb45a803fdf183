"""Step-rate helpers for the benchmark harness (``benchmarks/``): bare SUMO vs the bridge, same traffic.

Both start the simulation the same way (same command line, warm-up, ego and
vehicles ahead); the bare loop then calls only ``simulationStep()``, the
bridge loop ``step()`` + ``set_lateral()`` (weather, context subscription,
friction readings, moveToXY). Targets: bridge ≤ 2× bare, ≥ 2000 steps/s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from cosim.errors import CosimError
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import SumoRoadConfig


@dataclass(frozen=True)
class StepRate:
    """Timed steps: how many, wall time (s), rate (steps/s), vehicles in the simulation at the end."""

    steps: int
    seconds: float
    steps_per_s: float
    vehicles_end: int


def _max_steps(bridge: SumoBridge, config: SumoRoadConfig, dt_s: float, steps: int) -> int:
    room_m = bridge.route.length_m - bridge.last.s_m - 2.0
    n = min(steps, int(room_m / (config.ego_speed_mps * dt_s)))
    if n <= 0:
        raise CosimError(f"road.start_offset_m: no room left on route {config.route_id!r} to time any step")
    return n


def bare_step_rate(config: SumoRoadConfig, steps: int = 2000, dt_s: float = 0.05, seed: int = 0) -> StepRate:
    """Rate of bare ``simulationStep()`` calls on ``config``'s net and traffic (libsumo, no bridge work).

    ``steps`` is capped so that the ego stays on its route.
    """
    bridge = SumoBridge(config.model_copy(update={"gui": False}), dt_s, seed)
    bridge.start()
    try:
        n = _max_steps(bridge, config, dt_s, steps)
        api = bridge._api  # the bridge owns libsumo; the bare loop borrows it for timing only
        assert api is not None
        t0 = time.perf_counter()
        for _ in range(n):
            api.simulationStep()
        elapsed = time.perf_counter() - t0
        vehicles = api.vehicle.getIDCount()
    finally:
        bridge.close()
    return StepRate(n, elapsed, n / elapsed, vehicles)


def bridge_step_rate(
    config: SumoRoadConfig, steps: int = 2000, dt_s: float = 0.05, seed: int = 0, e_y_m: float = 0.1
) -> StepRate:
    """Rate of ``step()`` + ``set_lateral(e_y_m, 0)`` of the bridge on the same set-up as ``bare_step_rate``."""
    bridge = SumoBridge(config.model_copy(update={"gui": False}), dt_s, seed)
    bridge.start()
    try:
        n = _max_steps(bridge, config, dt_s, steps)
        t0 = time.perf_counter()
        for _ in range(n):
            bridge.step()
            bridge.set_lateral(e_y_m, 0.0)
        elapsed = time.perf_counter() - t0
        assert bridge._api is not None
        vehicles = bridge._api.vehicle.getIDCount()
    finally:
        bridge.close()
    return StepRate(n, elapsed, n / elapsed, vehicles)
