"""Writes the weather timeline's friction into SUMO lanes (``lane.setFriction``) when it changes."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType

from cosim.errors import CosimError
from cosim.sumo.geometry import RouteGeometry
from cosim.weather import FrictionProfile, WeatherTimeline

_CHANGE_TOL = 1e-9


@dataclass
class LaneWeather:
    """The timeline compiled per lane, plus the μ last written to each lane.

    Normal route lanes get the profile of their edge and route span (so that
    ``s_range_m`` events apply per edge they overlap), the other lanes of a
    route edge the profile of the edge over the ego's span of it; internal junction lanes
    get the mean of their neighbouring route lanes, as netconvert does; lanes
    of edges off the route that an event names get that edge's profile.
    """

    normal: tuple[tuple[str, FrictionProfile], ...]
    internal: tuple[tuple[str, str, str], ...]  # (lane, previous normal lane, next normal lane)
    settled_after_s: float
    applied: dict[str, float] = field(default_factory=dict)
    _settled_written: bool = False

    @classmethod
    def build(cls, timeline: WeatherTimeline, route: RouteGeometry, api: ModuleType) -> LaneWeather:
        """Compile ``timeline`` for the route's lanes and every edge it names.

        Raises
        ------
        CosimError
            If an event names an edge that is not in the net.
        """
        known = set(api.edge.getIDList())
        unknown = sorted(timeline.edges_named() - known)
        if unknown:
            normal_edges = sorted(e for e in known if not e.startswith(":"))
            raise CosimError(f"road.weather.events: edges {unknown} are not in the net; its edges: {normal_edges}")
        normal: list[tuple[str, FrictionProfile]] = []
        internal: list[tuple[str, str, str]] = []
        spans = route.lanes
        for i, span in enumerate(spans):
            if not span.internal:
                normal.append((span.lane_id, timeline.profile(span.edge_id, (span.s0_m, span.s1_m))))
                continue
            prev = next((p.lane_id for p in reversed(spans[:i]) if not p.internal), None)
            nxt = next((n.lane_id for n in spans[i + 1:] if not n.internal), None)
            internal.append((span.lane_id, prev or nxt or span.lane_id, nxt or prev or span.lane_id))
        route_edges = {span.edge_id for span in spans}
        # the other lanes of a multi-lane route edge get the edge's profile over the ego's span of it
        on_route = {lane for lane, _ in normal}
        for edge in sorted(e for e in route_edges if not e.startswith(":")):
            lanes = [f"{edge}_{k}" for k in range(api.edge.getLaneNumber(edge))]
            if all(lane in on_route for lane in lanes):
                continue
            mine = [sp for sp in spans if sp.edge_id == edge]
            profile = timeline.profile(edge, (min(sp.s0_m for sp in mine), max(sp.s1_m for sp in mine)))
            normal.extend((lane, profile) for lane in lanes if lane not in on_route)
        for edge in sorted(timeline.edges_named() - route_edges):
            profile = timeline.profile(edge)
            normal.extend((f"{edge}_{k}", profile) for k in range(api.edge.getLaneNumber(edge)))
        settled = max((p.settled_after_s for _, p in normal), default=0.0)
        lanes = [lane for lane, _ in normal] + [lane for lane, _, _ in internal]
        applied = {lane: float(api.lane.getFriction(lane)) for lane in lanes}
        return cls(tuple(normal), tuple(internal), settled, applied)

    def apply(self, lane_api, t_s: float) -> int:
        """Write μ(t_s) into every lane whose value changed; returns the number of ``setFriction`` calls."""
        if self._settled_written:
            return 0
        t = max(t_s, 0.0)
        values = {lane: profile.friction_at(t) for lane, profile in self.normal}
        for lane, prev, nxt in self.internal:
            values[lane] = 0.5 * (values.get(prev, self.applied[prev]) + values.get(nxt, self.applied[nxt]))
        writes = 0
        for lane, mu in values.items():
            if abs(mu - self.applied[lane]) > _CHANGE_TOL:
                lane_api.setFriction(lane, mu)
                self.applied[lane] = mu
                writes += 1
        self._settled_written = t > self.settled_after_s
        return writes

    def current(self, lane_id: str) -> float:
        """μ last written to (or read from) ``lane_id``."""
        return self.applied[lane_id]
