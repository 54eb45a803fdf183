"""Dense QP solvers behind one small interface, for the safety filter's per-step QP.

    min_w 1/2 w'H w + f'w   s.t.   lb <= w <= ub,   l <= A w <= u

Each backend is set up once with the problem's sparsity (dense here: 16 variables,
~70 rows) and then updated in place with H, f, l, u and warm-started from its
previous solution or active set. `solve` returns (w, ok); `ok` is False for every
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

    def setup(self, h: np.ndarray, f: np.ndarray, a: np.ndarray, l: np.ndarray, u: np.ndarray,
              lb: np.ndarray, ub: np.ndarray) -> None:
        raise NotImplementedError

    def solve(self, h: np.ndarray | None, f: np.ndarray, l: np.ndarray, u: np.ndarray,
              lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, bool]:
        """Solve with new data (h None: unchanged Hessian); warm-started from the previous solve."""
        raise NotImplementedError


class DaqpBackend(Backend):
    """DAQP (dual active set, made for MPC); its workspace keeps the last active set as the warm start."""

    name = "daqp"

    def setup(self, h, f, a, l, u, lb, ub):
        import daqp

        self._n = len(f)
        self._model = daqp.Model()
        self._model.setup(np.ascontiguousarray(h), f, np.ascontiguousarray(a),
                          np.concatenate([ub, u]), np.concatenate([lb, l]), np.zeros(len(f) + len(l), dtype=np.int32))

    def solve(self, h, f, l, u, lb, ub):
        bu, bl = np.concatenate([ub, u]), np.concatenate([lb, l])
        if h is None:
            self._model.update(f=f, bupper=bu, blower=bl)
        else:
            self._model.update(H=np.ascontiguousarray(h), f=f, bupper=bu, blower=bl)
        x, _, exitflag, _ = self._model.solve()
        return np.asarray(x), exitflag == 1


class OsqpBackend(Backend):
    """OSQP (eps 1e-6, polished, adaptive rho), warm-started from the previous x, y."""

    name = "osqp"

    def setup(self, h, f, a, l, u, lb, ub):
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
                               l=np.concatenate([lb, l]), u=np.concatenate([ub, u]), verbose=False,
                               **OsqpSettings(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000).as_kwargs())

    def solve(self, h, f, l, u, lb, ub):
        if h is not None:
            self._solver.update(Px=self._upper(h).data)
        self._solver.update(q=f, l=np.concatenate([lb, l]), u=np.concatenate([ub, u]))
        with contextlib.redirect_stdout(io.StringIO()):
            res = self._solver.solve(raise_error=False)
        return np.asarray(res.x), res.info.status_val == 1


class ProxsuiteBackend(Backend):
    """proxsuite's dense ProxQP with box constraints, warm-started with the previous result."""

    name = "proxsuite"

    def setup(self, h, f, a, l, u, lb, ub):
        import proxsuite

        self._px = proxsuite.proxqp
        self._qp = proxsuite.proxqp.dense.QP(len(f), 0, len(l), True)
        s = self._qp.settings
        s.eps_abs, s.eps_rel, s.verbose = 1e-9, 0.0, False
        s.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._qp.init(h, f, None, None, a, _finite(l), _finite(u), lb, _finite(ub))

    def solve(self, h, f, l, u, lb, ub):
        if h is None:
            self._qp.update(g=f, l=_finite(l), u=_finite(u), l_box=lb, u_box=_finite(ub))
        else:
            self._qp.update(H=h, g=f, l=_finite(l), u=_finite(u), l_box=lb, u_box=_finite(ub))
        self._qp.solve()
        ok = self._qp.results.info.status == self._px.QPSolverOutput.PROXQP_SOLVED
        return np.array(self._qp.results.x), ok


class PiqpBackend(Backend):
    """PIQP's dense interior-point solver (no warm start: interior-point methods restart each solve)."""

    name = "piqp"

    def setup(self, h, f, a, l, u, lb, ub):
        import piqp

        self._piqp = piqp
        self._solver = piqp.DenseSolver()
        self._solver.settings.eps_abs = 1e-9
        self._solver.settings.eps_rel = 1e-10
        self._solver.setup(np.asfortranarray(h), f, None, None, np.asfortranarray(a), _finite(l), _finite(u), lb,
                           _finite(ub))

    def solve(self, h, f, l, u, lb, ub):
        if h is None:
            self._solver.update(c=f, h_l=_finite(l), h_u=_finite(u), x_l=lb, x_u=_finite(ub))
        else:
            self._solver.update(P=np.asfortranarray(h), c=f, h_l=_finite(l), h_u=_finite(u), x_l=lb, x_u=_finite(ub))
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
