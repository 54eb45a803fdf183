"""Shared pieces of the safety-filter tests: the nominal loop, feasible random states, SAC command modes."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from controllers.base import Observation
from controllers.mpc import MpcWeights
from controllers.sac.inference import SacActor
from controllers.sac.policy import SacController
from controllers.safety_filter import SLACK_ACTIVE_TOL, FilterConfig, SafetyFilter
from controllers.vehicle import DELTA_MAX_RAD, VehicleParams, discrete_model

PARAMS = VehicleParams()
MODEL = discrete_model(PARAMS)
N = MpcWeights().horizon
STRAIGHT = np.zeros(N)


def make_filter(config: FilterConfig = FilterConfig(), seed: int = 0, v2x_adapted: bool = False) -> SafetyFilter:
    """The filter around the committed SAC actor of `seed`."""
    sac = SacController(SacActor.for_seed(seed), PARAMS)
    return SafetyFilter(PARAMS, MpcWeights(), sac, config, v2x_adapted=v2x_adapted)


def obs(x, delta_prev=0.0, lam=12.0, kappa=STRAIGHT, mu=None) -> Observation:
    return Observation(x=np.asarray(x, dtype=float), delta_prev_rad=float(delta_prev), kappa_preview=kappa,
                       lam=lam, mu_estimate=mu)


def feasible_states(f: SafetyFilter, count: int, rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """`count` random (x0, delta_prev) inside the filter's feasible set (the hard QP has a solution).

    Drawn uniformly from a box wider than the set; kept when the exact-penalty QP (fast path
    off) needs no slack, which for an exact penalty is feasibility of the hard problem.
    """
    lo = np.array([-0.85, -0.25, -1.5, -1.0, -DELTA_MAX_RAD])
    hi = -lo
    out = []
    while len(out) < count:
        v = rng.uniform(lo, hi)
        f.reset()
        _, slack, flags = f.solve(obs(v[:4], v[4], lam=0.0), 0.0)
        if not flags["solver_failed"] and slack <= SLACK_ACTIVE_TOL:
            out.append((v[:4], float(v[4])))
    return out


def sac_command(mode: str, x: np.ndarray, plan: np.ndarray | None, rng: np.random.Generator) -> float:
    """random: uniform on [-delta_max, delta_max]; wrong_way: +-delta_max pushing e_y further out
    (positive steering raises v_y and r, so e_y); adversarial: +-delta_max against the filter's own next input."""
    if mode == "random":
        return float(rng.uniform(-DELTA_MAX_RAD, DELTA_MAX_RAD))
    if mode == "wrong_way":
        return DELTA_MAX_RAD if x[0] >= 0 else -DELTA_MAX_RAD
    nxt = 0.0 if plan is None else plan[1]
    return -DELTA_MAX_RAD if nxt >= 0 else DELTA_MAX_RAD


def run_nominal(f: SafetyFilter, x0, delta_prev, steps, mode, lam, rng, commands=None):
    """Closed loop on the nominal model; returns (max slack, worst |delta|, worst |d delta|, max |e_y|, counters).

    random: the trajectory's commands are `commands`, or drawn from rng at once (the same numbers, in
    the same order, as one Generator.uniform draw per step, and the generator ends in the same state).
    """
    x, d = np.array(x0, dtype=float), float(delta_prev)
    f.reset()
    if mode == "random" and commands is None:
        commands = rng.uniform(-DELTA_MAX_RAD, DELTA_MAX_RAD, size=steps)
    drawn = None if commands is None else list(commands)
    slack = big_d = big_dd = big_ey = 0.0
    step = MODEL.step
    for k in range(steps):
        ds = drawn[k] if drawn is not None else sac_command(mode, x, f._plan, rng)
        big_ey = max(big_ey, abs(float(x[0])))
        d_new, info = f.filter(Observation(x=x, delta_prev_rad=d, kappa_preview=STRAIGHT, lam=lam), ds)
        slack = max(slack, info["slack"])
        big_d = max(big_d, abs(d_new))
        big_dd = max(big_dd, abs(d_new - d))
        d = d_new
        x = step(x, d)
    return np.array([slack, big_d, big_dd, big_ey]), f.counters


TOTALS = ("slack_active", "solver_failed", "backup_used", "constrained")


def run_chunk(mode: str, lam: float, states, steps: int, commands) -> tuple[np.ndarray, dict[str, int]]:
    """run_nominal from each state in turn with one filter; the worst values and the summed counters."""
    f = make_filter()
    worst = np.zeros(4)
    totals = dict.fromkeys(TOTALS, 0)
    for i, (x0, dp) in enumerate(states):
        w, counts = run_nominal(f, x0, dp, steps, mode, lam, None, None if commands is None else commands[i])
        worst = np.maximum(worst, w)
        for key in totals:
            totals[key] += counts[f"filter_{key}"]
    return worst, totals


def run_states(mode: str, lam: float, states, steps: int, rng: np.random.Generator, workers: int
               ) -> tuple[np.ndarray, dict[str, int]]:
    """run_nominal from every state, in `workers` processes (fixed contiguous chunks, so deterministic).

    random: every trajectory's commands are drawn here first, state after state, which are the numbers
    a draw per step in one loop over the states would give.
    """
    commands = rng.uniform(-DELTA_MAX_RAD, DELTA_MAX_RAD, size=(len(states), steps)) if mode == "random" else None
    bounds = np.linspace(0, len(states), max(workers, 1) + 1).astype(int)
    jobs = [(mode, lam, states[a:b], steps, None if commands is None else commands[a:b])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    if len(jobs) == 1:
        parts = [run_chunk(*jobs[0])]
    else:
        ctx = multiprocessing.get_context("forkserver")  # never fork a process that may hold SUMO or Zenoh threads
        with ProcessPoolExecutor(max_workers=len(jobs), mp_context=ctx) as pool:
            parts = list(pool.map(run_chunk, *zip(*jobs, strict=True)))
    worst = np.max([w for w, _ in parts], axis=0)
    return worst, {key: sum(t[key] for _, t in parts) for key in TOTALS}
