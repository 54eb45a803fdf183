"""wet_curve with V2X on: co-simulation steps/s embedded and split, against the same run with V2X off.

All in one process run (split spawns its world process like `cosim run --split`, on the
same core). By default everything runs on one core, as `cosim run --split` does; `--all-cores`
leaves the affinity alone. The cost the bus adds per step = (V2X on - V2X off) per-step time.
Run: `python benchmarks/bench_v2x.py [--controller hybrid] [--all-cores]`.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import numpy as np

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.split import spawn_world
from cosim.world import RemoteWorld, embedded_world
from v2x.affinity import one_core

STEPS = 2000


def timed(scenario, world=embedded_world) -> float:
    res = run_episode(scenario, scenario.episodes()[0], world)
    assert res.error is None, res.error
    return STEPS / res.loop_s


def split_rate(overrides: list[str], cpu: int | None) -> float:
    import tempfile

    from cosim.v2x_keys import Keyring

    tmp = tempfile.TemporaryDirectory(prefix="cosim-keys-")  # the run's keys and TLS files: gone on return
    keys = Path(tmp.name) / "keys.json"
    Keyring.generate(load_scenario("scenarios/wet_curve.yaml", overrides).v2x).save(keys)
    overrides = [*overrides, f"v2x.keys={keys}"]  # both processes hold the run's keys
    scenario = load_scenario("scenarios/wet_curve.yaml", overrides)
    from cosim.split import open_split_session
    from cosim.v2x_tls import make_tls_files

    tls = make_tls_files(keys.parent / "tls")
    proc, endpoint = spawn_world("scenarios/wet_curve.yaml", overrides, keys.parent / "tls", cpu=cpu)
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    try:
        return timed(scenario, RemoteWorld(session))
    finally:
        session.close()
        proc.wait(timeout=30)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--controller", default="hybrid")  # wet_curve's own controller
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--all-cores", action="store_true", help="do not pin the processes to one core")
    args = parser.parse_args()
    with contextlib.nullcontext() if args.all_cores else one_core() as cpu:
        measure(args, cpu)


def measure(args: argparse.Namespace, cpu: int | None) -> None:
    base = [f"controller.kind={args.controller}", f"steps={STEPS}", "duration_s=null"]
    rows = {"V2X off (embedded)": [], "V2X on, embedded": [], "V2X on, split": []}
    for _ in range(args.repeats):
        off = load_scenario("scenarios/wet_curve.yaml", [*base, "v2x.enabled=false"])
        rows["V2X off (embedded)"].append(timed(off))
        rows["V2X on, embedded"].append(timed(load_scenario("scenarios/wet_curve.yaml", base)))
        rows["V2X on, split"].append(split_rate(base, cpu))
        time.sleep(0.5)
    best = {k: max(v) for k, v in rows.items()}
    median = {k: float(np.median(v)) for k, v in rows.items()}
    off = best["V2X off (embedded)"]
    where = "all cores" if cpu is None else f"one core (CPU {cpu})"
    print(f"wet_curve, {STEPS} steps, controller {args.controller}, best of {args.repeats}, {where}:")
    for name, rate in best.items():
        extra = "" if name.startswith("V2X off") else f"  bus + V2X add {1e6 / rate - 1e6 / off:6.1f} us/step"
        print(f"  {name:<20} {rate:8.0f} steps/s (median {median[name]:6.0f})  {1e6 / rate:7.1f} us/step{extra}")


if __name__ == "__main__":
    main()
