"""Road kinds: `road.kind` -> the road of one episode (the schema's `RoadConfig` holds each kind's section).

Adding a road kind is a config class with `kind: Literal[...]` and `has_route` in the
schema's `RoadConfig` union, a class with the `cosim.road.Road` methods, and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable

from cosim.road import Road, StraightRoad
from cosim.scenario import EpisodeSpec, Scenario


def _straight(scenario: Scenario, spec: EpisodeSpec) -> Road:
    return StraightRoad(scenario.road.mu, scenario.vehicle.vx_mps, scenario.dt_s)


def _sumo(scenario: Scenario, spec: EpisodeSpec) -> Road:
    from cosim.sumo.road import SumoRoad

    return SumoRoad(scenario.road, scenario.vehicle.vx_mps, scenario.dt_s, spec.seed, episode=spec.index)


ROADS: dict[str, Callable[[Scenario, EpisodeSpec], Road]] = {
    "straight": _straight,
    "sumo": _sumo,
}


def build_road(scenario: Scenario, spec: EpisodeSpec) -> Road:
    """The road of `road.kind` for one episode (not started: enter it)."""
    return ROADS[scenario.road.kind](scenario, spec)
