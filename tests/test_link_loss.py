"""Friction knowledge that outlives a blackout, scheduler side: the link-loss rule and its properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.schedulers.base import FrictionAhead, SchedulerInputs, WeatherNow
from controllers.schedulers.signals import FrictionSignal, LinkLossMonitor, LinkLossSignal
from controllers.schedulers.variants import SchedulerConfig, build_scheduler
from controllers.vehicle import VehicleParams, discrete_model

MODEL = discrete_model(VehicleParams())
DT = 0.05
CALM = (0.0, 0.0, 0.0, 0.0)

friction = st.one_of(st.none(), st.builds(FrictionAhead, st.floats(0.0, 1.2), st.floats(0.0, 700.0),
                                          st.floats(0.0, 1.0)))
weather = st.one_of(st.none(), st.builds(WeatherNow, st.sampled_from(["dry", "wet", "ice", "snow"]),
                                         st.floats(0.0, 60.0)))
silent = st.one_of(st.none(), st.floats(0.0, 30.0), st.just(float("inf")))
step = st.tuples(friction, weather, silent)


def inputs(k: int, fr=None, we=None, silent_s=None, x=CALM) -> SchedulerInputs:
    return SchedulerInputs(t_s=k * DT, x=np.array(x, dtype=float), friction_ahead=fr, weather=we,
                           v2x_silent_s=silent_s)


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from(["v2x", "all"]), steps=st.lists(step, min_size=1, max_size=60))
def test_losing_the_link_never_raises_lambda(kind, steps):
    """The same inputs with and without the link status: lambda with it is never higher, at any step."""
    cfg = SchedulerConfig(kind=kind)
    with_link, without = build_scheduler(cfg, MODEL), build_scheduler(cfg, MODEL)
    for k, (fr, we, s) in enumerate(steps):
        a = with_link.update(inputs(k, fr, we, s))
        b = without.update(inputs(k, fr, we, None))
        assert a <= b + 1e-12


@settings(max_examples=100, deadline=None)
@given(kind=st.sampled_from(["v2x", "all"]), silences=st.lists(st.one_of(st.none(), st.just(float("inf"))),
                                                               min_size=1, max_size=80))
def test_a_road_where_v2x_never_spoke_keeps_lambda_nominal(kind, silences):
    sched = build_scheduler(SchedulerConfig(kind=kind), MODEL)
    assert all(sched.update(inputs(k, silent_s=s)) == 12.0 for k, s in enumerate(silences))


@settings(max_examples=100, deadline=None)
@given(good=st.lists(st.tuples(st.floats(0.7, 1.2), st.floats(0.0, 1.0)), min_size=1, max_size=20),
       blackout_steps=st.integers(1, 200))
def test_losing_the_link_without_hazards_keeps_lambda_nominal(good, blackout_steps):
    """Only good news (mu >= mu_ok, dry) before the blackout: losing the link changes nothing."""
    sched = build_scheduler(SchedulerConfig(kind="v2x"), MODEL)
    k = 0
    for mu, c in good:
        assert sched.update(inputs(k, FrictionAhead(mu, 0.0, c), WeatherNow("dry", 0.0), 0.0)) == 12.0
        k += 1
    for j in range(blackout_steps):
        assert sched.update(inputs(k + j, silent_s=(j + 1) * DT)) == 12.0


@settings(max_examples=100, deadline=None)
@given(mu_hazard=st.floats(0.0, 0.69), conf=st.floats(0.05, 1.0), degraded=st.floats(0.0, 12.0),
       after_s=st.floats(0.1, 5.0))
def test_losing_every_source_after_a_hazard_lowers_lambda_to_the_degraded_value(mu_hazard, conf, degraded, after_s):
    cfg = SchedulerConfig(kind="v2x", link_loss=LinkLossSignal(lam_degraded=degraded, after_s=after_s))
    sched = build_scheduler(cfg, MODEL)
    sched.update(inputs(0, FrictionAhead(mu_hazard, 0.0, conf), None, 0.0))  # a hazard, reported
    for k in range(1, 80):  # ... the ego drives on, good reports, the link up
        sched.update(inputs(k, FrictionAhead(1.0, 0.0, 1.0), None, 0.0))
    assert sched.update(inputs(80, None, None, 0.0)) == pytest.approx(12.0)
    silences = [(j + 1) * DT for j in range(int(np.ceil(after_s / DT)) + 200)]
    lams = [sched.update(inputs(81 + j, None, None, s)) for j, s in enumerate(silences)]
    assert all(v == pytest.approx(12.0) for v, s in zip(lams, silences, strict=True) if s < after_s)  # not yet lost
    floor = max(min(degraded, 12.0), cfg.lam_min)
    assert all(v <= 12.0 + 1e-12 for v in lams)
    assert lams[-1] == pytest.approx(floor)  # down_time_s = 0.1 s: long reached
    assert sched.last_gains["g_link"] == pytest.approx(min(1.0, degraded / 12.0))


def test_the_hazard_memory_ends_and_the_link_rule_resets():
    signal = LinkLossSignal(memory_s=5.0)
    monitor = LinkLossMonitor(signal, FrictionSignal(), lam_nom=12.0)
    hazard = SchedulerInputs(t_s=0.0, x=np.zeros(4), friction_ahead=FrictionAhead(0.1, 0.0, 1.0), v2x_silent_s=0.0)
    assert monitor.gain(hazard) == 1.0  # heard: the other signals speak
    lost = SchedulerInputs(t_s=4.0, x=np.zeros(4), v2x_silent_s=4.0)
    assert monitor.gain(lost) == pytest.approx(1.0 / 12.0)
    assert monitor.gain(SchedulerInputs(t_s=5.5, x=np.zeros(4), v2x_silent_s=5.5)) == 1.0  # memory over
    monitor.reset()
    assert monitor.gain(lost) == 1.0


def test_a_stale_report_still_counts_for_minutes_with_fading_weight():
    f = FrictionSignal()
    g = [f.friction_gain(FrictionAhead(0.1, age, 1.0)) for age in (0.0, 20.0, 120.0, 599.0)]
    assert g[0] == 0.0 and all(a < b for a, b in zip(g, g[1:], strict=False)) and g[1] < 0.05
    assert f.friction_gain(FrictionAhead(0.1, 601.0, 1.0)) == 1.0
