"""Safety-filter step cost and QP solver choice: DAQP vs OSQP vs proxsuite vs PIQP, one process.

Times `SafetyFilter.act(obs)` (SAC forward pass + filter, perf_counter_ns around the call)
along the 25 closed-loop episodes of the multi-IC grid (Table 5) for SAC seeds 0-4 at the
paper's lambda = 12, and along the same grid with a wrong-way SAC command at full authority
(lambda = inf, every step constrained). Reports the median / p99 per step, the median of
the QP solves alone, failures, and the largest deviation of the applied command from the
DAQP run (same trajectory = same answer). Also times building X_f and the redundancy
removal of `polytope` against ours. Run: `python benchmarks/bench_filter.py`.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from controllers.base import Observation
from controllers.invariant_set import augmented, constraint_rows, remove_redundant, terminal_set
from controllers.mpc import MpcWeights
from controllers.qp_backends import BACKENDS
from controllers.sac.inference import SacActor
from controllers.sac.policy import SacController
from controllers.safety_filter import FilterConfig, SafetyFilter
from controllers.vehicle import DELTA_MAX_RAD, VehicleParams, discrete_model

P = VehicleParams()
MODEL = discrete_model(P)
GRID = list(itertools.product([-0.4, -0.2, 0.0, 0.2, 0.4], [-0.10, -0.05, 0.0, 0.05, 0.10]))
ZEROS = np.zeros(15)


def episode(f: SafetyFilter, x0, lam: float, wrong_way: bool, steps: int = 400):
    x, d = np.array([*x0, 0.0, 0.0]), 0.0
    f.reset()
    times, deltas = np.empty(steps), np.empty(steps)
    for k in range(steps):
        obs = Observation(x=x, delta_prev_rad=d, kappa_preview=ZEROS, lam=lam)
        t0 = time.perf_counter_ns()
        if wrong_way:
            d, _ = f.filter(obs, DELTA_MAX_RAD if x[0] >= 0 else -DELTA_MAX_RAD)
        else:
            d, _ = f.act(obs)
        times[k] = (time.perf_counter_ns() - t0) / 1e3
        deltas[k] = d
        x = MODEL.step(x, d)
    return times, deltas, f.counters


def run(solver: str, lam: float, wrong_way: bool, seeds=range(5), grid=GRID):
    """All episodes of the grid; the backend's solve is wrapped (for this run only) to time the QP alone."""
    cls = BACKENDS[solver]
    inner, qp_t = cls.solve, []

    def timed(self, *args):
        t0 = time.perf_counter_ns()
        out = inner(self, *args)
        qp_t.append((time.perf_counter_ns() - t0) / 1e3)
        return out

    cls.solve = timed
    all_t, all_d = [], []
    counts = {"qp_solves": 0, "solver_failed": 0, "slack_active": 0, "backup_used": 0, "constrained": 0}
    try:
        for seed in seeds:
            f = SafetyFilter(P, MpcWeights(), SacController(SacActor.for_seed(seed), P), FilterConfig(solver=solver))
            for x0 in grid:
                t, d, c = episode(f, x0, lam, wrong_way)
                all_t.append(t)
                all_d.append(d)
                for key in counts:
                    counts[key] += c[f"filter_{key}"]
    finally:
        cls.solve = inner
    return np.concatenate(all_t), np.concatenate(all_d), counts, np.array(qp_t)


def main() -> None:
    t0 = time.perf_counter()
    w = MpcWeights()
    ts = terminal_set(MODEL, w.q_diag, w.r, w.r_d, 0.85, 0.4, 0.15)
    t_build = time.perf_counter() - t0
    print(f"X_f: {len(ts.H)} rows, t* = {ts.t_star}, built in {t_build * 1e3:.0f} ms (first call; cached after)")
    a, b = augmented(MODEL)
    raw = np.vstack([constraint_rows(ts.K, 0.85, 0.4, 0.15) @ np.linalg.matrix_power(a - np.outer(b, ts.K), t)
                     for t in range(ts.t_star + 1)])
    t0 = time.perf_counter()
    ours = remove_redundant(raw)
    t_ours = time.perf_counter() - t0
    try:
        import polytope

        t0 = time.perf_counter()
        theirs = polytope.reduce(polytope.Polytope(raw, np.ones(len(raw))))
        t_pc = time.perf_counter() - t0
        print(f"redundancy removal of {len(raw)} rows: ours {len(ours)} rows in {t_ours * 1e3:.1f} ms, "
              f"polytope.reduce {len(theirs.A)} rows in {t_pc * 1e3:.1f} ms")
    except ImportError:
        print("polytope not installed")
    print()
    print("| case | solver | median µs/step | p99 µs/step | QP solves | median µs/QP | failed | slack | "
          "max |Δδ| vs DAQP |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case, lam, wrong in (("multi-IC, SAC seeds 0-4, λ=12", 12.0, False),
                             ("3 ICs, wrong-way SAC, λ=∞", np.inf, True)):
        ref = None
        for solver in ("daqp", "osqp", "proxsuite", "piqp"):
            if wrong and solver == "proxsuite":
                # measured in a probe: one IC (400 steps) did not finish in 300 s at mu_w(lam_pass) ~ 9e5
                print(f"| {case} | proxsuite | not run (re-probed: one IC, 400 steps, not done in 300 s) | | | | | | |")
                continue
            grid = GRID if not wrong else [(0.4, 0.1), (-0.4, -0.1), (0.0, 0.0)]
            t, d, c, q = run(solver, lam, wrong, seeds=range(5) if not wrong else range(1), grid=grid)
            ref = d if ref is None else ref
            dev = float(np.max(np.abs(d - ref)))
            qmed = f"{np.median(q):.1f}" if len(q) else "–"
            print(f"| {case} | {solver} | {np.median(t):.1f} | {np.percentile(t, 99):.1f} | {c['qp_solves']} | "
                  f"{qmed} | {c['solver_failed']} | {c['slack_active']} | {dev:.1e} |", flush=True)


if __name__ == "__main__":
    main()
