"""No accepted scenario field is ignored: every field of the schema is read by the engine in a real run.

Field reads are recorded on the two strict bases while every bundled scenario, every controller kind
and every scheduler variant runs for a few steps (real SUMO, real Zenoh), and the run folder is
written. A field the engine never reads fails this test, so one cannot be added silently; the few
fields only one mode reads (sumo-gui, split mode) are listed with that reason.
"""

from __future__ import annotations

import types
import typing
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from controllers.kinds import CONTROLLERS
from controllers.params import Params
from controllers.schedulers.variants import VARIANTS
from cosim.episode import run_episode
from cosim.runs import write_run
from cosim.scenario import Scenario, validate_scenario
from v2x.params import Params as V2XParams

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = sorted(p for p in (ROOT / "scenarios").rglob("*.yaml") if p.name != "suite.yaml" and "ci" not in p.parts
                 and "variants" not in yaml.safe_load(p.read_text()))  # a study file (`cosim batch`) is no scenario

# (class, field): why no run here reads it
ONLY_IN_ANOTHER_MODE = {
    ("SumoRoadConfig", "gui"): "read by the bridge's launch only when sumo-gui is asked for (needs a display)",
    ("LinkLossSignal", "memory_s"): "read once the link is lost after a hazard (the blackout tests, 40 s in)",
    ("MisbehaviourConfig", "tolerance"): "read once a report has peers enough to be judged (test_misbehaviour.py)",
    ("MisbehaviourConfig", "strikes"): "read once a report has peers enough to be judged (test_misbehaviour.py)",
}
DISCRIMINATORS = {"kind"}  # a union's tag: pydantic reads it to pick the class, the engine never needs to

# what the bundled scenarios leave at its default: every weather event kind, every latency model, an outage
WEATHER = {"initial": "damp", "transition_s": 2.0, "friction_table": {"wet": 0.55},
           "events": [{"kind": "rain", "t_s": 0.0, "intensity_mm_h": 3.0, "edges": ["curve"]},
                      {"kind": "drying", "t_s": 0.1, "s_range_m": [0.0, 400.0]},
                      {"kind": "freezing", "t_s": 0.2, "edges": ["exit"]},
                      {"kind": "snow", "t_s": 0.3},
                      {"kind": "surface", "t_s": 0.4, "state": "ice", "friction": 0.08, "transition_s": 0.0}]}
OUTAGE = [{"t_start_s": 0.0, "t_end_s": 0.3, "center_xy_m": [0.0, 0.0], "radius_m": 5000.0}]


def schema_fields(model: type[BaseModel], seen: set | None = None) -> set[tuple[str, str]]:
    """(class name, field) of every field reachable from `model`, through unions, tuples and dicts."""
    seen = set() if seen is None else seen
    if model in seen:
        return set()
    seen.add(model)
    out = set()
    for name, info in model.model_fields.items():
        out.add((model.__name__, name))
        for sub in _models_in(info.annotation):
            out |= schema_fields(sub, seen)
    return out


def _models_in(annotation) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType) or args:
        return [m for a in args for m in _models_in(a)]
    return []


@pytest.fixture
def reads(monkeypatch):
    seen: set[tuple[str, str]] = set()

    def getattribute(self, name):
        cls = type(self)
        if name in cls.__pydantic_fields__:
            seen.add((cls.__name__, name))
        return object.__getattribute__(self, name)

    def start():
        monkeypatch.setattr(Params, "__getattribute__", getattribute, raising=False)
        monkeypatch.setattr(V2XParams, "__getattribute__", getattribute, raising=False)

    return seen, start


def short(path: Path, **sets) -> Scenario:
    data = yaml.safe_load(path.read_text())
    data.setdefault("name", path.stem)
    data.pop("duration_s", None)
    data["steps"] = 20
    for key, value in sets.items():
        node = data
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return validate_scenario(data, str(path))


@pytest.mark.slow
def test_every_scenario_field_is_read(reads, tmp_path):
    seen, start = reads
    wet = ROOT / "scenarios/wet_curve.yaml"
    runs = [short(p) for p in BUNDLED]
    runs += [short(wet, **{"controller.kind": k}) for k in CONTROLLERS if k != "hybrid"]
    runs += [short(wet, **{"scheduler.kind": v}) for v in VARIANTS]
    runs += [short(wet, **{"controller.mpc.solver": "osqp", "controller.mpc.osqp": "defaults",
                           "road.traffic.warmup_s": 1.0, "road.weather": WEATHER, "v2x.channel.outages": OUTAGE,
                           "v2x.channel.latency_kind": kind}) for kind in ("exponential", "uniform")]
    runs += [short(wet, **{"plant.model": "nonlinear", "plant.substeps": 3})]
    runs += [short(wet, **{"controller.kind": "filter", "controller.mpc.v2x_adapted": False}),
             short(ROOT / "scenarios/corner_ics.yaml", **{"controller.kind": "filter"})]  # its QP binds here
    runs += [validate_scenario({**yaml.safe_load((ROOT / "scenarios/paper/nominal.yaml").read_text()),
                                "steps": None, "duration_s": 1.0})]
    start()  # validation reads every field: only what the engine reads from here on counts
    for i, scenario in enumerate(runs):
        results = [run_episode(scenario, spec) for spec in scenario.episodes()[:1]]
        assert results[0].error is None, results[0].error
        if i < 2:
            write_run(scenario, results, tmp_path / str(i))
    unread = {f for f in schema_fields(Scenario) - seen - set(ONLY_IN_ANOTHER_MODE) if f[1] not in DISCRIMINATORS}
    assert not unread, f"scenario fields accepted but never read: {sorted(unread)}"


def test_the_guard_catches_an_ignored_field(reads):
    """A field nobody reads (as scheduler.preview_m was) shows up as unread."""
    seen, start = reads

    class Probe(Params):
        used: float = 1.0
        ignored: float = 2.0

    probe = Probe()
    start()
    assert probe.used == 1.0
    assert schema_fields(Probe) - seen == {("Probe", "ignored")}
