"""The QP of Eq. (safetyfilter) for one prediction model and one set of bounds, in condensed form.

Decision w = (U, s): the steering plan U = (delta_0 .. delta_{N-1}) and one slack s >= 0
(an L-infinity relaxation of every state constraint, in units of its own bound):

    min  1/2 U'(H + 2 mu_w e0 e0')U + (q(z) - 2 mu_w delta_SAC e0)'U + rho (1 + mu_w) s + 1/2 eps s^2
    s.t. |delta_i| <= delta_max,  |delta_i - delta_{i-1}| <= rate  (delta_{-1} = the command applied last step),
         |e_y,i| <= e_max (1 + s)          i = 1..N,
         H_f (xi_N - xi_ss) <= f + s       xi_N = (x_N, delta_{N-1}), x_N in X_f (`invariant_set`).

H and q(z) are the MPC's (`controllers.mpc.condense`, z = [x0; kappa_0..kappa_{N-1};
delta_prev; 1]), so on a curve the cost is about the steady cornering solution and
so is the terminal set (xi_ss at the last previewed curvature, scaled by
f = 1 - |delta_ss| / delta_max). The state constraints are softened with an exact
penalty: for rho (1 + mu_w) above the multipliers of the hard problem, s = 0 whenever the hard
QP is feasible, and the soft QP is always feasible (U = delta_prev held is).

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

SLACK_EPS = 1e-2  # quadratic slack weight: keeps the Hessian positive definite for dual active-set solvers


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
        self.hessian[n, n] = SLACK_EPS
        self.slack_weight = slack_weight
        self.backend = None  # the solver workspace for this QP, set up on first use
        self.mu_w = None  # the SAC weight the backend's Hessian holds

    def mu_w_of(self, lam_eff: float) -> float:
        """mu_w(lambda) = lambda / (2 gamma): the unconstrained first input is the paper's blend."""
        return lam_eff / (2.0 * self.gamma)

    def terminal_scale(self, kappa_end: float) -> float:
        """f = 1 - |delta_ss(kappa)| / delta_max (>= 0): X_f shrunk to the steering left about the curve."""
        delta_ss = kappa_end * self.delta_unit + self.delta_const
        return max(0.0, 1.0 - abs(delta_ss) / self.bounds.delta_max_rad)

    def row_bounds(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """l, u of the general rows at z."""
        n = self.n
        c = self.rhs_z @ z
        lo, up = self._lo.copy(), self._up.copy()
        lo[0] += z[-2]
        up[0] += z[-2]
        up[n : 2 * n] -= c[:n]
        lo[2 * n : 3 * n] -= c[:n]
        up[3 * n :] = self.terminal_scale(float(z[4 + n - 1])) - c[n:]
        return lo, up

    def cost(self, z: np.ndarray, mu_w: float, delta_sac: float) -> tuple[np.ndarray, np.ndarray]:
        """H_w (with mu_w on delta_0) and f_w of the QP at z."""
        h = self.hessian.copy()
        h[0, 0] += 2.0 * mu_w
        # rho grows with mu_w as the hard problem's multipliers do (the SAC term's gradient is 2 mu_w |d_0 - d_SAC|)
        f = np.concatenate([self.cqp.linear @ z, [self.slack_weight * (1.0 + mu_w)]])
        f[0] -= 2.0 * mu_w * delta_sac
        return h, f

    def unconstrained(self, z: np.ndarray, alpha: float, delta_sac: float) -> np.ndarray:
        """The minimiser with s = 0 and no constraint: U_MPC + alpha H^-1 e0 (delta_SAC - delta_MPC) / gamma."""
        u_mpc = self.cqp.gain @ z
        return u_mpc + alpha * (delta_sac - u_mpc[0]) * self.blend_direction

    def satisfied(self, u: np.ndarray, lo: np.ndarray, up: np.ndarray) -> bool:
        """Whether the plan (with s = 0) satisfies every constraint."""
        if np.abs(u).max() > self.bounds.delta_max_rad:
            return False
        g = self._a_u @ u
        return bool((g >= lo).all() and (g <= up).all())
