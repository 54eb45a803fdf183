"""Wall time per step along the route of wet_curve (V2X on, hybrid, embedded, one core), in windows of steps.

The 2 000-step figure of `step_cpu.py` is an average over a route whose first half carries about one
V2X message a step and four vehicles in the ego's context, and whose end carries almost none. This
prints, per window, the mean wall time between consecutive road steps with what the trace says the
window held: messages delivered to and sent by V2X, vehicles ahead. The first episode warms up
(imports, SUMO's first start); the second is timed.
Run: `python benchmarks/step_along_route.py [--steps 2000] [--window 100] [--set KEY=VALUE ...]`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.sumo.road import SumoRoad
from cosim.world import embedded_world
from v2x.affinity import one_core


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--window", type=int, default=100)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    stamps: list[float] = []
    advance = SumoRoad.advance

    def timed(self, k):
        stamps.append(time.perf_counter())
        return advance(self, k)

    SumoRoad.advance = timed
    scenario = load_scenario("scenarios/wet_curve.yaml",
                             ["controller.kind=hybrid", f"steps={args.steps}", "duration_s=null", *args.set])
    with one_core() as cpu:
        run_episode(scenario, scenario.episodes()[0], embedded_world)
        stamps.clear()
        res = run_episode(scenario, scenario.episodes()[0], embedded_world)
    assert res.error is None, res.error
    step_us = np.diff(stamps) * 1e6  # step k's time: from its road step to the next one
    tr = res.trace
    print(f"wet_curve, hybrid, embedded, CPU {cpu}: wall per step in windows of {args.window} steps "
          f"(mean {step_us.mean():.0f} us over {step_us.size} steps)")
    print(f"{'steps':>11} {'s (m)':>7} {'us/step':>8} {'delivered':>10} {'sent':>5} {'vehicles ahead':>15}")
    for w in range(0, step_us.size, args.window):
        cut = slice(w, min(w + args.window, step_us.size))
        print(f"{w:5d}-{cut.stop - 1:<5d} {tr['s'][w]:7.0f} {step_us[cut].mean():8.0f} "
              f"{tr['v2x_delivered'][cut].sum():10.0f} {tr['v2x_sent'][cut].sum():5.0f} "
              f"{tr['vehicles_ahead'][cut].mean():15.1f}")


if __name__ == "__main__":
    main()
