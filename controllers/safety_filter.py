"""The predictive safety filter of Eq. (safetyfilter) as a controller: the paper's blend, made safe.

At every step it solves the QP of `controllers.filter_qp`: the MPC cost plus
mu_w (delta_0 - delta_SAC)^2 under the prediction model, |delta_i| <= delta_max and
|delta_i - delta_{i-1}| <= rate over the whole horizon (the first against the command
applied last step), |e_y| <= e_max softened with an exact penalty, and x_N in X_f
(`controllers.invariant_set`). lambda (from the scheduler, in `obs.lam`) maps to
mu_w = lambda / (2 gamma), monotone: lambda = 0 is the MPC, the unconstrained optimum
is the paper's blend with alpha = lambda / (1 + lambda), and lambda >= `lam_pass`
(default 1e4: mu_w ~ 9e5 on the paper's model)
puts delta_SAC through exactly wherever it is safe and projects it otherwise.

Always an answer, never a silent one: every step reports in its info whether the
slack is active, whether the solver failed and whether the backup acted (the
previous plan shifted, its last input held), and `counters` counts them per episode.

V2X-aware: with `v2x_adapted`, the prediction model comes from the friction estimate
on curves (the brush-tyre linearisation the adapted MPC uses), and e_max and the
rate bound tighten at low reported friction (`LowFrictionTightening`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from controllers.base import Controller, Info, Observation
from controllers.filter_qp import Bounds, FilterQp
from controllers.invariant_set import InvariantSetError, terminal_set
from controllers.mpc import ADAPT_KAPPA_STEP, ADAPT_MU_STEP, MpcWeights, condense
from controllers.params import Params
from controllers.qp_backends import BACKENDS
from controllers.tyre import tyre_model
from controllers.vehicle import DELTA_RATE_MAX_RAD, VehicleParams, discrete_model

LANE_WIDTH_M = 3.5  # a motorway lane
VEHICLE_WIDTH_M = 1.8  # a mid-size car
E_MAX_DEFAULT_M = (LANE_WIDTH_M - VEHICLE_WIDTH_M) / 2.0  # 0.85 m: the body stays inside its lane
SLACK_ACTIVE_TOL = 1e-6  # relative violation above which a step counts as slack active
PASS_TOL_RAD = 1e-6  # |delta - delta_SAC| above which a step counts as an intervention
# slack above which delta_SAC is not passed through at lambda >= lam_pass (the plan with delta_0 = delta_SAC must
# be hard-feasible, not merely within SLACK_ACTIVE_TOL: a pass with s = 7e-7 left the state outside the set)
PASS_SLACK_TOL = 1e-9
Fraction = Annotated[float, Field(gt=0, le=1)]


class LowFrictionTightening(Params):
    """Tighter e_max and rate bound at low reported friction mu (a documented rule, not a physical law).

    With the tightening level t(mu) = clip((mu_full - mu) / (mu_full - mu_floor), 0, 1):

        e_max(mu) = e_max - t e_margin_m,     rate(mu) = rate (1 - t (1 - rate_fraction)).

    Dry (mu >= 0.8): no change; ice (mu <= 0.2): 0.25 m more margin to the lane edge for
    the model error of a saturating tyre, half the steering rate so the slip stays in
    the brush tyre's near-linear range. The level is quantised like the adapted model.
    """

    enabled: bool = True
    mu_full: float = Field(0.8, gt=0)
    mu_floor: float = Field(0.2, ge=0)
    e_margin_m: float = Field(0.25, ge=0)
    rate_fraction: Fraction = 0.5

    def level(self, mu: float | None) -> float:
        if not self.enabled or mu is None or self.mu_full <= self.mu_floor:
            return 0.0
        return float(np.clip((self.mu_full - mu) / (self.mu_full - self.mu_floor), 0.0, 1.0))

    def bounds(self, e_max_m: float, rate_max_rad: float, mu: float | None) -> tuple[float, float]:
        t = self.level(mu)
        return max(e_max_m - t * self.e_margin_m, 0.05), rate_max_rad * (1.0 - t * (1.0 - self.rate_fraction))


class FilterConfig(Params):
    """The scenario's `controller.filter` section (cost weights, horizon and delta_max are `controller.mpc`'s)."""

    e_max_m: float = Field(E_MAX_DEFAULT_M, gt=0)  # lateral bound |e_y| <= e_max over the horizon
    rate_max_rad: float = Field(DELTA_RATE_MAX_RAD, gt=0)  # |delta_k - delta_{k-1}| per step
    lam_pass: float = Field(1e4, gt=0)  # from here on delta_SAC is put through exactly where safe (see solve)
    slack_weight: float = Field(1e3, gt=0)  # rho of the exact penalty rho (1 + mu_w) (s + s^2 / 2) on s
    solver: Literal["daqp", "osqp", "proxsuite", "piqp"] = "daqp"  # by measurement: benchmarks/bench_filter.py
    fast_path: bool = True  # the unconstrained optimum is the QP's when it violates nothing (strictly convex)
    v2x_adapted: bool = False  # also on with controller.mpc.v2x_adapted
    tightening: LowFrictionTightening = LowFrictionTightening()


COUNTERS = ("steps", "qp_solves", "constrained", "interventions", "slack_active", "solver_failed",
            "backup_used", "adapt_fallbacks")


class SafetyFilter:
    """Eq. (safetyfilter) around a SAC controller; reset() zeroes the per-episode `counters`."""

    name = "filter"

    def __init__(self, params: VehicleParams, weights: MpcWeights, sac: Controller,
                 config: FilterConfig = FilterConfig(), v2x_adapted: bool = False) -> None:
        self.params, self.weights, self.sac, self.config = params, weights, sac, config
        self.v2x_adapted = v2x_adapted or config.v2x_adapted
        self.nominal = self._build(discrete_model(params), None)
        self._models: dict[tuple, FilterQp] = {}
        self._z = np.zeros(4 + weights.horizon + 2)
        self._z[-1] = 1.0
        self._plan: np.ndarray | None = None
        self._counts = dict.fromkeys(COUNTERS, 0)

    @property
    def counters(self) -> dict[str, int]:
        """Per-episode counts as `filter_<count>`, as the MPC's are `mpc_<count>` (one vocabulary in metrics)."""
        return {f"filter_{key}": value for key, value in self._counts.items()}

    def reset(self) -> None:
        self.sac.reset()
        self._plan = None
        self._counts = dict.fromkeys(COUNTERS, 0)

    # ------------------------------------------------------------ models
    def _build(self, model, mu: float | None) -> FilterQp:
        w, c = self.weights, self.config
        e_max, rate = c.tightening.bounds(c.e_max_m, c.rate_max_rad, mu) if self.v2x_adapted else (
            c.e_max_m, c.rate_max_rad)
        bounds = Bounds(w.delta_max_rad, rate, e_max)
        tset = terminal_set(model, w.q_diag, w.r, w.r_d, e_max, w.delta_max_rad, rate)
        return FilterQp(model, condense(model, w), tset, bounds, c.slack_weight)

    def select(self, obs: Observation) -> FilterQp:
        """The QP for this step: nominal, or (v2x_adapted) the friction estimate's model and bounds."""
        mu = obs.mu_estimate
        if not self.v2x_adapted or mu is None:
            return self.nominal
        kappa = float(obs.kappa_preview[0])
        mu_key = round(mu / ADAPT_MU_STEP)
        kappa_key = round(kappa / ADAPT_KAPPA_STEP)
        key = (kappa_key, mu_key)
        qp = self._models.get(key)
        if qp is None:
            mu_q = max(mu_key * ADAPT_MU_STEP, ADAPT_MU_STEP)
            model = discrete_model(self.params) if kappa_key == 0 else tyre_model(
                self.params, kappa_key * ADAPT_KAPPA_STEP, mu_q)
            try:
                qp = self._build(model, mu_q)
            except (np.linalg.LinAlgError, InvariantSetError):
                # the reported friction cannot hold this curve: no steady state to work about; keep the
                # nominal model, with the tightened bounds, and count it
                self._counts["adapt_fallbacks"] += 1
                qp = self._build(discrete_model(self.params), mu_q)
            self._models[key] = qp
        return qp

    def _stack(self, obs: Observation) -> np.ndarray:
        n = self.weights.horizon
        z = self._z
        z[:4] = obs.x
        k = obs.kappa_preview
        m = min(len(k), n)
        z[4 : 4 + m] = k[:m]
        z[4 + m : 4 + n] = k[m - 1]  # hold the last known curvature beyond the preview
        z[-2] = obs.delta_prev_rad
        return z

    # ------------------------------------------------------------ the step
    def solve(self, obs: Observation, delta_sac: float) -> tuple[np.ndarray, float, dict[str, bool]]:
        """The filtered plan U, its slack s and the step's flags (constrained, solver_failed, backup_used).

        lambda >= lam_pass: delta_SAC itself is tried first (delta_0 fixed, MPC cost for the rest);
        if that plan needs no slack (s <= PASS_SLACK_TOL) it is applied exactly, else the QP with
        mu_w(lam_pass) projects it.
        Both solves use mu_w(lam_pass) (with delta_0 fixed the SAC term is a constant), so the
        solver keeps one Hessian and its warm start across them.
        """
        qp = self._last_qp = self.select(obs)
        z = self._stack(obs)
        lam = float(obs.lam)
        passing = lam >= self.config.lam_pass
        alpha = 1.0 if passing else lam / (1.0 + lam)
        qp.prepare(z)
        flags = {"constrained": False, "solver_failed": False, "backup_used": False}
        if self.config.fast_path and qp.first_input_admissible(alpha, delta_sac, z[-2]):
            u = qp.unconstrained(alpha, delta_sac)
            if qp.satisfied():
                return u, 0.0, flags
        flags["constrained"] = True
        b = qp.bounds
        mu_w = qp.mu_w_of(min(lam, self.config.lam_pass))
        if passing and abs(delta_sac) <= b.delta_max_rad and abs(delta_sac - z[-2]) <= b.rate_max_rad:
            qp.fix_first(delta_sac)
            try:
                w, ok = self._qp_solve(qp, mu_w, delta_sac)
            finally:
                qp.fix_first(None)
            if ok and w[-1] <= PASS_SLACK_TOL:
                return w[:-1], max(float(w[-1]), 0.0), flags
        w, ok = self._qp_solve(qp, mu_w, delta_sac)
        if ok:
            return w[:-1], max(float(w[-1]), 0.0), flags
        flags["solver_failed"] = flags["backup_used"] = True
        return self._backup(obs), float("nan"), flags

    def _qp_solve(self, qp: FilterQp, mu_w: float, delta_sac: float) -> tuple[np.ndarray, bool]:
        """One solve of the prepared QP (bounds as `qp.lower`, `qp.upper` hold them now)."""
        h = qp.objective(mu_w, delta_sac)
        if qp.backend is None:
            qp.backend = BACKENDS[self.config.solver]()
            qp.backend.setup(h, qp.f, qp.a, qp.lower, qp.upper)
        qp.mu_w = mu_w
        self._counts["qp_solves"] += 1
        w, ok = qp.backend.solve(h, qp.f, qp.lower, qp.upper)
        return w, bool(ok and np.isfinite(w).all())

    def _backup(self, obs: Observation) -> np.ndarray:
        """The previous plan shifted by one step, its last input held (or delta_prev held at the start)."""
        if self._plan is None:
            return np.full(self.weights.horizon, obs.delta_prev_rad)
        return np.concatenate([self._plan[1:], self._plan[-1:]])

    def act(self, obs: Observation) -> tuple[float, Info]:
        delta_sac, info_sac = self.sac.act(obs)
        delta, info = self.filter(obs, delta_sac)
        return delta, {**info_sac, **info}

    def filter(self, obs: Observation, delta_sac: float) -> tuple[float, Info]:
        """The certified command for a proposed learned command delta_SAC (the safety-filter interface)."""
        u, slack, flags = self.solve(obs, delta_sac)
        b = self._last_qp.bounds
        # exact bounds on the output whatever the solver returned (it is within its tolerance)
        lo = max(-b.delta_max_rad, obs.delta_prev_rad - b.rate_max_rad)
        hi = min(b.delta_max_rad, obs.delta_prev_rad + b.rate_max_rad)
        delta = min(max(float(u[0]), lo), hi) if lo <= hi else float(np.clip(obs.delta_prev_rad, -b.delta_max_rad,
                                                                              b.delta_max_rad))
        while abs(delta - obs.delta_prev_rad) > b.rate_max_rad:  # the bound also in floating point: step by ulps
            delta = float(np.nextafter(delta, obs.delta_prev_rad))
        u = u.copy()
        u[0] = delta
        self._plan = u
        finite = math.isfinite(slack)
        slack_active = finite and slack > SLACK_ACTIVE_TOL
        intervention = delta - delta_sac
        counts = self._counts
        counts["steps"] += 1
        counts["constrained"] += flags["constrained"]
        counts["interventions"] += abs(intervention) > PASS_TOL_RAD
        counts["slack_active"] += slack_active
        counts["solver_failed"] += flags["solver_failed"]
        counts["backup_used"] += flags["backup_used"]
        return delta, {"delta_sac": delta_sac, "intervention": intervention,
                       "slack": slack if finite else 0.0, "slack_active": slack_active,
                       "constrained": flags["constrained"], "solver_failed": flags["solver_failed"],
                       "backup_used": flags["backup_used"], "e_max_m": b.e_max_m, "rate_max_rad": b.rate_max_rad}
