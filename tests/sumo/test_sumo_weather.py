"""Weather timeline → surface state → μ (pure, no SUMO)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from cosim.weather import (
    DryingEvent,
    FreezingEvent,
    RainEvent,
    SurfaceEvent,
    WeatherTimeline,
    nominal_friction,
    rain_surface,
)
from v2x.messages import SurfaceState


def test_nominal_table_is_ordered_and_in_cited_ranges():
    order = list(SurfaceState)  # the vocabulary is ordered by slipperiness
    mus = [nominal_friction(s) for s in order]
    assert mus == sorted(mus, reverse=True)
    assert mus[0] == 1.0 and 0.5 <= mus[2] <= 0.7 and 0.3 <= mus[3] <= 0.4
    assert 0.2 <= mus[4] <= 0.3 and 0.05 <= mus[5] <= 0.15


def test_rain_intensity_classes():
    assert rain_surface(0.2)[0] == SurfaceState.DAMP
    assert rain_surface(0.5) == (SurfaceState.WET, pytest.approx(0.70))
    assert rain_surface(5.0)[0] == SurfaceState.WET and 0.5 < rain_surface(5.0)[1] < 0.7
    assert rain_surface(7.6) == (SurfaceState.FLOODED, pytest.approx(0.40))
    assert rain_surface(100.0) == (SurfaceState.FLOODED, pytest.approx(0.30))


def test_smooth_transition_and_state_switch_half_way():
    tl = WeatherTimeline(events=(RainEvent(t_s=10.0, intensity_mm_h=7.0, transition_s=4.0),))
    target = rain_surface(7.0)[1]
    assert tl.friction_at(9.99, "e") == 1.0 and tl.surface_at(9.99, "e") == SurfaceState.DRY
    assert tl.friction_at(12.0, "e") == pytest.approx(0.5 * (1.0 + target))
    assert tl.surface_at(11.9, "e") == SurfaceState.DRY and tl.surface_at(12.0, "e") == SurfaceState.WET
    assert tl.friction_at(14.0, "e") == pytest.approx(target) and tl.friction_at(1e6, "e") == pytest.approx(target)
    mus = [tl.friction_at(10.0 + 0.01 * k, "e") for k in range(401)]
    assert all(a >= b for a, b in zip(mus, mus[1:], strict=False))  # monotone ramp


def test_later_event_starts_from_the_current_value():
    tl = WeatherTimeline(transition_s=10.0, events=(
        FreezingEvent(t_s=0.0), DryingEvent(t_s=5.0, transition_s=0.0)))
    assert tl.friction_at(4.99, "e") < 1.0
    assert tl.friction_at(5.0, "e") == 1.0 and tl.surface_at(5.0, "e") == SurfaceState.DRY


def test_scopes_by_edge_and_s_range():
    tl = WeatherTimeline(events=(
        SurfaceEvent(t_s=0.0, state="ice", edges=("curve",), transition_s=0.0),
        SurfaceEvent(t_s=0.0, state="snow", s_range_m=(1000.0, 1200.0), transition_s=0.0),
    ))
    assert tl.friction_at(1.0, "curve") == nominal_friction(SurfaceState.ICE)
    assert tl.friction_at(1.0, "approach", (0.0, 280.0)) == 1.0
    assert tl.friction_at(1.0, "exit", (534.0, 1734.0)) == nominal_friction(SurfaceState.SNOW)
    assert tl.friction_at(1.0, "exit") == 1.0  # without its route span an s-range event cannot apply
    assert tl.edges_named() == {"curve"}


def test_overrides_and_explicit_friction():
    tl = WeatherTimeline(friction_table={"wet": 0.45}, events=(
        RainEvent(t_s=0.0, intensity_mm_h=3.0, transition_s=0.0),
        SurfaceEvent(t_s=5.0, state="wet", friction=0.52, transition_s=0.0)))
    assert tl.friction_at(1.0, "e") == 0.45 and tl.friction_at(6.0, "e") == 0.52
    assert tl.conditions_at(1.0, "e").rain_mm_h == 3.0 and tl.conditions_at(6.0, "e").rain_mm_h == 0.0


def test_validation():
    with pytest.raises(ValidationError):
        WeatherTimeline(events=({"kind": "hail", "t_s": 1.0},))
    with pytest.raises(ValidationError):
        WeatherTimeline(events=({"kind": "rain", "t_s": 1.0, "intensity_mm_h": 2.0, "typo": 1},))
    with pytest.raises(ValidationError):
        RainEvent(t_s=0.0, intensity_mm_h=2.0, s_range_m=(5.0, 1.0))
    with pytest.raises(ValidationError):
        WeatherTimeline(friction_table={"ice": 0.0})
    tl = WeatherTimeline.model_validate({"events": [{"kind": "snow", "t_s": 2.0, "edges": ["a"]}]})
    assert tl.surface_at(100.0, "a") == SurfaceState.SNOW


class _FakeLanes:
    """Stands in for libsumo's lane/edge domains: counts setFriction calls."""

    def __init__(self):
        self.mu = {"a_0": 1.0, ":j_0_0": 1.0, "b_0": 1.0}
        self.writes = 0

    def getFriction(self, lane):
        return self.mu[lane]

    def setFriction(self, lane, mu):
        self.mu[lane] = mu
        self.writes += 1

    def getIDList(self):
        return ("a", ":j_0", "b")

    def getLaneNumber(self, edge):
        return 1


def test_lane_weather_writes_only_changes_and_averages_junction_lanes():
    from types import SimpleNamespace

    from cosim.sumo.geometry import build_route_geometry
    from cosim.sumo.surface import LaneWeather

    route = build_route_geometry([
        ("a_0", "a", [(0, 0), (100, 0)], 100.0),
        (":j_0_0", ":j_0", [(100, 0), (100, 0)], 0.1),
        ("b_0", "b", [(100, 0), (200, 0)], 100.0),
    ])
    lanes = _FakeLanes()
    api = SimpleNamespace(lane=lanes, edge=lanes)
    tl = WeatherTimeline(events=(SurfaceEvent(t_s=1.0, state="ice", edges=("b",), transition_s=1.0),))
    weather = LaneWeather.build(tl, route, api)
    assert weather.apply(lanes, 0.0) == 0 and lanes.writes == 0  # dry = SUMO's default: nothing to write
    assert weather.apply(lanes, 1.5) == 2  # b_0 and the junction lane
    assert lanes.mu[":j_0_0"] == pytest.approx(0.5 * (1.0 + lanes.mu["b_0"]))
    weather.apply(lanes, 2.0)
    writes = lanes.writes
    for t in (2.05, 2.1, 50.0):
        assert weather.apply(lanes, t) == 0
    assert lanes.writes == writes and lanes.mu["b_0"] == pytest.approx(0.10) and lanes.mu["a_0"] == 1.0
