"""The QP of Eq. (safetyfilter) for one prediction model and one set of bounds, in condensed form.

Decision w = (U, s): the steering plan U = (delta_0 .. delta_{N-1}) and one slack s >= 0
(an L-infinity relaxation of every state constraint, in units of its own bound):

    min  1/2 U'(H + 2 mu_w e0 e0')U + (q(z) - 2 mu_w delta_SAC e0)'U + rho (1 + mu_w) (s + 1/2 s^2)
    s.t. |delta_i| <= delta_max,  |delta_i - delta_{i-1}| <= rate  (delta_{-1} = the command applied last step),
         |e_y,i| <= e_max (1 + s)          i = 1..N,
         H_f (xi_N - xi_ss) <= f + s       xi_N = (x_N, delta_{N-1}), x_N in X_f (`invariant_set`).

H and q(z) are the MPC's (`controllers.mpc.condense`, z = [x0; kappa_0..kappa_{N-1};
delta_prev; 1]), so on a curve the cost is about the steady cornering solution and
so is the terminal set (xi_ss at the last previewed curvature, scaled by
f = 1 - |delta_ss| / delta_max). The state constraints are softened with an exact
penalty: for rho (1 + mu_w) above the multipliers of the hard problem, s = 0 whenever the hard
QP is feasible, and the soft QP is always feasible (U = delta_prev held is). The quadratic
part has the linear part's weight, so the slack's unconstrained minimiser is s = -1 whatever
mu_w. A dual active-set solver (DAQP) works on v = R w + R^-T f (H = R'R); a slack weight
rho (1 + mu_w) ~ 9e8 (lambda = inf) over a fixed quadratic weight eps = 1e-2 (before) put the
slack's coordinate of v at ~ rho (1 + mu_w) / sqrt(eps) ~ 9e9, and the rows, evaluated in v,
cancelled to ~1e-5 absolute error: "solved" plans that broke |e_y| <= e_max by up to 2e-5 m
with s = 0, so the next state was outside the feasible set (issue 14; tests/test_safety_filter.py).

The SAC weight is mu_w = lambda / (2 gamma), gamma = (H^-1)_00. Then, where no
constraint binds, the optimum is the paper's blend in its first input,

    delta_0 = (1 - alpha) delta_MPC + alpha delta_SAC,  alpha = lambda / (1 + lambda),

(U* = U_MPC + alpha H^-1 e0 (delta_SAC - delta_MPC) / gamma, Sherman-Morrison), so
lambda -> 0 is the MPC and lambda -> inf passes delta_SAC through wherever it is safe;
the filter changes the blend only where it would break a constraint.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from controllers.invariant_set import TerminalSet
from controllers.mpc import CondensedQp
from controllers.vehicle import DiscreteModel, steady_state


@dataclass(frozen=True)
class Bounds:
    """The bounds of one filter QP (after any low-friction tightening)."""

    delta_max_rad: float
    rate_max_rad: float
    e_max_m: float


def prediction(model: DiscreteModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    """x_{i+1} = S_z[i] z + S_u[i] U for i = 0..N-1, z = [x0; kappa_0..kappa_{N-1}; delta_prev; 1].

    Returns S_z (N, 4, 4 + N + 2) and S_u (N, 4, N), by stepping Eq. (linmodel) on the columns.
    """
    nz = 4 + n + 2
    dconst = np.zeros(4) if model.d is None else model.d
    s_z = np.zeros((4, nz))
    s_z[:, :4] = np.eye(4)
    s_u = np.zeros((4, n))
    out_z, out_u = np.zeros((n, 4, nz)), np.zeros((n, 4, n))
    for i in range(n):
        s_z = model.A @ s_z
        s_z[:, 4 + i] += model.E
        s_z[:, -1] += dconst
        s_u = model.A @ s_u
        s_u[:, i] += model.B
        out_z[i], out_u[i] = s_z, s_u
    return out_z, out_u


class FilterQp:
    """The matrices of the filter QP for one model, its condensed MPC cost, its X_f and its bounds."""

    def __init__(self, model: DiscreteModel, cqp: CondensedQp, tset: TerminalSet, bounds: Bounds,
                 slack_weight: float) -> None:
        n = len(cqp.hessian)
        self.n, self.cqp, self.tset, self.bounds = n, cqp, tset, bounds
        self.delta_unit, x_unit = steady_state(replace(model, d=None), 1.0)
        self.delta_const, x_const = steady_state(model, 0.0)
        h_inv_e0 = np.linalg.solve(cqp.hessian, np.eye(n)[0])
        self.gamma = float(h_inv_e0[0])  # (H^-1)_00: 1 / the Schur complement of delta_0
        self.blend_direction = h_inv_e0 / self.gamma  # dU*/d(delta_0) along the unconstrained optimum
        s_z, s_u = prediction(model, n)
        nz = s_z.shape[2]
        # terminal state xi_N = (x_N, delta_{N-1}) and its steady state xi_ss(kappa_{N-1}) as maps of (z, U)
        t_u = np.vstack([s_u[-1], np.eye(n)[-1]])
        t_z = np.vstack([s_z[-1], np.zeros(nz)])
        ss = np.zeros((5, nz))
        ss[:, 4 + n - 1] = [*x_unit, self.delta_unit]
        ss[:, -1] = [*x_const, self.delta_const]
        hf = tset.H
        mf = len(hf)
        diff = np.eye(n) - np.eye(n, k=-1)
        ey_u, ey_z = s_u[:, 0, :], s_z[:, 0, :]
        e = bounds.e_max_m
        # general rows on w = (U, s): rate (N), e_y upper (N), e_y lower (N), terminal (m_f)
        self.a = np.block([
            [diff, np.zeros((n, 1))],
            [ey_u, -e * np.ones((n, 1))],
            [ey_u, e * np.ones((n, 1))],
            [hf @ t_u, -np.ones((mf, 1))],
        ])
        self._a_u = np.ascontiguousarray(self.a[:, :-1])
        self.rhs_z = np.vstack([ey_z, hf @ (t_z - ss)])  # the z-dependent part of the e_y and terminal rows
        self.m_f = mf
        r, inf_n = bounds.rate_max_rad, np.full(n, np.inf)
        self._lo = np.concatenate([np.full(n, -r), -inf_n, np.full(n, -e), np.full(mf, -np.inf)])
        self._up = np.concatenate([np.full(n, r), np.full(n, e), inf_n, np.zeros(mf)])
        self.lb = np.concatenate([np.full(n, -bounds.delta_max_rad), [0.0]])
        self.ub = np.concatenate([np.full(n, bounds.delta_max_rad), [np.inf]])
        self.hessian = np.zeros((n + 1, n + 1))
        self.hessian[:n, :n] = cqp.hessian
        self.slack_weight = slack_weight
        self.backend = None  # the solver workspace for this QP, set up on first use
        self.mu_w = None  # the SAC weight the backend's Hessian holds
        # per-step work, in place (see prepare). The solver's bounds are stacked, box of w first (DAQP's
        # layout): lower <= [w; A w] <= upper, each the constant part minus a linear map of z, so that
        # one product zmap @ z gives all of them, the linear cost q(z) and the unconstrained plan
        # [U_MPC; 0; A U_MPC] in the same layout (for the fast-path check)
        nb, m = n + 1, len(self.a)
        self._upper0 = np.concatenate([self.ub, self._up])
        self._lower0 = np.concatenate([self.lb, self._lo])
        self._upper0[nb + 3 * n :] = 1.0  # the terminal rows at scale f = 1 (prepare adds f - 1)
        shift = np.zeros((nb + m, nz))  # z -> what the bounds lose: the e_y rows' c(z), the terminal rows' c(z)
        shift[nb, -2] = -1.0  # the first rate row is delta_0 - delta_prev
        shift[nb + n : nb + 2 * n] = ey_z
        shift[nb + 3 * n :] = self.rhs_z[n:]
        shift_lo = np.zeros_like(shift)
        shift_lo[nb, -2] = -1.0
        shift_lo[nb + 2 * n : nb + 3 * n] = ey_z
        plan = np.vstack([cqp.gain, np.zeros((1, nz)), self._a_u @ cqp.gain])
        self._zmap = np.vstack([plan, cqp.linear, shift, shift_lo])
        self._direction = np.concatenate([self.blend_direction, [0.0], self._a_u @ self.blend_direction])
        self._seg = (nb + m, nb + m + n, 2 * (nb + m) + n)  # ends of plan, q, shift in zmap @ z
        self.lower, self.upper = self._lower0.copy(), self._upper0.copy()
        self.f = np.zeros(n + 1)
        self._plan0 = np.zeros(nb + m)
        self._q0 = 0.0

    def prepare(self, z: np.ndarray) -> None:
        """Fill the step's bounds (`lower`, `upper`), q(z) (in `f`) and the unconstrained MPC plan at z."""
        e_plan, e_q, e_shift = self._seg
        v = self._zmap @ z
        self._plan0 = v[:e_plan]
        self.f[:-1] = v[e_plan:e_q]
        self._q0 = float(v[e_plan])
        np.subtract(self._upper0, v[e_q:e_shift], out=self.upper)
        np.subtract(self._lower0, v[e_shift:], out=self.lower)
        scale = self.terminal_scale(float(z[4 + self.n - 1]))
        if scale != 1.0:
            self.upper[self.n + 1 + 3 * self.n :] += scale - 1.0

    def fix_first(self, value: float | None) -> None:
        """Fix delta_0 = value in the box (None: back to |delta_0| <= delta_max)."""
        d = self.bounds.delta_max_rad
        self.lower[0], self.upper[0] = (-d, d) if value is None else (value, value)

    def mu_w_of(self, lam_eff: float) -> float:
        """mu_w(lambda) = lambda / (2 gamma): the unconstrained first input is the paper's blend."""
        return lam_eff / (2.0 * self.gamma)

    def terminal_scale(self, kappa_end: float) -> float:
        """f = 1 - |delta_ss(kappa)| / delta_max (>= 0): X_f shrunk to the steering left about the curve."""
        delta_ss = kappa_end * self.delta_unit + self.delta_const
        return max(0.0, 1.0 - abs(delta_ss) / self.bounds.delta_max_rad)

    def row_bounds(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """l, u of the general rows at z (copies)."""
        self.prepare(z)
        o = self.n + 1
        return self.lower[o:].copy(), self.upper[o:].copy()

    def objective(self, mu_w: float, delta_sac: float) -> np.ndarray | None:
        """Complete f (after prepare) for mu_w and delta_SAC; H_w if mu_w differs from the backend's, else None."""
        # rho grows with mu_w as the hard problem's multipliers do (the SAC term's gradient is 2 mu_w |d_0 - d_SAC|);
        # the slack's quadratic weight equals its linear one (strictly convex, and well scaled: see the module doc)
        rho = self.slack_weight * (1.0 + mu_w)
        self.f[0] = self._q0 - 2.0 * mu_w * delta_sac
        self.f[-1] = rho
        if mu_w == self.mu_w:
            return None
        h = self.hessian.copy()
        h[0, 0] += 2.0 * mu_w
        h[-1, -1] = rho
        return h

    def first_input_admissible(self, alpha: float, delta_sac: float, delta_prev: float) -> bool:
        """Whether the unconstrained optimum's delta_0 meets its own box and rate rows (a scalar pre-check)."""
        p0 = float(self._plan0[0])
        u0 = p0 + alpha * (delta_sac - p0)
        b = self.bounds
        return abs(u0) <= b.delta_max_rad and abs(u0 - delta_prev) <= b.rate_max_rad

    def unconstrained(self, alpha: float, delta_sac: float) -> np.ndarray:
        """The minimiser with s = 0 and no constraint (after prepare): U_MPC + alpha H^-1 e0 (d_SAC - d_MPC) / gamma."""
        p = self._plan0
        self._unc = p + (alpha * (delta_sac - p[0])) * self._direction  # [U; 0; A U] of that plan
        return self._unc[: self.n]

    def satisfied(self) -> bool:
        """Whether the plan `unconstrained` just returned (with s = 0) satisfies every constraint."""
        r = self._unc
        return bool((r <= self.upper).all() and (r >= self.lower).all())
