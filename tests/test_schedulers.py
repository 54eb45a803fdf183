"""Scheduler rules: monotone signals, fail-safe to nominal, bounded and rate-limited output."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.schedulers.base import FrictionAhead, SchedulerInputs, WeatherNow
from controllers.schedulers.residual import KalmanResidual
from controllers.schedulers.signals import FrictionSignal, StateSignal
from controllers.schedulers.variants import VARIANTS, SchedulerConfig, build_scheduler
from controllers.vehicle import VehicleParams, discrete_model
from cosim.plant import Plant
from cosim.scenario import PlantConfig

MODEL = discrete_model(VehicleParams())
DT = 0.05
mu = st.floats(0.0, 1.2)
age = st.floats(0.0, 10.0)
conf = st.floats(0.0, 1.0)
state = st.tuples(st.floats(-3, 3), st.floats(-1, 1), st.floats(-2, 2), st.floats(-2, 2))
surfaces = st.sampled_from(["dry", "damp", "wet", "flooded", "snow", "ice", "unknown"])


def inputs(x=(0, 0, 0, 0), friction=None, weather=None, mu_true=None, t=0.0):
    return SchedulerInputs(t_s=t, x=np.array(x, dtype=float), friction_ahead=friction, weather=weather,
                           mu_true=mu_true)


@given(a=st.floats(0, 5), b=st.floats(0, 5), e_psi=st.floats(-1, 1))
def test_state_gain_is_monotone_in_the_error(a, b, e_psi):
    s = StateSignal()
    lo, hi = sorted((a, b))
    assert 0 <= s.gain(hi, e_psi) <= s.gain(lo, e_psi) <= 1


@given(m1=mu, m2=mu, a=age, c=conf)
def test_friction_gain_monotone_in_mu(m1, m2, a, c):
    f = FrictionSignal()
    lo, hi = sorted((m1, m2))
    assert 0 <= f.friction_gain(FrictionAhead(lo, a, c)) <= f.friction_gain(FrictionAhead(hi, a, c)) <= 1


@given(m=mu, a1=age, a2=age, c1=conf, c2=conf)
def test_older_or_less_confident_reports_weigh_less(m, a1, a2, c1, c2):
    f = FrictionSignal()
    young, old = sorted((a1, a2))
    low, high = sorted((c1, c2))
    assert f.friction_gain(FrictionAhead(m, young, high)) <= f.friction_gain(FrictionAhead(m, old, high))
    assert f.friction_gain(FrictionAhead(m, young, high)) <= f.friction_gain(FrictionAhead(m, young, low))


def test_no_stale_or_broken_information_is_nominal():
    f = FrictionSignal()
    assert f.friction_gain(None) == 1.0
    assert f.friction_gain(FrictionAhead(0.05, f.max_age_s + 0.01, 1.0)) == 1.0
    assert f.friction_gain(FrictionAhead(math.nan, 0.0, 1.0)) == 1.0
    assert f.weather_gain(WeatherNow("ice", f.weather_max_age_s + 1)) == 1.0
    assert f.weather_gain(WeatherNow("ice", 0.0)) == 0.0


@settings(max_examples=150, deadline=None)
@given(kind=st.sampled_from(sorted(VARIANTS)), xs=st.lists(state, min_size=1, max_size=30),
       m=st.one_of(st.none(), mu), a=age, c=conf, surface=surfaces, mu_t=mu)
def test_lambda_is_bounded_and_rate_limited(kind, xs, m, a, c, surface, mu_t):
    cfg = SchedulerConfig(kind=kind)
    sched = build_scheduler(cfg, MODEL)
    friction = None if m is None else FrictionAhead(m, a, c)
    prev = None
    for k, x in enumerate(xs):
        lam = sched.update(inputs(x, friction, WeatherNow(surface, a), mu_t, t=k * DT))
        assert cfg.lam_min - 1e-12 <= lam <= cfg.lam_nom + 1e-12 or kind == "fixed"
        assert lam <= cfg.lam_nom + 1e-12
        if prev is not None:
            span = cfg.lam_nom - cfg.lam_min
            assert -span * DT / cfg.down_time_s - 1e-9 <= lam - prev <= span * DT / cfg.recovery_time_s + 1e-9
        prev = lam


@given(xs=st.lists(state, min_size=1, max_size=10))
def test_without_information_v2x_scheduler_is_nominal(xs):
    sched = build_scheduler(SchedulerConfig(kind="v2x"), MODEL)
    assert all(sched.update(inputs(x)) == 12.0 for x in xs)


def test_more_danger_never_gives_more_authority():
    cfg = SchedulerConfig(kind="all")
    calm, worried = build_scheduler(cfg, MODEL), build_scheduler(cfg, MODEL)
    for k in range(40):
        x = (0.1, 0.01, 0, 0)
        a = calm.update(inputs(x, FrictionAhead(0.9, 0.1, 0.9), t=k * DT))
        b = worried.update(inputs(x, FrictionAhead(0.2, 0.1, 0.9), t=k * DT))
        assert b <= a


def test_recovers_to_nominal_within_the_configured_time_after_information_stops():
    cfg = SchedulerConfig(kind="v2x", recovery_time_s=2.0)
    sched = build_scheduler(cfg, MODEL)
    for k in range(20):
        assert sched.update(inputs(friction=FrictionAhead(0.1, 0.0, 1.0), t=k * DT)) == pytest.approx(0.1)
    lam = [sched.update(inputs(t=(20 + k) * DT)) for k in range(60)]
    k_back = next(i for i, v in enumerate(lam) if v >= 12.0 - 1e-9)
    assert (k_back + 1) * DT <= cfg.recovery_time_s + 1e-9
    assert np.all(np.diff(lam) >= 0)


def rollout_residual(stiffness_scale: float, noise: bool, seed: int = 0) -> list[float]:
    """Closed loop with the nominal MPC on a plant; the residual ratios along the way."""
    from controllers.base import Observation
    from controllers.mpc import MpcController

    sigma = (1e-3, 5e-4, 5e-3, 2e-3) if noise else (0, 0, 0, 0)
    plant = Plant(VehicleParams(), PlantConfig(stiffness_scale=stiffness_scale, process_noise_std=sigma),
                  np.random.default_rng(seed))
    mpc = MpcController(VehicleParams())
    monitor = KalmanResidual(MODEL)
    x, d, ratios = np.array([0.2, 0.05, 0, 0]), 0.0, []
    for _ in range(400):
        ratios.append(monitor.update(x, d, 0.0))
        d, _ = mpc.act(Observation(x=x, delta_prev_rad=d))
        x = plant.step(x, d)
    return ratios


def test_residual_flags_a_stiffness_mismatch():
    ratios = rollout_residual(0.8, noise=True)
    assert max(ratios) > 4.0  # well past the chi^2 level: authority goes to the MPC
    assert KalmanResidual(MODEL).gain(max(ratios)) == 0.0


@pytest.mark.parametrize("seed", range(5))
def test_residual_is_quiet_on_the_nominal_plant(seed):
    assert max(rollout_residual(1.0, noise=False)) == 0.0
    noisy = rollout_residual(1.0, noise=True, seed=seed)
    assert max(noisy) < 1.5 and KalmanResidual(MODEL).gain(max(noisy)) > 0.9
