"""CPU time and wall rate per step of wet_curve (V2X on, hybrid), embedded and split, on one core.

CPU per step is marginal: (CPU of a long episode - CPU of a short one) / (difference in steps),
so start-up (SUMO, Zenoh sessions, the world process's imports) cancels out. Embedded: this
process's `process_time` (Zenoh's runtime threads included). Split: this process plus the world
process (`getrusage(RUSAGE_CHILDREN)` once it has exited). The wall rate is the step loop's own
(`EpisodeResult.loop_s`) of the long episode. Each figure is the median of `--repeats`, and the
V2X-off embedded run is measured in the same process as the baseline.
The warm-up is one short episode per mode, so the long episode still condenses the V2X-adapted MPC's
(curvature, friction) cells it meets first (a process keeps them: `controllers.mpc.adapted_qp`), as a
single `cosim run` does. `--warm` warms up with a long episode instead: the figures are then the
step's cost with every cell the route needs already built (a study worker's steady state).
Run: `python benchmarks/step_cpu.py [--repeats 5] [--modes off,embedded,split] [--warm]`; compare two
trees by running it with each on PYTHONPATH, interleaved.
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import tempfile
import time
from pathlib import Path

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.split import open_split_session, spawn_world
from cosim.v2x_tls import make_tls_files
from cosim.world import RemoteWorld, embedded_world
from v2x.affinity import one_core

SCENARIO = "scenarios/wet_curve.yaml"
LONG, SHORT = 2000, 200


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def episode(steps: int, mode: str, cpu: int | None, keys: Path) -> tuple[float, float]:
    """(CPU seconds of both processes, loop wall seconds) of one episode of ``steps`` steps."""
    overrides = ["controller.kind=hybrid", f"steps={steps}", "duration_s=null", f"v2x.keys={keys}"]
    if mode == "off":
        overrides.append("v2x.enabled=false")
    scenario = load_scenario(SCENARIO, overrides)
    if mode != "split":
        c0 = time.process_time()
        res = run_episode(scenario, scenario.episodes()[0], embedded_world)
        assert res.error is None, res.error
        return time.process_time() - c0, res.loop_s
    tls = make_tls_files(keys.parent / "tls")  # split runs over mutual TLS, as `cosim run --split` does
    k0 = _children_cpu()
    proc, endpoint = spawn_world(SCENARIO, overrides, keys.parent / "tls", cpu=cpu)
    c0 = time.process_time()
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    try:
        res = run_episode(scenario, scenario.episodes()[0], RemoteWorld(session))
    finally:
        session.close()
        proc.wait(timeout=30)
    own = time.process_time() - c0
    assert res.error is None, res.error
    return own + _children_cpu() - k0, res.loop_s


def parse_rates(text: str) -> tuple[float, float]:
    """(CPU µs per step, wall steps/s) of the first mode this script printed in ``text``."""
    found = re.search(r"CPU\s+([\d.]+) us/step.*wall\s+(\d+) steps/s", text)
    if found is None:
        raise SystemExit(f"step_cpu.py printed no rates:\n{text}")
    return float(found.group(1)), float(found.group(2))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--modes", default="off,embedded,split")
    parser.add_argument("--warm", action="store_true", help="warm up with a long episode (adapted MPC cells built)")
    args = parser.parse_args()
    modes = args.modes.split(",")
    from cosim.v2x_keys import Keyring

    tmp = tempfile.TemporaryDirectory(prefix="cosim-keys-")  # the run's keys and TLS files: gone at exit
    keys = Path(tmp.name) / "keys.json"
    Keyring.generate(load_scenario(SCENARIO).v2x).save(keys)
    cpu_us: dict[str, list[float]] = {m: [] for m in modes}
    rate: dict[str, list[float]] = {m: [] for m in modes}
    with one_core() as cpu:
        for m in modes:  # warm-up: first SUMO start, imports, first episode's caches
            episode(LONG if args.warm else SHORT, m, cpu, keys)
        for _ in range(args.repeats):
            for m in modes:
                c_long, wall = episode(LONG, m, cpu, keys)
                c_short, _ = episode(SHORT, m, cpu, keys)
                cpu_us[m].append((c_long - c_short) / (LONG - SHORT) * 1e6)
                rate[m].append(LONG / wall)
    warm = "long warm-up (adapted cells built)" if args.warm else "short warm-up"
    print(f"wet_curve, hybrid, one core (CPU {cpu}), {warm}, median of {args.repeats}:")
    for m in modes:
        c, r = statistics.median(cpu_us[m]), statistics.median(rate[m])
        print(f"  {m:<9} CPU {c:7.1f} us/step (min {min(cpu_us[m]):6.1f})  -> {1e6 / c:6.0f} steps/s of CPU;"
              f"  wall {r:6.0f} steps/s (best {max(rate[m]):6.0f})")


if __name__ == "__main__":
    main()
