"""Dense QP solvers behind one small interface, for the safety filter's per-step QP.

    min_w 1/2 w'H w + f'w   s.t.   lower <= [w; A w] <= upper   (the box of w first, then the rows)

Each backend is set up once with the problem's sparsity (dense here: 16 variables,
~70 rows) and then updated in place with H, f, lo, up and warm-started from its
previous solution or active set (the bounds come stacked, DAQP's own layout, so the
default solver takes them as they are). `solve` returns (w, ok); `ok` is False for every
status other than solved, so the caller can count the failure and use its backup.
The choice among them is made by measurement (benchmarks/bench_filter.py).
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

BIG = 1e20  # stands for an infinite bound in solvers that take finite arrays


class Backend:
    name = "base"

    def setup(self, h: np.ndarray, f: np.ndarray, a: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        raise NotImplementedError

    def solve(self, h: np.ndarray | None, f: np.ndarray, lower: np.ndarray, upper: np.ndarray
              ) -> tuple[np.ndarray, bool]:
        """Solve with new data (h None: unchanged Hessian); warm-started from the previous solve."""
        raise NotImplementedError


class DaqpBackend(Backend):
    """DAQP (dual active set, made for MPC); its workspace keeps the last active set as the warm start.

    Its primal tolerance is tightened from the default 1e-6 to `PRIMAL_TOL`: the filter's projected
    plans lie on the boundary of the feasible set, and a plan that breaks an |e_y| or terminal row by
    up to 1e-6 ("solved" by the default) puts the next state outside the set by as much, which the
    next step's slack then shows (measured: one such step in 1.33 M at lambda = 12).
    """

    name = "daqp"
    PRIMAL_TOL = 1e-10

    def setup(self, h, f, a, lower, upper):
        import daqp

        self._model = daqp.Model()
        self._model.setup(np.ascontiguousarray(h), f, np.ascontiguousarray(a), upper, lower,
                          np.zeros(len(lower), dtype=np.int32))
        self._model.settings = {**self._model.settings, "primal_tol": self.PRIMAL_TOL}

    def solve(self, h, f, lower, upper):
        if h is None:
            self._model.update(f=f, bupper=upper, blower=lower)
        else:
            self._model.update(H=np.ascontiguousarray(h), f=f, bupper=upper, blower=lower)
        x, _, exitflag, _ = self._model.solve()
        return x, exitflag == 1


class OsqpBackend(Backend):
    """OSQP (eps 1e-6, polished, adaptive rho), warm-started from the previous x, y."""

    name = "osqp"

    def setup(self, h, f, a, lower, upper):
        import osqp
        from scipy import sparse

        from controllers.mpc import OsqpSettings, upper_triangle

        n = len(f)
        self._n = n
        self._upper = upper_triangle
        a_full = np.vstack([np.eye(n), a])
        self._solver = osqp.OSQP()
        with contextlib.redirect_stdout(io.StringIO()):
            self._solver.setup(P=upper_triangle(h), q=f, A=sparse.csc_matrix(a_full),
                               l=lower, u=upper, verbose=False,
                               **OsqpSettings(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000).as_kwargs())

    def solve(self, h, f, lower, upper):
        if h is not None:
            self._solver.update(Px=self._upper(h).data)
        self._solver.update(q=f, l=lower, u=upper)
        with contextlib.redirect_stdout(io.StringIO()):
            res = self._solver.solve(raise_error=False)
        return np.asarray(res.x), res.info.status_val == 1


class ProxsuiteBackend(Backend):
    """proxsuite's dense ProxQP with box constraints, warm-started with the previous result."""

    name = "proxsuite"

    def setup(self, h, f, a, lower, upper):
        import proxsuite

        nv = len(f)
        lb, lo, ub, up = lower[:nv], lower[nv:], upper[:nv], upper[nv:]
        self._px = proxsuite.proxqp
        self._qp = proxsuite.proxqp.dense.QP(len(f), 0, len(lo), True)
        s = self._qp.settings
        s.eps_abs, s.verbose = 1e-9, False
        s.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        # proxsuite keeps references to the arrays it is given: hold them for the solver's lifetime
        self._keep = (h.copy(), f.copy(), np.zeros((0, len(f))), np.zeros(0), np.array(a), _finite(lo), _finite(up),
                      lb.copy(), _finite(ub))
        self._qp.init(*self._keep)
        self._fresh = True  # proxsuite 0.8 segfaults on update() before the first solve(): solve the setup data

    def solve(self, h, f, lower, upper):
        nv = len(f)
        lb, lo, ub, up = lower[:nv], lower[nv:], upper[:nv], upper[nv:]
        if self._fresh:
            self._qp.solve()
            self._fresh = False
        data = dict(g=f.copy(), l=_finite(lo), u=_finite(up), l_box=lb.copy(), u_box=_finite(ub))
        if h is not None:
            data["H"] = h.copy()
            self._h = data["H"]
        self._data = data  # held, as in setup
        self._qp.update(**data)
        self._qp.solve()
        ok = self._qp.results.info.status == self._px.QPSolverOutput.PROXQP_SOLVED
        return np.array(self._qp.results.x), ok


class PiqpBackend(Backend):
    """PIQP's dense interior-point solver (no warm start: interior-point methods restart each solve)."""

    name = "piqp"

    def setup(self, h, f, a, lower, upper):
        import piqp

        nv = len(f)
        lb, lo, ub, up = lower[:nv], lower[nv:], upper[:nv], upper[nv:]
        self._piqp = piqp
        self._solver = piqp.DenseSolver()
        self._solver.settings.eps_abs = 1e-8
        self._solver.settings.eps_rel = 1e-9
        self._solver.setup(np.asfortranarray(h), f, None, None, np.asfortranarray(a), lo, up, lb, ub)

    def solve(self, h, f, lower, upper):
        nv = len(f)
        lb, lo, ub, up = lower[:nv], lower[nv:], upper[:nv], upper[nv:]
        if h is None:
            self._solver.update(c=f, h_l=lo, h_u=up, x_l=lb, x_u=ub)
        else:
            self._solver.update(P=np.asfortranarray(h), c=f, h_l=lo, h_u=up, x_l=lb, x_u=ub)
        status = self._solver.solve()
        return np.array(self._solver.result.x), status == self._piqp.PIQP_SOLVED


def _finite(v: np.ndarray) -> np.ndarray:
    return np.clip(v, -BIG, BIG)


BACKENDS: dict[str, type[Backend]] = {
    "daqp": DaqpBackend,
    "osqp": OsqpBackend,
    "proxsuite": ProxsuiteBackend,
    "piqp": PiqpBackend,
}
