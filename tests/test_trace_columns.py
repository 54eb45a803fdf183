"""A trace column two stages of the step both write is an error, never a silent overwrite."""

from __future__ import annotations

from pathlib import Path

import pytest

from controllers.kinds import CONTROLLERS, ControllerKind
from cosim.episode import run_episode
from cosim.errors import CosimError
from cosim.scenario import load_scenario
from cosim.world import embedded_world

ROOT = Path(__file__).resolve().parents[1]


class Overwriter:
    name = "overwriter"
    counters: dict = {}

    def reset(self) -> None:
        pass

    def act(self, obs):
        return 0.0, {"lambda": 99.0}  # the loop writes lambda itself


def test_a_controller_writing_a_loop_column_fails_the_episode(monkeypatch):
    monkeypatch.setitem(CONTROLLERS, "overwriter", ControllerKind(lambda params, config: Overwriter()))
    scenario = load_scenario(ROOT / "scenarios/paper/nominal.yaml", ["controller.kind=overwriter", "steps=5"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error == "trace columns ['lambda'] are written by two stages of the step"


def test_a_step_listener_writing_a_road_column_fails_the_episode():
    scenario = load_scenario(ROOT / "scenarios/wet_curve.yaml", ["duration_s=1", "v2x.enabled=false"])

    def world(sc, spec, stack):
        env = embedded_world(sc, spec, stack)
        env.road.add_step_listener(lambda k, sample: {"x": 0.0})
        return env

    res = run_episode(scenario, scenario.episodes()[0], world)
    assert res.error is not None and "['x'] written twice" in res.error


def test_clash_message_names_every_column():
    from cosim.episode import column_clash

    err = column_clash({"a": 1, "b": 2}, {"b": 3}, {"a": 0, "c": 1})
    assert isinstance(err, CosimError) and str(err) == "trace columns ['a', 'b'] are written by two stages of the step"
    with pytest.raises(CosimError):
        raise err
