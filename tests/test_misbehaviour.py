"""An insider (a valid key, false friction) is caught by the consistency check, and only it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from v2x.messages import ActionId, CauseCode, FrictionReport, MessageKind, Position, RoadConditionWarning
from v2x.misbehaviour import MisbehaviourConfig, MisbehaviourDetector
from v2x.security import VerifiedMessage
from v2x.world_model import WorldModel, WorldModelConfig

ROOT = Path(__file__).resolve().parents[1]


def test_the_score_needs_net_disagreements():
    det = MisbehaviourDetector(MisbehaviourConfig(strikes=3))
    ice = [[("vehicles", 0.15, 0.1, 10.0), ("rsu_b", 0.2, 0.05, 10.0)]]
    det.judge("liar", 1.0, 0.05, 10.0, ice, 0.01)
    det.judge("liar", 1.0, 0.05, 10.0, ice, 0.01)
    det.judge("liar", 0.15, 0.05, 10.0, ice, 0.01)  # one agreement takes one back
    det.judge("liar", 1.0, 0.05, 10.0, ice, 0.01)
    assert det.distrusted == set()
    det.judge("liar", 1.0, 0.05, 10.0, ice, 0.01)
    assert det.distrusted == {"liar"} and det.judged == 5 and det.disagreements == 4


def test_without_witnesses_nobody_is_judged():
    det = MisbehaviourDetector(MisbehaviourConfig())
    det.judge("liar", 1.0, 0.05, 10.0, [[("vehicles", 0.15, 0.1, 10.0)]], 0.01)  # one peer: not enough
    det.judge("liar", 1.0, 0.05, 10.0, [[("liar", 0.1, 0.1, 10.0), ("liar", 0.1, 0.1, 10.0)]], 0.01)  # itself
    det.judge("liar", 1.0, 0.05, 100.0, [[("a", 0.1, 0.1, 10.0), ("b", 0.1, 0.1, 10.0)]], 0.01)  # too old
    assert det.judged == 0 and not det.distrusted


@pytest.mark.slow
def test_the_insider_scenario():
    def run(*sets):
        sc = load_scenario(ROOT / "scenarios/insider.yaml", list(sets))
        res = run_episode(sc, sc.episodes()[0])
        assert res.error is None, res.error
        bend = (res.trace["s"] >= 808) & (res.trace["s"] <= 931)
        return res.summary["v2x"]["misbehaviour"], float(np.nanmean(res.trace["mu_est"][bend]))

    caught, mu_caught = run()
    fooled, mu_fooled = run("v2x.world_model.misbehaviour.enabled=false")
    assert caught["distrusted"] == ["rsu_bend"] and caught["unused"] > 0
    assert fooled["distrusted"] == []
    assert mu_caught < 0.3 < mu_fooled  # the ice stays known only when the liar is caught


@pytest.mark.slow
@pytest.mark.parametrize(("name", "seed"), [("wet_curve", 0), ("icy_curve", 0), ("rain_onset", 0), ("blackout", 0),
                                          ("blackout", 1), ("spoofed", 0)])
def test_no_honest_source_is_distrusted_in_the_suite(name, seed):
    """Neither witness speaks against an honest source (blackout seed 1: the edge bin past the ice)."""
    sc = load_scenario(ROOT / f"scenarios/{name}.yaml", [f"seed={seed}"])
    res = run_episode(sc, sc.episodes()[0])
    mb = res.summary["v2x"]["misbehaviour"]
    assert res.error is None and mb["distrusted"] == []
    assert mb["own"]["judged"] > 0 and mb["own"]["contradictions"] == 0


def _fr(x: float, mu: float, station: int, t: float = 0.0):
    return VerifiedMessage("vehicles", MessageKind.FRICTION, 0, t,
                           FrictionReport(station, t, Position(x, 0.0), "l", mu, 0.1))


def _dn(x: float, mu: float, length: float, t: float = 0.0, sender: str = "rsu_bend"):
    payload = RoadConditionWarning(5, ActionId(5, 0), t, t, Position(x, 0.0), 300.0, 600.0, 500,
                                   CauseCode.ADVERSE_WEATHER_ADHESION, 0, mu, 0.9, event_length_m=length)
    return VerifiedMessage(sender, MessageKind.DENM, 0, t, payload)


def _on_route(x: float, y: float) -> float | None:
    return x if abs(y) < 10.0 and x >= 0.0 else None


def test_a_partial_edge_bin_of_a_warning_is_not_judged():
    """Ice over [105, 201]: the edge bins [100, 110) and [200, 210) hold the surface beside it too."""
    wm = WorldModel(_on_route, WorldModelConfig(misbehaviour=MisbehaviourConfig(strikes=1)))
    for station, x in enumerate((101.0, 102.0, 204.0, 205.0)):  # honest vehicles on the dry road beside the ice
        wm.ingest(_fr(x, 0.9, station), 0.0)
    assert wm.ingest(_dn(105.0, 0.15, 96.0), 0.0)
    assert wm.misbehaviour.judged == 0 and not wm.misbehaviour.distrusted
    for station, x in enumerate((151.0, 152.0), start=10):  # vehicles on the ice agree
        wm.ingest(_fr(x, 0.15, station), 0.0)
    assert wm.ingest(_dn(105.0, 0.15, 96.0, t=1.0), 1.0)
    assert wm.misbehaviour.judged == 1 and wm.misbehaviour.disagreements == 0


def test_the_ego_witnesses_each_report_of_its_bin_once():
    wm = WorldModel(_on_route, WorldModelConfig(misbehaviour=MisbehaviourConfig(strikes=2)))
    wm.ingest(_dn(100.0, 1.0, 100.0, t=0.0), 0.0)  # the only voice about [100, 200]
    wm.witness(150.0, 1.0, 0.0, 0.2)
    wm.witness(155.0, 1.1, 0.0, 0.2)  # the same report in the same bin: judged once
    assert wm.misbehaviour.own_judged == 1 and not wm.misbehaviour.distrusted
    wm.ingest(_dn(100.0, 1.0, 100.0, t=1.5), 1.5)
    wm.witness(160.0, 1.6, 0.0, 0.2)
    assert wm.misbehaviour.distrusted == {"rsu_bend"} and wm.friction_ahead(100.0, 100.0, 2.0) is None
    wm.witness(30.0, 2.0, 0.0, 0.2)  # no report where the ego is: nothing to judge
    assert wm.misbehaviour.own_judged == 2
