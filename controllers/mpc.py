"""The paper's constrained linear MPC (MPC section), condensed, with an exact fast path.

Eq. (mpccost): min_U sum_{i<N} x_i'Q x_i + R d_i^2 + R_d (d_i - d_{i-1})^2 + x_N'Q_f x_N
subject to X = Phi x0 + Gamma U + Gamma_k K, |d_i| <= 0.4, |d_i - d_{i-1}| <= 0.15,
d_{-1} = the previous command. K is the curvature preview over the horizon, a known
disturbance (zero on straight roads). On a curve the states and inputs are weighed
as deviations from the steady cornering solution (x_ss(kappa_i), d_ss(kappa_i)),
which is linear in kappa, so a constant curve leaves no standing error; with
K = 0 the cost is exactly Eq. (mpccost).

The QP is set up once in OSQP; each step updates only q, l and u. Fast path: the
unconstrained minimiser U* = G [x0; K; d_{-1}] is the QP's optimum whenever it
satisfies every constraint (the QP is strictly convex), so OSQP runs only when a
constraint would be active.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Annotated, Literal

import numpy as np
import osqp
from pydantic import Field
from scipy import sparse

from controllers.base import Info, Observation
from controllers.params import Params
from controllers.tyre import tyre_model
from controllers.vehicle import (
    DELTA_MAX_RAD,
    DELTA_RATE_MAX_RAD,
    DiscreteModel,
    VehicleParams,
    discrete_model,
    steady_state,
)

NonNegative = Annotated[float, Field(ge=0)]
Weight = Annotated[float, Field(ge=0, le=1e6)]  # beyond that the QP's conditioning, not the weight, decides


class MpcWeights(Params):
    """The MPC section's horizon, weights (Q = Q_f = diag(14, 5, 1, 2), R = 0.06, R_d = 1.5) and limits."""

    horizon: int = Field(15, ge=1, le=200)
    q_diag: tuple[Weight, Weight, Weight, Weight] = (14.0, 5.0, 1.0, 2.0)
    qf_diag: tuple[Weight, Weight, Weight, Weight] = (14.0, 5.0, 1.0, 2.0)
    r: float = Field(0.06, ge=1e-6, le=1e6)
    r_d: Weight = 1.5
    delta_max_rad: float = Field(DELTA_MAX_RAD, gt=0, le=1.5)
    delta_rate_max_rad: float = Field(DELTA_RATE_MAX_RAD, gt=0, le=1.5)


class MpcConfig(MpcWeights):
    """The scenario's `controller.mpc` section: weights plus how the QP is solved."""

    solver: Literal["fast", "osqp"] = "fast"
    osqp: Literal["tight", "defaults"] = "tight"
    v2x_adapted: bool = False  # prediction model from the V2X friction estimate (see MpcController)


@dataclass(frozen=True)
class OsqpSettings:
    """Tight tolerances plus polishing so OSQP returns the exact active-set solution."""

    eps_abs: float = 1e-9
    eps_rel: float = 1e-9
    polishing: bool = True
    check_termination: int = 5
    max_iter: int = 20000
    extra: dict = field(default_factory=dict)

    def as_kwargs(self) -> dict:
        kw = dict(eps_abs=self.eps_abs, eps_rel=self.eps_rel, polishing=self.polishing,
                  check_termination=self.check_termination, max_iter=self.max_iter)
        kw.update(self.extra)
        return kw


@dataclass(frozen=True)
class CondensedQp:
    """H = 2(Gamma'Qb Gamma + R I + R_d D'D); q = linear @ z; constraints C U in [-bound, bound] + shift d_prev.

    z = [x0; K; d_prev; 1]: state, curvature preview, previous command, and the constant
    of an affine (linearised-tyre) model.
    """

    hessian: np.ndarray  # (N, N)
    linear: np.ndarray  # (N, 4 + N + 2): q = linear @ z
    constraint: np.ndarray  # (2N, N): [I; D]
    bound: np.ndarray  # (2N,) symmetric bounds before the d_prev shift
    bound_shift: np.ndarray  # (2N,) times d_prev: the first rate row is d_0 - d_prev
    gain: np.ndarray  # (N, 4 + N + 2): unconstrained U* = gain @ z
    constraint_gain: np.ndarray  # (2N, 4 + N + 2): C U* - bound_shift d_prev


@lru_cache(maxsize=64)
def _horizon_arrays(n: int, q_diag: tuple[float, ...], qf_diag: tuple[float, ...]):
    """What condense needs of the horizon and state weights alone (read-only: shared by every model).

    Block indices of the lower triangle; Q-bar, which weights x_1..x_{N-1} by Q and x_N by Q_f
    (x_0's term is a constant); D with (D U)_i = d_i - d_{i-1}, d_{-1} entering via e_0.
    """
    rows, cols = np.tril_indices(n)
    qbar = np.diag(np.concatenate([np.tile(q_diag, n - 1), qf_diag]))
    diff = np.eye(n) - np.eye(n, k=-1)
    e0 = np.zeros(n)
    e0[0] = 1.0
    for a in (rows, cols, qbar, diff, e0):
        a.flags.writeable = False
    return rows, cols, qbar, diff, e0


def condense(model: DiscreteModel, w: MpcWeights) -> CondensedQp:
    """Build the condensed QP of Eq. (mpccost) with Phi, Gamma of Eq. (phi-gamma).

    On a curve the cost is taken about the model's steady cornering solution, which is
    linear in kappa plus (for an affine model) a constant: x_ss = kappa x_u + x_c.
    """
    n = w.horizon
    delta_u, x_u = steady_state(replace(model, d=None), 1.0)
    delta_c, x_c = steady_state(model, 0.0)
    a = model.A
    dconst = np.zeros(4) if model.d is None else model.d
    powers = [np.eye(4)]
    for _ in range(n):
        powers.append(a @ powers[-1])
    stack = np.stack(powers)  # A^0 .. A^N
    phi = stack[1:].reshape(4 * n, 4)
    # block (i, j) of Gamma is A^(i-j) B for j <= i (x_{i+1} from d_j); the same for E and d
    ab, ae, ad = stack[:n] @ model.B, stack[:n] @ model.E, stack[:n] @ dconst
    rows, cols, qbar, diff, e0 = _horizon_arrays(n, tuple(w.q_diag), tuple(w.qf_diag))

    def toeplitz(col_blocks: np.ndarray) -> np.ndarray:
        blocks = np.zeros((n, n, 4))
        blocks[rows, cols] = col_blocks[rows - cols]
        return blocks.transpose(0, 2, 1).reshape(4 * n, n)

    gamma, gamma_k = toeplitz(ab), toeplitz(ae)
    offset = np.cumsum(ad, axis=0).reshape(4 * n)  # predicted states' response to the constant d
    gq = gamma.T @ qbar  # the left factor of every product below (a @ b @ c is (a @ b) @ c): computed once
    hessian = 2.0 * (gq @ gamma + w.r * np.eye(n) + w.r_d * diff.T @ diff)
    hessian = 0.5 * (hessian + hessian.T)
    # references: x_{i+1} against x_ss(kappa_{min(i+1, N-1)}), d_i against d_ss(kappa_i)
    x_ref = np.zeros((4 * n, n))
    for i in range(n):
        x_ref[4 * i : 4 * i + 4, min(i + 1, n - 1)] = x_u
    k_block = gq @ (gamma_k - x_ref) - w.r * delta_u * np.eye(n)
    const = gq @ (offset - np.tile(x_c, n)) - w.r * delta_c * np.ones(n)
    linear = 2.0 * np.column_stack([gq @ phi, k_block, -w.r_d * diff.T @ e0, const])
    constraint = np.vstack([np.eye(n), diff])
    bound = np.concatenate([np.full(n, w.delta_max_rad), np.full(n, w.delta_rate_max_rad)])
    bound_shift = np.concatenate([np.zeros(n), e0])
    gain = -np.linalg.solve(hessian, linear)
    constraint_gain = constraint @ gain
    constraint_gain[:, -2] -= bound_shift
    return CondensedQp(hessian, linear, constraint, bound, bound_shift, gain, constraint_gain)


@lru_cache(maxsize=2048)  # ~20 KB a cell: the process keeps the cells of ~2 000 (kappa, mu) pairs
def adapted_qp(params: VehicleParams, weights: MpcWeights, kappa_cell: int, mu_cell: int) -> CondensedQp | None:
    """The condensed QP of the brush-tyre model at one (curvature, friction) cell; None if that friction
    cannot hold that curve (an axle saturates: there is no steady state to regulate about).

    A pure function of its arguments, so one process shares it across controllers and episodes (a study
    runs many episodes per worker); its arrays are read-only.
    """
    model = tyre_model(params, kappa_cell * ADAPT_KAPPA_STEP, max(mu_cell * ADAPT_MU_STEP, ADAPT_MU_STEP))
    try:
        qp = condense(model, weights)
    except np.linalg.LinAlgError:
        return None
    for array in vars(qp).values():
        array.flags.writeable = False
    return qp


def upper_triangle(h: np.ndarray) -> sparse.csc_matrix:
    """OSQP's P: the full upper triangle, zeros kept, so every model has the same sparsity pattern."""
    rows, cols = np.triu_indices(len(h))
    return sparse.csc_matrix((h[rows, cols], (rows, cols)), shape=h.shape)


# V2X-adapted prediction models are condensed once per (curvature, friction) cell of this size
ADAPT_KAPPA_STEP = 5e-5  # 1/m
ADAPT_MU_STEP = 0.02


class MpcController:
    """Condensed linear MPC; `solver='fast'` (exact fast path, OSQP when a constraint binds) or 'osqp'.

    With `v2x_adapted`, a friction estimate in the observation replaces the nominal
    prediction model on curves by the brush-tyre linearisation the plant uses
    (`controllers.tyre.tyre_model`) at the current curvature and the reported friction.
    """

    name = "mpc"

    def __init__(
        self,
        params: VehicleParams,
        weights: MpcWeights = MpcWeights(),
        solver: str = "fast",
        osqp_settings: OsqpSettings | None = OsqpSettings(),
        v2x_adapted: bool = False,
    ) -> None:
        if solver not in ("fast", "osqp"):
            raise ValueError(f"solver must be 'fast' or 'osqp', got {solver!r}")
        self.params, self.weights, self.solver, self.v2x_adapted = params, weights, solver, v2x_adapted
        self.nominal = condense(discrete_model(params), weights)
        self.qp = self.nominal  # the model of the last solve
        self._osqp_qp = self.nominal  # the model OSQP holds (updated only when OSQP is needed)
        self._adapted: dict[tuple[int, int], CondensedQp | None] = {}  # None: that friction cannot hold the curve
        n = weights.horizon
        self._z = np.zeros(4 + n + 2)
        self._z[-1] = 1.0
        self._osqp = osqp.OSQP()
        settings = {} if osqp_settings is None else osqp_settings.as_kwargs()
        with contextlib.redirect_stdout(io.StringIO()):
            self._osqp.setup(
                P=upper_triangle(self.qp.hessian),
                q=np.zeros(n),
                A=sparse.csc_matrix(self.qp.constraint),
                l=-self.qp.bound,
                u=self.qp.bound,
                verbose=False,
                **settings,
            )
        self.reset()

    def reset(self) -> None:
        """Zero the per-episode counters (the condensed models stay cached: they depend on no state)."""
        self.osqp_solves = 0
        self.osqp_failures = 0
        self.adapt_fallbacks = 0
        self._step_failed = self._step_fell_back = False

    @property
    def counters(self) -> dict[str, int]:
        """Steps that needed OSQP, steps whose OSQP solve failed (the hold fallback acted) and steps whose
        V2X-adapted model could not be built (the nominal model acted)."""
        return {"mpc_osqp_solves": self.osqp_solves, "mpc_osqp_failures": self.osqp_failures,
                "mpc_adapt_fallbacks": self.adapt_fallbacks}

    def _stack(self, obs: Observation) -> np.ndarray:
        n = self.weights.horizon
        z = self._z
        z[:4] = obs.x
        k = obs.kappa_preview
        if len(k) >= n:
            z[4 : 4 + n] = k[:n]
        else:  # hold the last known curvature beyond the preview
            z[4 : 4 + len(k)] = k
            z[4 + len(k) : 4 + n] = k[-1]
        z[-2] = obs.delta_prev_rad
        return z

    def _select_model(self, obs: Observation) -> CondensedQp:
        kappa = float(obs.kappa_preview[0])
        if not self.v2x_adapted or obs.mu_estimate is None or kappa == 0.0:
            return self.nominal
        key = (round(kappa / ADAPT_KAPPA_STEP), round(obs.mu_estimate / ADAPT_MU_STEP))
        if key not in self._adapted:
            self._adapted[key] = adapted_qp(self.params, self.weights, *key)
        qp = self._adapted[key]
        if qp is None:  # fall back to the nominal model, and count every step it does
            self.adapt_fallbacks += 1
            self._step_fell_back = True
            return self.nominal
        return qp

    def solve(self, obs: Observation) -> tuple[np.ndarray, bool]:
        """The optimal input sequence U and whether OSQP was needed (a constraint binds)."""
        z = self._stack(obs)
        self._step_failed = self._step_fell_back = False
        qp = self.qp = self._select_model(obs)
        if self.solver == "fast":
            u_star = np.dot(qp.gain, z)  # np.dot: @'s BLAS call without the gufunc set-up
            if (np.abs(np.dot(qp.constraint_gain, z)) <= qp.bound).all():
                return u_star, False
        if qp is not self._osqp_qp:
            self._osqp_qp = qp
            self._osqp.update(Px=upper_triangle(qp.hessian).data)
        shift = qp.bound_shift * z[-2]
        self._osqp.update(q=qp.linear @ z, l=shift - qp.bound, u=shift + qp.bound)
        with contextlib.redirect_stdout(io.StringIO()):
            res = self._osqp.solve(raise_error=False)
        self.osqp_solves += 1
        if res.info.status_val not in (1, 2):  # solved / solved inaccurate
            self.osqp_failures += 1
            self._step_failed = True
            # never apply an uncertified action silently: fall back to holding within the rate limit
            fallback = np.full(self.weights.horizon, np.clip(z[-2], -self.weights.delta_max_rad,
                                                             self.weights.delta_max_rad))
            return fallback, True
        return np.asarray(res.x), True

    def act(self, obs: Observation) -> tuple[float, Info]:
        u, active = self.solve(obs)
        delta = float(u[0])
        return delta, {"delta_mpc": delta, "qp_active": active, "mpc_adapted": self.qp is not self.nominal,
                       "mpc_osqp_failed": self._step_failed, "mpc_adapt_fallback": self._step_fell_back}
