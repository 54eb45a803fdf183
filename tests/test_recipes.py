"""The extension recipes of docs/architecture.md, each done for real: a controller, a scheduler signal,
a road kind and a V2X source, added through the documented mappings and run through the engine."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field

from controllers.base import Observation
from controllers.kinds import CONTROLLERS, ControllerKind
from controllers.params import Params
from controllers.schedulers.variants import SIGNALS, VARIANTS, Signal
from cosim.episode import run_episode
from cosim.road import RoadLifetime, RoadSample
from cosim.roads import ROADS
from cosim.scenario import Scenario, StraightRoadConfig, load_scenario
from cosim.sumo.config import SumoRoadConfig
from cosim.v2x_sources import SOURCES, Declared, SourceKind
from v2x.messages import FrictionMethod, FrictionReport, MessageKind, Position
from v2x.sources import Outgoing

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios/paper/nominal.yaml"


class HoldSteer:
    """Recipe 'a controller': reset / act / counters; here a constant command."""

    name = "hold"

    def __init__(self, delta_rad: float) -> None:
        self.delta_rad = delta_rad

    def reset(self) -> None:
        pass

    def act(self, obs: Observation) -> tuple[float, dict]:
        return self.delta_rad, {"held": True}

    @property
    def counters(self) -> dict[str, int]:
        return {}


def test_recipe_add_a_controller(monkeypatch):
    monkeypatch.setitem(CONTROLLERS, "hold", ControllerKind(lambda params, config: HoldSteer(0.01)))
    scenario = load_scenario(NOMINAL, ["controller.kind=hold", "steps=20"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None and np.all(res.trace["delta"][:-1] == 0.01) and np.all(res.trace["held"][:-1] == 1)
    assert res.trace["e_y"][-1] > res.trace["e_y"][0]  # a constant left steer drifts left


def test_recipe_add_a_scheduler_signal(monkeypatch):
    monkeypatch.setitem(SIGNALS, "half", lambda config, model: Signal(lambda inputs: 0.5))
    monkeypatch.setitem(VARIANTS, "half", ("half",))
    scenario = load_scenario(NOMINAL, ["controller.kind=hybrid", "scheduler.kind=half", "steps=20"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None
    assert np.all(res.trace["lambda"][:-1] == 6.0) and np.all(res.trace["g_half"][:-1] == 0.5)


class ArcRoadConfig(Params):
    """Recipe 'a road kind', step 1: its section, with `kind` and `has_route`."""

    has_route: ClassVar[bool] = False
    kind: Literal["arc"] = "arc"
    radius_m: float = Field(200.0, gt=0)


class ArcRoad(RoadLifetime):
    """Step 2: the Road methods; a constant-curvature analytic road."""

    def __init__(self, kappa: float, speed_mps: float, dt_s: float) -> None:
        self.kappa, self.speed_mps, self.dt_s = kappa, speed_mps, dt_s

    def start(self) -> None:
        pass

    def advance(self, k: int) -> RoadSample:
        t = k * self.dt_s
        return RoadSample(t_s=t, s_m=self.speed_mps * t, kappa=self.kappa, mu_true=1.0)

    def preview(self, s_m: float, n: int) -> np.ndarray:
        return np.full(n, self.kappa)

    def write_back(self, x) -> None:
        pass

    def close(self) -> None:
        pass

    def route_xy(self):
        return None


class ArcScenario(Scenario):
    """Step 1 in the schema's `RoadConfig` union (done here by a subclass instead of an edit)."""

    road: Annotated[StraightRoadConfig | SumoRoadConfig | ArcRoadConfig, Field(discriminator="kind")] = \
        StraightRoadConfig()


def test_recipe_add_a_road_kind(monkeypatch):
    monkeypatch.setitem(ROADS, "arc", lambda sc, spec: ArcRoad(1.0 / sc.road.radius_m, sc.vehicle.vx_mps, sc.dt_s))
    scenario = ArcScenario.model_validate({"name": "arc", "steps": 600, "road": {"kind": "arc", "radius_m": 150.0},
                                           "initial_state": {"e_y": 0.0, "e_psi": 0.0},
                                           "plant": {"tyre": "linear"}})  # the true plant = the MPC's model
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None and np.all(res.trace["kappa"][:-1] == 1.0 / 150.0)
    # the MPC regulates about the steady cornering solution: no standing lateral error on the arc
    assert abs(res.trace["e_y"][-1]) < 1e-6 and res.trace["delta"][-2] > 0.0


def test_recipe_add_a_v2x_source(monkeypatch):
    """Steps 2-3 of the recipe (a source and its SOURCES entry); its configuration is in code here."""

    def declare(config):
        return [Declared("probe", MessageKind.FRICTION, frozenset({4242}))]

    def build(config, ctx):
        def due(t_s: float, sample) -> list[Outgoing]:
            report = FrictionReport(station_id=4242, generation_time_s=t_s, position=Position(sample.x_m, sample.y_m),
                                    lane_id=sample.lane_id, mu=0.3, mu_sigma=0.02,
                                    method=FrictionMethod.DEVICE_FRICTION)
            return [Outgoing("probe", MessageKind.FRICTION, report, (sample.x_m, sample.y_m))]
        return [due]

    monkeypatch.setitem(SOURCES, "probe", SourceKind(declare, build))
    scenario = load_scenario(ROOT / "scenarios/wet_curve.yaml",
                             ["duration_s=2", "v2x.rsus=[]", "v2x.vehicles=null", "v2x.weather_service=null"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None, res.error
    assert np.nansum(res.trace["v2x_accepted"]) > 0  # trusted: the ego verified and used them
    assert np.nanmin(res.trace["mu_est"]) < 0.4 and res.summary["v2x"]["receiver"].get("accepted", 0) > 0
