"""The V2X-aware filter: the friction estimate's model on curves and bounds tightened at low mu."""

import numpy as np
import pytest

from controllers.safety_filter import FilterConfig, LowFrictionTightening
from tests.filter_helpers import MODEL, make_filter, obs

KAPPA = 132 * 5e-5  # 1/151.5 m, on the adapted models' curvature grid
CURVE = np.full(15, KAPPA)


def test_tightening_rule():
    t = LowFrictionTightening()
    assert t.bounds(0.85, 0.15, None) == (0.85, 0.15)
    assert t.bounds(0.85, 0.15, 1.0) == (0.85, 0.15)  # dry: untouched
    assert t.bounds(0.85, 0.15, 0.8) == (0.85, 0.15)
    assert t.bounds(0.85, 0.15, 0.2) == pytest.approx((0.60, 0.075))  # ice: full tightening
    assert t.bounds(0.85, 0.15, 0.05) == pytest.approx((0.60, 0.075))
    assert t.bounds(0.85, 0.15, 0.5) == pytest.approx((0.725, 0.1125))  # halfway
    mus = np.linspace(0.0, 1.2, 61)
    e, r = zip(*(t.bounds(0.85, 0.15, m) for m in mus), strict=True)
    assert np.all(np.diff(e) >= 0) and np.all(np.diff(r) >= 0)  # monotone in mu
    assert LowFrictionTightening(enabled=False).bounds(0.85, 0.15, 0.1) == (0.85, 0.15)


def test_low_reported_friction_tightens_the_applied_bounds():
    f = make_filter(v2x_adapted=True)
    _, dry = f.act(obs([0.1, 0.0, 0.0, 0.0], 0.0, mu=0.9))
    _, ice = f.act(obs([0.1, 0.0, 0.0, 0.0], 0.0, mu=0.2))
    assert dry["e_max_m"] == 0.85 and dry["rate_max_rad"] == 0.15
    assert ice["e_max_m"] == pytest.approx(0.60) and ice["rate_max_rad"] == pytest.approx(0.075)
    # wrong-way SAC at full authority on ice: the steering moves by at most the tightened rate
    x, d = np.array([0.3, 0.05, 0.0, 0.0]), 0.0
    steps = []
    for _ in range(60):
        d_new, info = f.filter(obs(x, d, lam=np.inf, mu=0.2), 0.4)
        steps.append(abs(d_new - d))
        d = d_new
        x = MODEL.step(x, d)
        assert abs(x[0]) <= 0.60 + 1e-6 and not info["slack_active"]
    assert max(steps) <= 0.075 + 1e-15


def test_without_v2x_adaptation_the_estimate_is_ignored():
    f = make_filter()
    _, info = f.act(obs([0.1, 0.0, 0.0, 0.0], 0.0, mu=0.2))
    assert info["e_max_m"] == 0.85 and f.select(obs([0.1, 0, 0, 0], mu=0.2)) is f.nominal


def test_adapted_model_on_a_wet_curve_comes_from_the_tyre_model():
    f = make_filter(FilterConfig(), v2x_adapted=True)
    wet = f.select(obs([0, 0, 0, 0], kappa=CURVE, mu=0.4))
    dry = f.select(obs([0, 0, 0, 0], kappa=CURVE, mu=1.0))
    assert wet is not f.nominal and wet is not dry
    assert wet is f.select(obs([0, 0, 0, 0], kappa=CURVE, mu=0.4))  # cached per (curvature, friction) cell
    assert wet.bounds.e_max_m < dry.bounds.e_max_m
    # at the wet curve's steady cornering state the filter (lambda = 0) holds the steady steer
    from controllers.tyre import tyre_model
    from controllers.vehicle import steady_state
    from tests.filter_helpers import PARAMS

    d_ss, x_ss = steady_state(tyre_model(PARAMS, KAPPA, 0.4), KAPPA)
    d, info = f.act(obs(x_ss, d_ss, lam=0.0, kappa=CURVE, mu=0.4))
    assert d == pytest.approx(d_ss, abs=1e-9) and not info["slack_active"]
