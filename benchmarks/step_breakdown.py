"""Where one step of wet_curve goes: wall time per step of the loop's pieces, embedded, on one core.

Each listed method is wrapped with a perf_counter timer (nested pieces are included in their
callers, so the rows do not add up); the loop total is the best of the repeats, the rows are
from that repeat. `--matvec-kb 512` adds a bare float64 matrix-vector product of that size to
every step, to see what reading the SAC layer's bytes costs the rest of the step. Run:
`python benchmarks/step_breakdown.py [--controller hybrid] [--set KEY=VALUE ...]
[--method module.Class.method ...] [--matvec-kb KB]`.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import math
import time
from collections import defaultdict

import numpy as np

from cosim.episode import run_episode
from cosim.plant import Plant
from cosim.scenario import load_scenario
from v2x.affinity import one_core

STEPS = 2000
PIECES = (
    "cosim.sumo.road.SumoRoad.advance",
    "cosim.v2x_link.WorldSideV2X.step",
    "v2x.pipeline.PublisherSide.step",
    "v2x.security.Signer.sign",
    "v2x.bus.BusPublisher.end_step",
    "cosim.v2x_link.EgoV2X.step",
    "v2x.bus.BusSubscriber.wait_step",
    "v2x.security.Verifier.verify",
    "v2x.world_model.WorldModel.friction_ahead",
    "controllers.schedulers.scheduled.GainScheduler.update",
    "controllers.hybrid.HybridController.act",
    "controllers.mpc.MpcController.act",
    "controllers.sac.policy.SacController.act",
    "cosim.plant.Plant.step",
    "cosim.sumo.road.SumoRoad.write_back",
    "cosim.sumo.road.SumoRoad.preview",
    "cosim.episode.TraceRecorder.record",
)


def wrap(path: str, seconds: dict[str, float], calls: dict[str, int]) -> None:
    """Replace ``module.Class.method`` by a timed wrapper accumulating into ``seconds``/``calls``."""
    module, cls_name, name = path.rsplit(".", 2)
    cls = getattr(importlib.import_module(module), cls_name)
    method = getattr(cls, name)

    @functools.wraps(method)
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            seconds[path] += time.perf_counter() - t0
            calls[path] += 1

    setattr(cls, name, timed)


def add_matvec_per_step(kb: int) -> None:
    """Before every plant step, multiply a float64 square matrix of ``kb`` KB by a vector: a cache-pressure
    probe (the SAC actor's hidden layer is 512 KB) whose own cost, warm, is a few microseconds."""
    n = math.isqrt(kb * 1024 // 8)
    rng = np.random.default_rng(0)
    w, h = rng.random((n, n)), rng.random(n)
    step = Plant.step

    @functools.wraps(step)
    def step_after_matvec(self, *args, **kwargs):
        w @ h
        return step(self, *args, **kwargs)

    Plant.step = step_after_matvec


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--controller", default="hybrid")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--method", action="append", default=None, help="module.Class.method to time (repeatable)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--matvec-kb", type=int, default=0,
                        help="also read a float64 matrix of this size once a step (cache pressure; SAC's layer: 512)")
    args = parser.parse_args()
    if args.matvec_kb < 0:
        parser.error("--matvec-kb must be >= 0")
    seconds: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)
    for path in args.method or PIECES:
        wrap(path, seconds, calls)
    if args.matvec_kb:  # after the timers: no row includes the probe
        add_matvec_per_step(args.matvec_kb)
    scenario = load_scenario("scenarios/wet_curve.yaml",
                             [f"controller.kind={args.controller}", f"steps={STEPS}", "duration_s=null", *args.set])
    best = None
    with one_core() as cpu:
        for _ in range(args.repeats):
            seconds.clear()
            calls.clear()
            res = run_episode(scenario, scenario.episodes()[0])
            assert res.error is None, res.error
            if best is None or res.loop_s < best[0]:
                best = (res.loop_s, dict(seconds), dict(calls))
    loop_s, secs, n = best
    probe = f", a {args.matvec_kb} KB matvec a step" if args.matvec_kb else ""
    print(f"wet_curve, {STEPS} steps, controller {args.controller}{probe}, CPU {cpu}: "
          f"{loop_s / STEPS * 1e6:.1f} us/step ({STEPS / loop_s:.0f} steps/s, timers included)")
    for path, s in sorted(secs.items(), key=lambda kv: -kv[1]):
        print(f"  {path:<58} {s / STEPS * 1e6:7.1f} us/step  {n[path] / STEPS:5.2f} calls/step")


if __name__ == "__main__":
    main()
