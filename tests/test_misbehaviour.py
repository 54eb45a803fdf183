"""An insider (a valid key, false friction) is caught by the consistency check, and only it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from v2x.misbehaviour import MisbehaviourConfig, MisbehaviourDetector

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
@pytest.mark.parametrize("name", ["wet_curve", "icy_curve", "rain_onset", "blackout", "spoofed"])
def test_no_honest_source_is_distrusted_in_the_suite(name):
    sc = load_scenario(ROOT / f"scenarios/{name}.yaml")
    res = run_episode(sc, sc.episodes()[0])
    assert res.error is None and res.summary["v2x"]["misbehaviour"]["distrusted"] == []
