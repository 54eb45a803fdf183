"""Batch throughput: episodes/s per core on the scheduler suite, 1 vs 2 workers on the local pool and Ray,
Ray's fixed cost per task, and a 1 000 000-episode study projected from these figures.

    python benchmarks/bench_batch.py [--suite scenarios/suite.yaml] [--skip-ray]

Each run computes the same cells (the ablation preset: every scheduler variant of the
hybrid and the MPC on every scenario of the suite, SAC seed 0) into a fresh store, so
nothing is resumed. Ratios are taken in this process against the one-worker local run.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _noop(i: int) -> int:
    return i


def _cpu_s() -> float:
    """CPU time of this process and of its finished children (the local pool's workers, once joined)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def timed_run(cells, backend: str, workers: int) -> tuple[float, float]:
    """(wall s, CPU s of the driver and its joined children: the local pool's workers, not Ray's)."""
    from cosim.batch import run_batch

    with tempfile.TemporaryDirectory() as d:
        t, c = time.perf_counter(), _cpu_s()
        out = run_batch(cells, Path(d) / "store", workers=workers, backend=backend, desc=f"{backend}x{workers}")
        wall, cpu = time.perf_counter() - t, _cpu_s() - c
    assert not out.failed and out.computed == len({c.scenario.model_dump_json() for c in cells})
    return wall, cpu


def ray_fixed_cost(n: int = 400) -> tuple[float, float]:
    """(ms per no-op task submitted and fetched one at a time, ms per task with all in flight)."""
    import ray

    task = ray.remote(num_cpus=1)(_noop)
    ray.get([task.remote(i) for i in range(20)])  # warm the workers
    t = time.perf_counter()
    for i in range(n // 4):
        ray.get(task.remote(i))
    serial = (time.perf_counter() - t) / (n // 4) * 1e3
    t = time.perf_counter()
    ray.get([task.remote(i) for i in range(n)])
    return serial, (time.perf_counter() - t) / n * 1e3


def main() -> None:
    from cosim.ablate import AblationPlan, plan_cells, suite_files

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--suite", default=str(ROOT / "scenarios" / "suite.yaml"))
    ap.add_argument("--skip-ray", action="store_true")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    cells = plan_cells(AblationPlan(scenarios=suite_files(Path(args.suite))))
    episodes = sum(len(c.scenario.episodes()) for c in cells)
    steps = sum(len(c.scenario.episodes()) * c.scenario.n_steps for c in cells)
    print(f"{len(cells)} cells, {episodes} episodes, {steps} steps; mean cell {steps / len(cells):.0f} steps")
    load = os.getloadavg()
    walls: dict[tuple[str, int], tuple[float, float]] = {}
    configs = [("local", 1), ("local", 2)] + ([] if args.skip_ray else [("ray", 1), ("ray", 2)])
    for _ in range(args.repeats):  # interleaved, best wall of the repeats (the machine is shared)
        for backend, workers in configs:
            if backend == "ray":
                import ray

                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level="ERROR",
                         object_store_memory=200 * 2**20)
            res = timed_run(cells, backend, workers)
            if (backend, workers) == ("ray", 2):
                serial_ms, pipelined_ms = ray_fixed_cost()
            if backend == "ray":
                ray.shutdown()
            best = walls.get((backend, workers))
            walls[(backend, workers)] = res if best is None or res[0] < best[0] else best
    base = walls[("local", 1)][0]
    print(f"load average before: {load}, after: {os.getloadavg()} (on {os.cpu_count()} CPUs)")
    print("| backend | workers | best wall [s] | CPU [s] (best run) | episodes/s | episodes/s per worker "
          "| speed-up vs local x1 |")
    print("|---|---|---|---|---|---|---|")
    for (backend, workers), (wall, cpu) in walls.items():
        cpu_text = f"{cpu:.1f}" if (backend, workers) == ("local", 1) else "n/a"  # others: not our children
        print(f"| {backend} | {workers} | {wall:.1f} | {cpu_text} | {episodes / wall:.2f} | "
              f"{episodes / wall / workers:.2f} | {base / wall:.2f} |")
    per_core = episodes / walls[("local", 1)][1]
    print(f"\nepisodes/s per CPU-second (local, one worker in the driver): {per_core:.2f}; "
          f"CPU per cell {walls[('local', 1)][1] / len(cells) * 1e3:.0f} ms, "
          f"{walls[('local', 1)][1] / steps * 1e6:.0f} us per step")
    if not args.skip_ray:
        print(f"Ray no-op task: {serial_ms:.2f} ms submitted and fetched one at a time, {pipelined_ms:.2f} ms each "
              f"with {400} in flight (the driver's ceiling: {1e3 / pipelined_ms:.0f} tasks/s)")
        ray_cost = (walls[("ray", 1)][0] - base) / len(cells) * 1e3
        print(f"Ray's extra cost per cell at one worker (ray x1 - local x1): {ray_cost:.0f} ms")
        eff = base / walls[("local", 2)][0] / 2  # measured: the two-worker pool's speed-up per worker
        print("\nprojection, 1 000 000 episodes of this suite's mix, nodes of 2 cores like this one, "
              f"{per_core:.2f} episodes per CPU-second, parallel efficiency {eff:.2f} (local x2, measured) "
              f"and a driver ceiling of "
              f"{1e3 / pipelined_ms:.0f} cells/s (one episode per cell):")
        for nodes in (1, 8, 64):
            compute_h = 1e6 / (per_core * 2 * nodes * eff) / 3600
            driver_h = 1e6 * pipelined_ms / 1e3 / 3600
            print(f"  {nodes:>2} nodes: {max(compute_h, driver_h):7.2f} h (compute {compute_h:.2f} h, "
                  f"driver bound {driver_h:.2f} h)")


if __name__ == "__main__":
    main()
