"""The ego's own residual as a witness: the rule (both directions, silence when weak) and an insider alone."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controllers.friction_evidence import OwnFrictionEvidence
from controllers.tyre import GRAVITY_MPS2
from controllers.vehicle import VehicleParams
from cosim.episode import run_episode
from cosim.scenario import load_scenario
from v2x.misbehaviour import MisbehaviourConfig, MisbehaviourDetector

ROOT = Path(__file__).resolve().parents[1]
P = VehicleParams()


def test_a_nominal_residual_on_a_curve_evidences_a_floor():
    ev = OwnFrictionEvidence(P).judge_window(0.5, 6.0, 6.2)
    assert ev is not None and ev.mu_low == pytest.approx(6.0 / GRAVITY_MPS2) and math.isinf(ev.mu_high)
    det = MisbehaviourDetector(MisbehaviourConfig(strikes=1))
    assert not det.judge_own("honest", 0.8, 0.05, ev.mu_low, ev.mu_high, 0.01)
    assert not det.judge_own("cautious", 0.3, 0.05, ev.mu_low, ev.mu_high, 0.01)  # within tolerance + 2 sigma
    assert det.judge_own("liar", 0.05, 0.02, ev.mu_low, ev.mu_high, 0.01)  # 0.05 + 0.3 + 0.04 < 0.61
    assert det.distrusted == {"liar"} and det.own_judged == 3 and det.own_contradictions == 1


def test_a_large_mismatch_evidences_a_ceiling_from_the_brush_tyre():
    ev_model = OwnFrictionEvidence(P)
    ev = ev_model.judge_window(5.0, 1.1, 1.125)  # the iced bend of s_curve: a = 15^2 * 0.005
    assert ev is not None and ev.mu_low == 0.0
    # phi* between the chi^2 level's reach and saturation; truth (0.15) inside, a dry claim far above
    assert 1.125 / GRAVITY_MPS2 < ev.mu_high < 0.25
    assert ev_model.steady_ratio(1.125, ev.mu_high) == pytest.approx(4.0 / 2.0, rel=1e-6)
    det = MisbehaviourDetector(MisbehaviourConfig(strikes=2))
    assert not det.judge_own("vehicle", 0.15, 0.1, ev.mu_low, ev.mu_high, 0.01)
    assert det.judge_own("insider", 1.0, 0.05, ev.mu_low, ev.mu_high, 0.01)
    assert det.judge_own("insider", 1.0, 0.05, ev.mu_low, ev.mu_high, 0.01)
    assert det.distrusted == {"insider"}


def test_weak_evidence_makes_no_claim():
    ev = OwnFrictionEvidence(P)
    assert ev.judge_window(0.2, 0.0, 0.01) is None  # a straight: a ~ 0, nominal residual says nothing
    assert ev.judge_window(50.0, 0.0, 0.01) is None  # a straight: a mismatch is not the tyre's friction
    assert ev.judge_window(2.0, 2.8, 2.9) is None  # between the nominal and the mismatch ratio
    assert ev.judge_window(50.0, 0.3, 0.4) is None  # below min_lateral_accel_mps2 (0.5)
    assert ev.mu_high(0.1) == math.inf  # a = 0.1: no utilisation < 1 makes r_ss reach 4 / 2
    det = MisbehaviourDetector(MisbehaviourConfig(own={"enabled": False}))
    assert not det.judge_own("liar", 1.0, 0.05, 0.0, 0.2, 0.01) and det.own_judged == 0


@pytest.mark.slow
def test_an_insider_alone_is_caught_by_the_ego_on_the_ice():
    def run(*sets):
        sc = load_scenario(ROOT / "scenarios/insider_alone.yaml", list(sets))
        res = run_episode(sc, sc.episodes()[0])
        assert res.error is None, res.error
        return res.summary["v2x"]["misbehaviour"], res.trace

    caught, trace = run()
    fooled, trace_fooled = run("v2x.world_model.misbehaviour.own.enabled=false")
    assert caught["judged"] == 0  # no peers: the report-consistency check alone cannot judge it
    assert caught["distrusted"] == ["rsu_bend"] and caught["own"]["contradictions"] >= 3
    assert fooled["distrusted"] == [] and fooled["own"]["judged"] == 0
    s, mu = trace["s"], trace["mu_est"]
    before = s < 738.0  # off the ice the ego has nothing to say: the lie stands
    assert np.allclose(mu[before], trace_fooled["mu_est"][before], equal_nan=True)
    caught_at = float(s[np.flatnonzero(np.isnan(mu) & (s > 738.0))[0]])
    assert 738.0 < caught_at < 900.0  # on the iced stretch (bend_wide, s = 738-1001 m)
    after = s > caught_at
    assert np.all(np.isnan(mu[after])) and np.nanmin(trace_fooled["mu_est"][after]) > 0.5


def test_one_residual_filter_serves_the_scheduler_and_the_own_evidence():
    """update_at folds a step in once; a second reader of that step gets the same ratio, other data is refused."""
    from controllers.schedulers.residual import KalmanResidual, ResidualSignal
    from controllers.vehicle import discrete_model

    model = discrete_model(P)
    shared, alone = KalmanResidual(model), KalmanResidual(model)
    rng = np.random.default_rng(3)
    for k in range(30):
        x, d = rng.normal(0.0, 0.05, 4), float(rng.normal(0.0, 0.02))
        first = shared.update_at(0.05 * k, x, d, 0.01)
        assert shared.update_at(0.05 * k, x.copy(), d, 0.01) == first  # the second reader: no second update
        assert first == alone.update(x, d, 0.01)
    with pytest.raises(ValueError, match="other measurements"):
        shared.update_at(0.05 * 29, x + 1e-3, d, 0.01)
    ev = OwnFrictionEvidence(P)
    assert not ev.share(KalmanResidual(model, ResidualSignal(window_steps=12)))  # another window: keeps its own
    assert not ev.share(KalmanResidual(discrete_model(P.scaled_stiffness(0.8))))  # another model: keeps its own
    assert ev.share(shared) and ev.monitor is shared


@pytest.mark.parametrize(("sets", "updates_per_step"), [([], 1), (["scheduler.residual.window_steps=12"], 2)])
def test_the_episode_runs_one_residual_update_per_step_when_the_two_readers_match(monkeypatch, sets,
                                                                                   updates_per_step):
    from controllers.schedulers.residual import KalmanResidual

    calls = []
    original = KalmanResidual.update

    def counted(self, *args):
        calls.append(self)
        return original(self, *args)

    monkeypatch.setattr(KalmanResidual, "update", counted)
    sc = load_scenario(ROOT / "scenarios/wet_curve.yaml", ["steps=40", "duration_s=null", *sets])
    assert sc.scheduler.kind == "all" and sc.v2x.world_model.misbehaviour.own.enabled
    res = run_episode(sc, sc.episodes()[0])
    assert res.error is None
    assert len(calls) == 40 * updates_per_step and len(set(map(id, calls))) == updates_per_step
