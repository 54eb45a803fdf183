"""Cost of user nets (issue 15): route set-up and bridge step on a dense net vs its sparse OSM-like copy.

Ratios against the dense net in the same process (the machine is shared):
``PYTHONPATH=. python benchmarks/bench_sumo_nets.py``.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from sumo_rates import bridge_step_rate

from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import SumoRoadConfig, TrafficConfig


def start_s(config: SumoRoadConfig, repeats: int = 5) -> float:
    """Median wall time of start() + close() (SUMO load, lane plan, curvature fit, ego insertion)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        with SumoBridge(config, 0.05, 0):
            pass
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    rows = []
    for name in ("wet_curve", "wet_curve_osm", "s_curve", "s_curve_osm"):
        cfg = SumoRoadConfig(net=Path("sumo_nets") / f"{name}.net.xml", start_offset_m=150.0,
                             traffic=TrafficConfig(enabled=False))
        rate = bridge_step_rate(cfg, steps=1500)
        rows.append((name, start_s(cfg), rate.steps_per_s))
    base = {n: (s, r) for n, s, r in rows}
    print("| net | start (s) | vs dense | bridge steps/s | vs dense |\n| --- | --- | --- | --- | --- |")
    for name, s, r in rows:
        s0, r0 = base[name.removesuffix("_osm")]
        print(f"| `{name}` | {s:.3f} | {s / s0:.1f}x | {r:.0f} | {r / r0:.2f}x |")


if __name__ == "__main__":
    main()
