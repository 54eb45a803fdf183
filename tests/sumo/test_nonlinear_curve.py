"""The nonlinear plant with SUMO in the loop: friction per axle from the lanes, a curve beyond mu g."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.sumo.road import SumoRoad
from tests.sumo.sumo_helpers import REPO

# wet_curve net: R = 60 m arc on edge `curve`; at 15 m/s it demands v^2 / R = 3.75 m/s^2
WET_CURVE = REPO / "scenarios" / "wet_curve.yaml"


def _curve_scenario(controller: str, mu: float):
    event = f"{{kind: surface, t_s: 0.0, state: wet, friction: {mu}, edges: [curve], transition_s: 0.0}}"
    return load_scenario(WET_CURVE, ["v2x.enabled=false", "scheduler.kind=fixed", f"controller.kind={controller}",
                                     "controller.mpc.v2x_adapted=false", "plant.model=nonlinear",
                                     f"road.weather.events=[{event}]"])


def test_mu_at_reads_the_lane_friction_sumo_holds_along_the_route():
    scenario = _curve_scenario("mpc", 0.3)
    road = SumoRoad(scenario.road, scenario.vehicle.vx_mps, scenario.dt_s, 0)
    road.start()
    try:
        s = np.linspace(0.0, road.bridge.route.length_m - 0.01, 400)
        np.testing.assert_array_equal([road.mu_at(v) for v in s], road.bridge.surface_friction(s))
        assert road.mu_at(400.0) == pytest.approx(0.3) and road.mu_at(100.0) == pytest.approx(1.0)
        assert road.mu_at(-5.0) == road.mu_at(0.0)  # the rear axle behind the route start: its first lane
    finally:
        road.close()


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["mpc", "pid", "hybrid"])
def test_a_curve_demanding_more_than_mu_g_is_lost_by_every_controller(controller):
    """mu = 0.3 on the curve: mu g = 2.94 m/s^2 < 3.75 m/s^2; no steering can hold it, e_y grows."""
    result = run_episode(s := _curve_scenario(controller, 0.3), s.episodes()[0])
    assert result.error is None
    e_y = result.trace["e_y"]
    on_curve = np.isclose(result.trace["mu_true"], 0.3)
    assert np.any(on_curve)
    assert result.metrics["max_abs_ey"] > 5.0  # metres: the ego slides off the curve
    k0 = int(np.argmax(on_curve))
    assert np.max(np.abs(e_y[k0:])) > 10 * np.max(np.abs(e_y[1:k0]))


@pytest.mark.slow
def test_the_dry_curve_is_held():
    """mu = 1.0: the curve uses 38 % of mu g; the MPC holds it within the initial offset."""
    result = run_episode(s := _curve_scenario("mpc", 1.0), s.episodes()[0])
    assert result.error is None and result.metrics["max_abs_ey"] <= 0.1
