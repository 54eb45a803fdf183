"""The step loop runs with the heap it started from frozen (out of the cyclic collector's scans), and gives it back."""

from __future__ import annotations

import gc

import pytest

from cosim.episode import run_episode
from cosim.plant import Plant
from cosim.scenario import load_scenario

SCENARIO = "scenarios/paper/nominal.yaml"


@pytest.fixture
def freeze_counts(monkeypatch) -> list[int]:
    """The frozen-object count seen by each plant step of the loop."""
    seen: list[int] = []
    step = Plant.step

    def counting(self, *args, **kwargs):
        seen.append(gc.get_freeze_count())
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Plant, "step", counting)
    return seen


def test_loop_freezes_and_unfreezes(freeze_counts) -> None:
    assert gc.get_freeze_count() == 0
    scenario = load_scenario(SCENARIO, ["steps=20", "duration_s=null"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None
    assert len(freeze_counts) == 20 and min(freeze_counts) > 1000  # modules, scenario, controller: all frozen
    assert gc.get_freeze_count() == 0  # the objects are the collector's again


def test_loop_unfreezes_when_a_step_raises(monkeypatch) -> None:
    def boom(self, *args, **kwargs):
        raise RuntimeError("plant failed")

    monkeypatch.setattr(Plant, "step", boom)
    scenario = load_scenario(SCENARIO, ["steps=5", "duration_s=null"])
    with pytest.raises(RuntimeError, match="plant failed"):
        run_episode(scenario, scenario.episodes()[0])
    assert gc.get_freeze_count() == 0


def test_a_frozen_process_is_left_as_it_is(freeze_counts) -> None:
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        scenario = load_scenario(SCENARIO, ["steps=5", "duration_s=null"])
        assert run_episode(scenario, scenario.episodes()[0]).error is None
        # nothing added to what the process froze (a frozen object that is freed leaves the count) ...
        assert len(freeze_counts) == 5 and max(freeze_counts) <= before
        assert before - 100 < gc.get_freeze_count() <= before  # ... and none of it unfrozen
    finally:
        gc.unfreeze()

