"""MPC control-step cost: exact fast path vs plain OSQP every step vs OSQP defaults, one process.

Times `controller.act(obs)` (perf_counter_ns around the call) along the closed-loop
nominal episode and the 25 episodes of the multi-IC grid, and compares the
trajectories with the fast path's. Run: `python benchmarks/bench_mpc.py`.
"""

from __future__ import annotations

import time

import numpy as np

from controllers.base import Observation
from controllers.mpc import MpcController, OsqpSettings
from controllers.vehicle import VehicleParams, discrete_model
from cosim.scenario import load_scenario

VARIANTS = {
    "fast path": dict(solver="fast", osqp_settings=OsqpSettings()),
    "OSQP every step (tight)": dict(solver="osqp", osqp_settings=OsqpSettings()),
    "OSQP every step (defaults)": dict(solver="osqp", osqp_settings=None),
}


def closed_loop(ctrl: MpcController, x0, steps: int, model) -> tuple[np.ndarray, np.ndarray]:
    x = np.array(x0, dtype=float)
    d = 0.0
    times = np.empty(steps)
    traj = np.empty((steps + 1, 4))
    traj[0] = x
    zeros = np.zeros(ctrl.weights.horizon)
    for k in range(steps):
        obs = Observation(x=x, delta_prev_rad=d, kappa_preview=zeros)
        t0 = time.perf_counter_ns()
        d, _ = ctrl.act(obs)
        times[k] = (time.perf_counter_ns() - t0) / 1e3
        x = model.step(x, d)
        traj[k + 1] = x
    return times, traj


def main(repeats: int = 5) -> None:
    params = VehicleParams()
    model = discrete_model(params)
    grid = [spec.x0 for spec in load_scenario("scenarios/paper/multi_ic.yaml").episodes()]
    sets = {"nominal": [(0.2, 0.05, 0.0, 0.0)], "multi-IC grid (25)": grid}
    rows = []
    for set_name, x0s in sets.items():
        ref = None
        for name, kwargs in VARIANTS.items():
            ctrl = MpcController(params, **kwargs)
            times, trajs = [], []
            for _ in range(repeats):
                trajs = []
                for x0 in x0s:
                    ctrl.reset()
                    t, traj = closed_loop(ctrl, x0, 400, model)
                    times.append(t)
                    trajs.append(traj)
            all_t = np.concatenate(times)
            trajs = np.array(trajs)
            ref = trajs if ref is None else ref
            dev = float(np.max(np.abs(trajs - ref)))
            rows.append((set_name, name, np.median(all_t), np.percentile(all_t, 99), dev))
    print(f"{'episodes':<20} {'variant':<28} {'median us':>10} {'p99 us':>8} {'max |dx| vs fast':>17}")
    for set_name, name, med, p99, dev in rows:
        print(f"{set_name:<20} {name:<28} {med:10.1f} {p99:8.1f} {dev:17.2e}")
    by = {(r[0], r[1]): r[2] for r in rows}
    for set_name in sets:
        fast = by[(set_name, "fast path")]
        tight, defaults = by[(set_name, "OSQP every step (tight)")], by[(set_name, "OSQP every step (defaults)")]
        print(f"{set_name}: fast path {tight / fast:.1f}x faster than tight OSQP, {defaults / fast:.1f}x faster than "
              "OSQP defaults (median)")


if __name__ == "__main__":
    main()
