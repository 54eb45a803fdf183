"""The safety filter's terminal set X_f: the maximal admissible set of the LQR loop on (x, delta_prev).

The rate bound |delta_k - delta_{k-1}| <= rate couples consecutive inputs, so the
terminal set lives on the augmented state xi = (x, delta_prev) in R^5 with

    xi_{k+1} = A_a xi_k + B_a delta_k,   A_a = [[A, 0], [0, 0]],   B_a = [B; 1].

The stabilising terminal law delta = -K xi is the infinite-horizon LQR of the MPC's
stage cost x'Q x + R delta^2 + R_d (delta - delta_prev)^2 (scipy's DARE with the
cross term). The constraints, normalised to F xi <= 1, are

    |e_y| <= e_max,   |K xi| <= delta_max,   |K xi + delta_prev| <= rate,   |delta_prev| <= delta_max,

and X_f = O_inf = {xi : F A_cl^t xi <= 1, t = 0..t*} with A_cl = A_a - B_a K, the
standard maximal-admissible-set iteration (Gilbert & Tan 1991): rows of F A_cl^t are
added while some of them can still exceed 1 over the current set (one LP each), and
t* is the first t for which none can. X_f is control invariant under the terminal
law and every point of it satisfies every constraint, which is what makes the filter
recursively feasible on the nominal model. Redundant rows are removed at the end.

On a curve the filter works about the steady cornering solution (x_ss, delta_ss):
the set is applied to xi - xi_ss scaled by f = 1 - |delta_ss| / delta_max, because
f O_inf(1) = O_inf(f) is inside the set whose steering bound is delta_max - |delta_ss|
(the system is linear and every constraint symmetric, so O_inf scales with its bounds).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.optimize import linprog

from controllers.vehicle import DiscreteModel

MAX_ITERATIONS = 400  # t* of the paper's model is far below (see tests); reaching this is an error
LP_TOL = 1e-9


class InvariantSetError(RuntimeError):
    """The maximal admissible set iteration did not terminate (unstable loop or unbounded set)."""


@dataclass(frozen=True)
class TerminalSet:
    """X_f = {xi = (x, delta_prev) : H xi <= 1} and the terminal law delta = -K xi."""

    H: np.ndarray  # (m, 5)
    K: np.ndarray  # (5,)
    t_star: int  # the iteration at which the set was finitely determined

    def contains(self, xi: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(self.H @ xi <= 1.0 + tol))


def augmented(model: DiscreteModel) -> tuple[np.ndarray, np.ndarray]:
    """A_a, B_a of xi = (x, delta_prev) with xi+ = A_a xi + B_a delta."""
    a = np.zeros((5, 5))
    a[:4, :4] = model.A
    b = np.zeros(5)
    b[:4] = model.B
    b[4] = 1.0
    return a, b


def lqr_gain(model: DiscreteModel, q_diag, r: float, r_d: float) -> np.ndarray:
    """K of the infinite-horizon LQR on xi for x'Qx + R d^2 + R_d (d - d_prev)^2; the law is d = -K xi.

    Stage cost xi' Q_a xi + (R + R_d) d^2 + 2 xi' S d with Q_a = diag(Q, R_d), S = (0, 0, 0, 0, -R_d).
    """
    a, b = augmented(model)
    q_a = np.diag([*q_diag, r_d])
    q_a[:4, :4] += 1e-9 * np.eye(4)  # Q may be only semi-definite; keeps the DARE well posed
    s = np.zeros((5, 1))
    s[4, 0] = -r_d
    bm = b.reshape(5, 1)
    p = solve_discrete_are(a, bm, q_a, np.array([[r + r_d]]), s=s)
    k = np.linalg.solve(np.array([[r + r_d]]) + bm.T @ p @ bm, bm.T @ p @ a + s.T)
    return k.ravel()


def constraint_rows(k: np.ndarray, e_max_m: float, delta_max_rad: float, rate_max_rad: float) -> np.ndarray:
    """F of F xi <= 1 on the terminal law's states and inputs (both signs of each bound)."""
    e_y = np.array([1.0, 0, 0, 0, 0]) / e_max_m
    u = -k / delta_max_rad
    du = (-k - np.array([0, 0, 0, 0, 1.0])) / rate_max_rad
    prev = np.array([0, 0, 0, 0, 1.0]) / delta_max_rad
    rows = np.vstack([e_y, u, du, prev])
    return np.vstack([rows, -rows])


def _row_max(c: np.ndarray, h: np.ndarray) -> float:
    """max c'xi s.t. h xi <= 1 (HiGHS)."""
    res = linprog(-c, A_ub=h, b_ub=np.ones(len(h)), bounds=[(None, None)] * len(c), method="highs")
    if res.status == 3:
        return np.inf
    if res.status != 0:
        raise InvariantSetError(f"LP failed while building X_f: {res.message}")
    return float(-res.fun)


def remove_redundant(h: np.ndarray) -> np.ndarray:
    """Drop rows of {h xi <= 1} implied by the others (one LP per row, against the rows kept so far)."""
    h = np.unique(np.round(h, 12), axis=0)
    keep = np.ones(len(h), dtype=bool)
    for i in range(len(h)):
        keep[i] = False
        if _row_max(h[i], h[keep]) <= 1.0 + LP_TOL:
            continue
        keep[i] = True
    return h[keep]


def maximal_admissible_set(a_cl: np.ndarray, f: np.ndarray, max_iterations: int = MAX_ITERATIONS
                           ) -> tuple[np.ndarray, int]:
    """O_inf = {xi : f a_cl^t xi <= 1 for all t >= 0} as (rows, t*) (Gilbert & Tan's iteration)."""
    h = f.copy()
    rows_t = f
    for t in range(1, max_iterations + 1):
        rows_t = rows_t @ a_cl
        new = [row for row in rows_t if _row_max(row, h) > 1.0 + LP_TOL]
        if not new:
            return remove_redundant(h), t - 1
        h = np.vstack([h, np.array(new)])
    raise InvariantSetError(f"X_f not finitely determined after {max_iterations} steps (is the loop stable?)")


def terminal_set(model: DiscreteModel, q_diag, r: float, r_d: float,
                 e_max_m: float, delta_max_rad: float, rate_max_rad: float) -> TerminalSet:
    """X_f of the model under its LQR law (cached per model and bounds)."""
    return _terminal_set(model.A.tobytes(), model.B.tobytes(), model.dt_s, tuple(float(v) for v in q_diag), float(r),
                         float(r_d), float(e_max_m), float(delta_max_rad), float(rate_max_rad))


@lru_cache(maxsize=256)
def _terminal_set(a_bytes: bytes, b_bytes: bytes, dt_s: float, q_diag: tuple, r: float, r_d: float,
                  e_max_m: float, delta_max_rad: float, rate_max_rad: float) -> TerminalSet:
    model = DiscreteModel(A=np.frombuffer(a_bytes).reshape(4, 4), B=np.frombuffer(b_bytes), E=np.zeros(4), dt_s=dt_s)
    k = lqr_gain(model, q_diag, r, r_d)
    a, b = augmented(model)
    a_cl = a - np.outer(b, k)
    if np.max(np.abs(np.linalg.eigvals(a_cl))) >= 1.0:
        raise InvariantSetError("the LQR terminal law does not stabilise the prediction model")
    h, t_star = maximal_admissible_set(a_cl, constraint_rows(k, e_max_m, delta_max_rad, rate_max_rad))
    return TerminalSet(H=h, K=k, t_star=t_star)
