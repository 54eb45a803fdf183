import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.base import Observation
from controllers.hybrid import HybridController, blend, blend_alpha

finite = st.floats(min_value=-50, max_value=50, allow_nan=False)
lam = st.one_of(st.floats(min_value=0, max_value=1e9, allow_nan=False), st.just(math.inf))


class Const:
    def __init__(self, value):
        self.value, self.name = value, "const"

    def reset(self):
        pass

    def act(self, obs):
        return self.value, {}


@given(d_mpc=finite, d_sac=finite, lam=lam)
def test_blend_is_saturated_for_any_inputs(d_mpc, d_sac, lam):
    assert abs(blend(d_mpc, d_sac, lam)) <= 0.4


@given(d_mpc=st.floats(-0.4, 0.4), d_sac=st.floats(-0.4, 0.4))
def test_limits_are_mpc_and_sac(d_mpc, d_sac):
    assert blend(d_mpc, d_sac, 0.0) == d_mpc
    assert blend(d_mpc, d_sac, math.inf) == d_sac
    assert abs(blend(d_mpc, d_sac, 1e12) - d_sac) < 1e-11
    assert abs(blend(d_mpc, d_sac, 1e-12) - d_mpc) < 1e-11


def test_alpha_of_lambda():
    assert blend_alpha(12.0) == 12 / 13
    assert blend_alpha(1.0) == 0.5


@settings(max_examples=200, deadline=None)
@given(x=st.lists(st.floats(-5, 5), min_size=4, max_size=4), lam=lam)
def test_hybrid_of_real_mpc_and_sac_is_bounded(x, lam, sac_weights_dir):
    from controllers.mpc import MpcController
    from controllers.sac.inference import SacActor
    from controllers.sac.policy import SacController
    from controllers.vehicle import VehicleParams

    p = VehicleParams()
    ctrl = HybridController(MpcController(p), SacController(SacActor.for_seed(0, sac_weights_dir), p))
    delta, info = ctrl.act(Observation(x=np.array(x), lam=lam))
    assert abs(delta) <= 0.4
    if lam == 0:
        assert delta == info["delta_mpc"]
    if math.isinf(lam):
        assert delta == info["delta_sac"]


def test_hybrid_uses_the_scheduler_lambda():
    ctrl = HybridController(Const(0.1), Const(0.3))
    delta, info = ctrl.act(Observation(x=np.zeros(4), lam=1.0))
    assert delta == 0.2 and info["alpha"] == 0.5
