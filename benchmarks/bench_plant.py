"""Plant step cost: the nonlinear single-track plant beside the paper's linear plant (baseline), one process.

Times `Plant.step` (the engine's call, numpy state in and out) over the states and
commands of the nominal MPC episode, straight road and a curve, for the linear plant
and the nonlinear one at 1, 2 (default) and 4 RK4 sub-steps, plus the bare
`SingleTrack.step` on floats. Each variant: `repeats` passes of 400 steps, the cost per
step of each pass in wall time and in the thread's CPU time (which leaves out the time
other processes of a shared machine hold the core); the table gives best and median. Then the whole nominal episode
(`run_episode` step loop) on both plants. Run: `python benchmarks/bench_plant.py`.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from controllers.single_track import SingleTrack
from controllers.vehicle import VehicleParams
from cosim.episode import run_episode
from cosim.plant import Plant
from cosim.road import StraightRoad
from cosim.scenario import PlantConfig, validate_scenario


def nominal_inputs() -> tuple[np.ndarray, np.ndarray]:
    """States x_0..x_399 and commands of the nominal MPC episode (linear plant)."""
    scenario = validate_scenario({"name": "bench"})
    trace = run_episode(scenario, scenario.episodes()[0]).trace
    xs = np.column_stack([trace[c][:-1] for c in ("e_y", "e_psi", "v_y", "r")])
    return xs, trace["delta"][:-1]


def per_step_us(fn, xs: np.ndarray, deltas: np.ndarray, repeats: int) -> tuple[list[float], list[float]]:
    """(wall, thread CPU) µs per step of each pass; CPU time leaves out the waits of a shared machine."""
    wall, cpu = [], []
    rows = [(x, float(d)) for x, d in zip(xs, deltas, strict=True)]
    for _ in range(repeats):
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        for x, d in rows:
            fn(x, d)
        c1, t1 = time.thread_time_ns(), time.perf_counter_ns()
        wall.append((t1 - t0) / 1e3 / len(rows))
        cpu.append((c1 - c0) / 1e3 / len(rows))
    return wall, cpu


def main(repeats: int = 30) -> None:
    params = VehicleParams()
    xs, deltas = nominal_inputs()
    road = StraightRoad(1.0, params.vx_mps, params.dt_s)
    rng = np.random.default_rng(0)
    linear = Plant(params, PlantConfig(), rng)
    variants = {
        "linear, straight (baseline)": lambda x, d: linear.step(x, d, 0.0, 1.0, 100.0),
        "linear, curve kappa = 1/60, mu 0.6 (brush linearisation)": lambda x, d: linear.step(x, d, 1 / 60, 0.6, 100.0),
    }
    for n in (1, 2, 4):
        plant = Plant(params, PlantConfig(model="nonlinear", substeps=n), rng, road.mu_at)
        variants[f"nonlinear, {n} RK4 sub-step(s), curve"] = lambda x, d, p=plant: p.step(x, d, 1 / 60, 0.6, 100.0)
    bare = SingleTrack(params)
    variants["bare SingleTrack.step (floats, 2 sub-steps)"] = lambda x, d: bare.step(
        (float(x[0]), float(x[1]), float(x[2]), float(x[3])), d, 1 / 60, 0.6, 0.6)
    results = {name: per_step_us(fn, xs, deltas, repeats) for name, fn in variants.items()}
    base_wall, base_cpu = (statistics.median(t) for t in results["linear, straight (baseline)"])
    print("| plant step | wall best µs | wall median µs | CPU median µs | × linear (CPU median) |")
    print("|---|---|---|---|---|")
    for name, (wall, cpu) in results.items():
        print(f"| {name} | {min(wall):.2f} | {statistics.median(wall):.2f} | {statistics.median(cpu):.2f} | "
              f"{statistics.median(cpu) / base_cpu:.1f} |")
    loops = {}
    for model in ("linear", "nonlinear"):
        scenario = validate_scenario({"name": "bench", "plant": {"model": model}})
        loops[model] = [run_episode(scenario, scenario.episodes()[0]).loop_s / scenario.n_steps * 1e6
                        for _ in range(5)]
    print()
    print("| nominal MPC episode, whole step loop | best µs/step | median µs/step |")
    print("|---|---|---|")
    for model, t in loops.items():
        print(f"| {model} plant | {min(t):.1f} | {statistics.median(t):.1f} |")


if __name__ == "__main__":
    main()
