"""Co-simulation step rate on wet_curve with traffic vs bare libsumo stepping of the same net, one process.

Four loops over the same 2000 steps (100 s, the ego from s = 150 m): bare
`simulationStep()`; `moveToXY` + `simulationStep()` with precomputed poses (SUMO's own
cost of the ego write-back the bridge must do each step); the bridge alone (`step` +
`set_lateral`); the whole engine loop of `cosim run` (SUMO, curvature preview, scheduler,
hybrid MPC + SAC, plant, write-back, trace), V2X off. On one core (the issue's "on one
core"; `--all-cores` leaves the affinity alone).
Run: `python benchmarks/bench_sumo.py [--controller hybrid] [--all-cores]`.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from pathlib import Path

import numpy as np
from sumo_rates import bare_step_rate, bridge_step_rate, write_back_step_rate

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from v2x.affinity import one_core

STEPS = 2000


def sac_weights_override() -> list[str]:
    from controllers.sac.checkpoints import weights_path

    if weights_path(0).is_file():
        return []
    from stable_baselines3 import SAC

    from controllers.sac.checkpoints import save_actor
    from controllers.sac.env import ENV_ID, register_env

    register_env()
    import gymnasium as gym

    tmp = Path(tempfile.mkdtemp())
    save_actor(SAC("MlpPolicy", gym.make(ENV_ID), seed=0, device="cpu"), weights_path(0, tmp))
    return [f"controller.sac.weights_dir={tmp}"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--controller", default="hybrid")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    args = parser.parse_args()
    with contextlib.nullcontext() if args.all_cores else one_core() as cpu:
        measure(args, cpu)


def measure(args: argparse.Namespace, cpu: int | None) -> None:
    scenario = load_scenario("scenarios/wet_curve.yaml",
                             [f"controller.kind={args.controller}", f"steps={STEPS}", "duration_s=null",
                              "v2x.enabled=false",  # SUMO in the loop only; benchmarks/bench_v2x.py adds V2X
                              *sac_weights_override()])
    road = scenario.road
    rows = []
    for _ in range(args.repeats):
        bare = bare_step_rate(road, STEPS, scenario.dt_s, scenario.seed)
        write_back = write_back_step_rate(road, STEPS, scenario.dt_s, scenario.seed)
        bridge = bridge_step_rate(road, STEPS, scenario.dt_s, scenario.seed)
        res = run_episode(scenario, scenario.episodes()[0])
        assert res.error is None, res.error
        rows.append((bare.steps_per_s, write_back.steps_per_s, bridge.steps_per_s, STEPS / res.loop_s,
                     bare.vehicles_end))
    best = [max(r[i] for r in rows) for i in range(4)]
    median = [float(np.median([r[i] for r in rows])) for i in range(4)]
    where = "all cores" if cpu is None else f"one core (CPU {cpu})"
    print(f"wet_curve, {STEPS} steps, {rows[0][4]} vehicles at the end, best of {args.repeats}, {where}:")
    names = ["bare libsumo", "moveToXY + step", "bridge only", f"co-sim ({args.controller})"]
    for name, rate, med in zip(names, best, median, strict=True):
        ratio = "" if rate == best[0] else f"  ({best[0] / rate:.2f}x bare)"
        print(f"  {name:<20} {rate:8.0f} steps/s (median {med:6.0f})  {1e6 / rate:6.1f} us/step{ratio}")
    print(f"  co-sim: {best[3] * scenario.dt_s:.0f}x real time")


if __name__ == "__main__":
    main()
