"""The predictive safety filter: its guarantees on the nominal model, its lambda mapping, its bounds."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from controllers.hybrid import blend
from controllers.mpc import MpcController
from controllers.safety_filter import SLACK_ACTIVE_TOL, FilterConfig
from controllers.vehicle import DELTA_MAX_RAD, DELTA_RATE_MAX_RAD
from tests.filter_helpers import MODEL, PARAMS, feasible_states, make_filter, obs, run_states, sac_command

RATE = DELTA_RATE_MAX_RAD


def test_lambda_zero_is_the_mpc_along_a_closed_loop():
    f, mpc = make_filter(), MpcController(PARAMS)
    x1 = x2 = np.array([0.2, 0.05, 0.0, 0.0])
    d1 = d2 = 0.0
    worst = 0.0
    for _ in range(400):
        d1, _ = mpc.act(obs(x1, d1, lam=0.0))
        d2, _ = f.act(obs(x2, d2, lam=0.0))
        worst = max(worst, abs(d1 - d2))
        x1, x2 = MODEL.step(x1, d1), MODEL.step(x2, d2)
    assert worst < 1e-12


@pytest.mark.parametrize("lam", [0.5, 3.0, 12.0])
def test_where_nothing_binds_the_filter_is_the_papers_blend(lam):
    f, mpc = make_filter(), MpcController(PARAMS)
    x = np.array([0.02, -0.005, 0.01, 0.0])
    d_mpc, _ = mpc.act(obs(x, 0.0))
    d_sac, _ = f.sac.act(obs(x, 0.0))
    delta, info = f.act(obs(x, 0.0, lam=lam))
    assert not info["constrained"]
    assert delta == pytest.approx(blend(d_mpc, d_sac, lam), abs=1e-12)


def test_fast_path_is_the_qp_optimum():
    rng = np.random.default_rng(3)
    fast, qp = make_filter(), make_filter(FilterConfig(fast_path=False))
    states = feasible_states(fast, 200, rng)
    for x, dp in states:
        lam = float(rng.choice([0.0, 1.0, 12.0, 100.0]))
        ds = float(rng.uniform(-DELTA_MAX_RAD, DELTA_MAX_RAD))
        a, _ = fast.filter(obs(x, dp, lam), ds)
        b, _ = qp.filter(obs(x, dp, lam), ds)
        assert a == pytest.approx(b, abs=1e-7)


def test_the_papers_blend_breaks_the_rate_bound_and_the_filter_does_not():
    # the corner IC of Table 5 with the committed SAC seed 0 at lambda = 12: SAC saturates, the blend jumps
    f, mpc = make_filter(seed=0), MpcController(PARAMS)
    x = np.array([0.4, 0.1, 0.0, 0.0])
    d_sac, _ = f.sac.act(obs(x))
    d_mpc, _ = mpc.act(obs(x))
    d_blend = blend(d_mpc, d_sac, 12.0)
    d_filter, info = f.act(obs(x, 0.0, lam=12.0))
    assert abs(d_blend - 0.0) > RATE + 0.1  # measured: about -0.38 rad in one step from 0
    assert abs(d_filter - 0.0) <= RATE
    assert info["constrained"] and not info["slack_active"]


def _safe_first_inputs(f, x, dp):
    """[lo, hi] of delta_0 over the hard constraint set (two LPs on the filter's own rows)."""
    qp = f.select(obs(x, dp))
    lo, up = qp.row_bounds(f._stack(obs(x, dp)).copy())
    a = qp.a[:, :-1]
    fin_u, fin_l = np.isfinite(up), np.isfinite(lo)
    a_ub = np.vstack([a[fin_u], -a[fin_l]])
    b_ub = np.concatenate([up[fin_u], -lo[fin_l]])
    c = np.zeros(qp.n)
    c[0] = 1.0
    bounds = [(-DELTA_MAX_RAD, DELTA_MAX_RAD)] * qp.n
    low = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    high = linprog(-c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    return low.fun, -high.fun


def test_a_safe_sac_action_passes_through_unchanged_and_an_unsafe_one_is_projected():
    f = make_filter()
    rng = np.random.default_rng(7)
    passed = projected = 0
    for x, dp in feasible_states(f, 300, rng):
        lo, hi = _safe_first_inputs(f, x, dp)
        ds = float(rng.uniform(-DELTA_MAX_RAD, DELTA_MAX_RAD))
        f.reset()
        delta, info = f.filter(obs(x, dp, lam=math.inf), ds)
        assert not info["slack_active"]
        if lo + 1e-7 <= ds <= hi - 1e-7:
            assert delta == pytest.approx(ds, abs=1e-9)
            passed += 1
        elif ds < lo - 1e-6 or ds > hi + 1e-6:
            # outside the safe interval: the closest safe first input (to the mu_w(lam_pass) weighting)
            assert delta == pytest.approx(min(max(ds, lo), hi), abs=1e-3)
            projected += 1
    assert passed > 50 and projected > 50


@settings(max_examples=300, deadline=None)
@given(x=st.tuples(st.floats(-3, 3), st.floats(-0.6, 0.6), st.floats(-4, 4), st.floats(-3, 3)),
       dp=st.floats(-DELTA_MAX_RAD, DELTA_MAX_RAD), ds=st.floats(-2.0, 2.0),
       lam=st.one_of(st.floats(0, 1e9), st.just(math.inf)),
       mu=st.one_of(st.none(), st.floats(0.05, 1.2)), kappa=st.floats(-0.02, 0.02))
def test_output_always_within_the_actuator_and_rate_bounds(x, dp, ds, lam, mu, kappa):
    f = _property_filter()
    f.reset()
    delta, info = f.filter(obs(x, dp, lam=lam, kappa=np.full(15, kappa), mu=mu), ds)
    assert abs(delta) <= DELTA_MAX_RAD
    assert abs(delta - dp) <= info["rate_max_rad"] <= RATE


_FILTERS = {}


def _property_filter():
    if "f" not in _FILTERS:  # one filter (and one model cache) for all examples
        _FILTERS["f"] = make_filter(v2x_adapted=True)
    return _FILTERS["f"]


def test_counters_are_per_episode():
    f = make_filter()
    x = np.array([0.4, 0.1, 0.0, 0.0])
    d = 0.0
    for _ in range(20):
        d, _ = f.act(obs(x, d, lam=12.0))
        x = MODEL.step(x, d)
    c = f.counters
    assert c["filter_steps"] == 20 and c["filter_constrained"] >= 1 and c["filter_slack_active"] == 0
    assert set(c) >= {"filter_slack_active", "filter_solver_failed", "filter_backup_used", "filter_interventions"}
    f.reset()
    assert all(v == 0 for v in f.counters.values())


def test_a_failing_solver_falls_back_to_the_previous_plan_shifted():
    f = make_filter(FilterConfig(fast_path=False))
    x = np.array([0.1, 0.0, 0.0, 0.0])
    d, _ = f.act(obs(x, 0.0, lam=12.0))
    plan = f._plan.copy()
    model = f.nominal.backend._model  # the real DAQP workspace, allowed no iterations: a real failed solve
    limits = model.settings
    model.settings = {**limits, "iter_limit": 0}
    try:
        d2, info = f.act(obs(MODEL.step(x, d), d, lam=12.0))
    finally:
        model.settings = limits
    assert info["solver_failed"] and info["backup_used"]
    assert d2 == pytest.approx(plan[1], abs=1e-15)
    assert f.counters["filter_backup_used"] == 1


def test_a_state_outside_the_feasible_set_uses_the_slack_and_says_so():
    f = make_filter()
    delta, info = f.act(obs([1.2, 0.3, 1.0, 0.5], 0.0, lam=12.0))
    assert info["slack_active"] and info["slack"] > SLACK_ACTIVE_TOL
    assert f.counters["filter_slack_active"] == 1
    assert abs(delta) <= RATE  # the input constraints stay hard


STATES_TOTAL = 10_002  # >= 10 000 random states, a third for each SAC command mode
STEPS = 400


@pytest.mark.slow
@pytest.mark.parametrize("mode,lam", [("random", 12.0), ("wrong_way", math.inf), ("adversarial", math.inf)])
def test_recursive_feasibility_on_the_nominal_model(mode, lam):
    """From feasible random states, 400 steps with hostile SAC commands: no slack, ever.

    Measured alone, on two cores (one process per core, each a contiguous half of the states):
    see scenarios/filter/RESULTS.md ("The recursive-feasibility test").
    """
    f = make_filter()
    rng = np.random.default_rng({"random": 11, "wrong_way": 12, "adversarial": 13}[mode])
    states = feasible_states(f, STATES_TOTAL // 3, rng)
    worst, totals = run_states(mode, lam, states, STEPS, rng, workers=min(2, os.cpu_count() or 1))
    assert totals["slack_active"] == 0 and totals["solver_failed"] == 0 and totals["backup_used"] == 0
    assert worst[0] <= SLACK_ACTIVE_TOL
    assert worst[1] <= DELTA_MAX_RAD and worst[2] <= RATE + 1e-12
    assert worst[3] <= 0.85 + 1e-6  # |e_y| <= e_max held along every trajectory
    assert totals["constrained"] > 0.3 * len(states) * STEPS  # the filter really had to act



# (x0, delta_prev) of the slow test's states where the slack came on at lambda = inf before the slack's
# quadratic weight was tied to its linear one: DAQP returned "solved" plans that broke an e_y row by up
# to 2e-5 m (slack 3e-6 .. 3e-5 after), so the state left the feasible set (wrong-way: seed 12,
# states 1048, 1262, 1503, 1583, 3232; adversarial: seed 13, states 2479, 3230)
_BROKE_ROWS = [
    ("wrong_way", [0.03032042082138231, -0.022083978870469367, 0.3722981418383504, 0.3599985121459963],
     -0.06645577664895513),
    ("wrong_way", [-0.35036818141963383, -0.10890939059567084, 1.4795542760951848, 0.11048336830484118],
     0.06821197334082624),
    ("wrong_way", [0.03462790551659789, -0.027008583041682244, 1.065519068797622, 0.7465314479874867],
     0.056775434992974994),
    ("wrong_way", [0.30875127346986464, -0.10274689320697233, 0.5325903752804111, 0.8491198185383428],
     -0.2478187722139177),
    ("wrong_way", [0.10338191182877554, -0.029936233571837334, -0.8238636026874346, 0.5650744207109883],
     0.27883268280850393),
    ("adversarial", [-0.23836587214359517, 0.11226646172517346, 1.1873908355036131, 0.9359249531399865],
     0.01697025951025688),
    ("adversarial", [-0.2619667082743693, 0.126880171126245, 0.6488035631522071, 0.9059265918514723],
     0.1884533294819759),
]


@pytest.mark.parametrize("mode,x0,dp", _BROKE_ROWS)
def test_projected_plans_meet_their_rows_at_full_authority(mode, x0, dp):
    """At lambda = inf (mu_w ~ 9e5, slack weight ~ 9e8) every plan meets its rows to 1e-9; no slack, 40 steps."""
    f = make_filter()
    x, d = np.array(x0), dp
    worst = 0.0
    for _ in range(40):
        ds = sac_command(mode, x, f._plan, None)
        o = obs(x, d, lam=math.inf)
        d_new, info = f.filter(o, ds)
        assert not info["slack_active"]
        qp = f._last_qp
        lo, up = qp.row_bounds(f._stack(o))
        g = qp.a[:, :-1] @ f._plan
        worst = max(worst, float(np.max(g - up)), float(np.max(lo - g)))
        d, x = d_new, MODEL.step(x, d_new)
    assert worst <= 1e-9


def test_a_sac_command_a_hair_outside_the_safe_interval_is_not_passed_through():
    """delta_0 = delta_SAC needs a slack of 6.9e-7 here (under SLACK_ACTIVE_TOL): it must be projected, not passed.

    The state is step 331 of a random-command run at lambda = inf (seed 22, state 162); passing such a
    command with its small slack put the state outside the feasible set.
    """
    x = [0.47289205588046995, 0.16895545549854016, 0.212455242448555, 0.3522204542475714]
    dp, ds = 0.06220895897236878, -0.03880025287554262
    f = make_filter()
    delta, info = f.filter(obs(x, dp, lam=math.inf), ds)
    assert info["slack"] <= 1e-12 and info["constrained"]
    assert 0.0 < abs(delta - ds) < 1e-3  # projected into the safe interval, by little
    qp = f._last_qp
    lo, up = qp.row_bounds(f._stack(obs(x, dp)))
    g = qp.a[:, :-1] @ f._plan
    assert max(float(np.max(g - up)), float(np.max(lo - g))) <= 1e-9
