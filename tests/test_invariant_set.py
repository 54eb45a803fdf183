"""X_f: control invariant under the LQR law, every point admissible, cached per model."""

import numpy as np

from controllers.invariant_set import augmented, constraint_rows, terminal_set
from controllers.mpc import MpcWeights
from controllers.tyre import tyre_model
from tests.filter_helpers import MODEL, PARAMS

W = MpcWeights()


def _set(model=MODEL, e_max=0.85, rate=0.15):
    return terminal_set(model, W.q_diag, W.r, W.r_d, e_max, W.delta_max_rad, rate)


def _points_inside(ts, count, rng):
    """Uniform points of X_f by rejection from its bounding box."""
    box = np.array([0.85, 0.9, 13.0, 15.0, 0.4])
    pts = []
    while len(pts) < count:
        p = rng.uniform(-box, box, size=(20000, 5))
        pts.extend(p[np.all(p @ ts.H.T <= 1.0, axis=1)])
    return np.array(pts[:count])


def test_terminal_set_is_invariant_and_admissible_under_its_law():
    ts = _set()
    a, b = augmented(MODEL)
    a_cl = a - np.outer(b, ts.K)
    f = constraint_rows(ts.K, 0.85, 0.4, 0.15)
    xi = _points_inside(ts, 2000, np.random.default_rng(0))
    for _ in range(200):
        assert np.all(xi @ f.T <= 1.0 + 1e-9)  # |e_y|, |delta|, |d delta| within bounds
        xi = xi @ a_cl.T
        assert np.all(xi @ ts.H.T <= 1.0 + 1e-9)  # still inside X_f
    assert np.max(np.abs(xi)) < 1e-6  # and the law brings it to the origin


def test_terminal_set_is_the_maximal_one_found_by_the_iteration():
    ts = _set()
    assert ts.t_star == 3 and ts.H.shape == (22, 5)  # measured for the paper's model and the default bounds
    # a point just outside one face leaves the admissible set within t* + 1 steps of the law
    a, b = augmented(MODEL)
    a_cl = a - np.outer(b, ts.K)
    f = constraint_rows(ts.K, 0.85, 0.4, 0.15)
    rng = np.random.default_rng(1)
    inside = _points_inside(ts, 200, rng)
    for p in inside:
        scale = 1.0 / np.max(ts.H @ p) * 1.01  # radially just outside X_f
        xi, violated = p * scale, False
        for _ in range(ts.t_star + 1):
            violated |= bool(np.any(f @ xi > 1.0 + 1e-12))
            xi = a_cl @ xi
        assert violated


def test_cached_per_model_and_bounds():
    assert _set() is _set()
    assert _set(e_max=0.6) is not _set()
    wet = tyre_model(PARAMS, 1 / 150, 0.4)
    assert _set(wet) is not _set() and _set(wet) is _set(wet)
    assert not np.allclose(_set(wet).K, _set().K)


def test_smaller_bounds_give_a_smaller_set():
    small, big = _set(e_max=0.6, rate=0.075), _set()
    xi = _points_inside(small, 500, np.random.default_rng(2))
    assert np.all(xi @ big.H.T <= 1.0 + 1e-9)
