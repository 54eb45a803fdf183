"""One source per quantity: the ego speed, the time step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.schedulers.variants import SchedulerConfig, build_scheduler
from controllers.vehicle import VehicleParams, discrete_model
from cosim.episode import build_controller, run_episode
from cosim.errors import CosimError
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_one_ego_speed_moves_sumo_and_builds_the_models():
    scenario = load_scenario(ROOT / "scenarios/wet_curve.yaml", ["vehicle.vx_mps=25", "duration_s=2"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert res.error is None
    ds = np.diff(res.trace["s"][:-1])
    assert np.allclose(ds, 25.0 * 0.05, atol=1e-6)  # SUMO moved the ego at the scenario's speed
    controller = build_controller(scenario)
    assert controller.mpc.params.vx_mps == controller.sac.params.vx_mps == 25.0


def test_the_old_second_speed_field_is_refused():
    with pytest.raises(CosimError, match="road.ego_speed_mps: unknown key"):
        load_scenario(ROOT / "scenarios/wet_curve.yaml", ["road.ego_speed_mps=25"])
    with pytest.raises(CosimError, match="vehicle.vx_mps"):
        load_scenario(ROOT / "scenarios/wet_curve.yaml", ["vehicle.vx_mps=60"])


def test_the_discrete_model_carries_its_time_step():
    model = discrete_model(VehicleParams(dt_s=0.02))
    assert model.dt_s == 0.02
    sched = build_scheduler(SchedulerConfig(kind="state", down_time_s=0.1), model)
    span = sched.shaping.lam_nom - sched.shaping.lam_min
    assert sched._down == pytest.approx(span * 0.02 / 0.1)  # the rate limit reads the model's step


def test_scheduler_preview_distance_is_gone():
    with pytest.raises(CosimError, match="scheduler.preview_m: unknown key"):
        load_scenario(ROOT / "scenarios/paper/nominal.yaml", ["scheduler.preview_m=100"])
