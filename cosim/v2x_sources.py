"""V2X source kinds: what both processes know of each source from the scenario, and what it sends.

`SOURCES` maps a source kind to two functions. `declare(config)` lists its sources (name,
message kind, the station ids it speaks for, whether the ego trusts it) from the scenario alone, so the world
process (signers, bus) and the ego process (trust list, bus) agree without talking.
`build(config, context)` makes, on the world side, one callable per source that turns the
step's SUMO sample into its outgoing messages. Adding a source kind is one v2x source class,
its scenario section in `cosim.v2x_config`, and one entry here. Order matters (the channel
model draws in it), so entries are only ever appended.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from pydantic import ValidationError

from cosim.errors import CosimError
from cosim.scenario import describe_error
from cosim.v2x_config import RsuSpec, SpooferSpec, V2XConfig
from v2x.messages import FrictionMethod, FrictionReport, MessageKind, Position
from v2x.sources import (
    Outgoing,
    RateSchedule,
    RoadsideUnit,
    RoadsideUnitConfig,
    VehicleObservation,
    VehicleReporter,
    WatchedLane,
    WeatherService,
    WeatherState,
)

Source = Callable[[float, object], list[Outgoing]]  # (t_s, the bridge's EgoSample) -> messages due


@dataclass(frozen=True)
class Declared:
    """A source as the scenario declares it: the same in both processes."""

    name: str
    kind: MessageKind
    station_ids: frozenset[int] | None = None  # those it may speak for; None: any (vehicles share one key)
    trusted: bool = True


@dataclass(frozen=True)
class SourceContext:
    """What world-side sources may observe: the route, the lanes' true friction, the weather, the seed."""

    route: object
    lane_frictions: Mapping[str, float]
    weather_state: Callable[[float, float], WeatherState]  # (t_s, s_m) -> the weather ahead
    seed: int


@dataclass(frozen=True)
class SourceKind:
    declare: Callable[[V2XConfig], list[Declared]]
    build: Callable[[V2XConfig, SourceContext], list[Source]]


def declared_sources(config: V2XConfig) -> list[Declared]:
    return [d for kind in SOURCES.values() for d in kind.declare(config)]


def source_kinds(config: V2XConfig) -> dict[str, MessageKind]:
    """Source name -> message kind of every source on the bus."""
    return {d.name: d.kind for d in declared_sources(config)}


class Spoofer:
    """Claims a dry road on its stretch of route with a key no one trusts."""

    def __init__(self, spec: SpooferSpec, route) -> None:
        self.spec = spec
        self._schedule = RateSchedule(spec.rate_hz)
        s0, s1 = spec.s_range_m
        self._points = [tuple(route.position_at(s)) for s in (s0, 0.5 * (s0 + s1), s1)]

    def due(self, t_s: float) -> list[Outgoing]:
        out = []
        n = self._schedule.count_due(t_s)
        start, end = self.spec.active_s
        if not (start <= t_s and (end is None or t_s < end)):
            return out
        for i in range(n):
            x, y = self._points[i % len(self._points)]
            report = FrictionReport(station_id=self.spec.station_id, generation_time_s=float(t_s),
                                    position=Position(float(x), float(y)), lane_id="spoofed", mu=self.spec.mu,
                                    mu_sigma=0.01, method=FrictionMethod.DEVICE_FRICTION)
            out.append(Outgoing(self.spec.name, MessageKind.FRICTION, report, (float(x), float(y))))
        return out


def rsu_config(spec: RsuSpec, route) -> RoadsideUnitConfig:
    """Place an RSU by route position; watch the route lanes of the named edges."""
    x, y = route.offset_point(spec.at_s_m, spec.lateral_m)
    watched = []
    for span in route.lanes:
        if span.edge_id in spec.watches:
            px, py = route.position_at(span.s0_m)
            watched.append(WatchedLane(lane_id=span.lane_id, x_m=float(px), y_m=float(py),
                                       length_m=float(span.s1_m - span.s0_m)))
    missing = set(spec.watches) - {span.edge_id for span in route.lanes}
    if missing:
        raise CosimError(f"v2x.rsus.{spec.name}.watches: edges {sorted(missing)} are not on the ego's route")
    try:
        return RoadsideUnitConfig(name=spec.name, station_id=spec.station_id, x_m=float(x), y_m=float(y),
                                  range_m=spec.range_m, rate_hz=spec.rate_hz, watched=tuple(watched),
                                  mu_noise_sigma=spec.mu_noise_sigma, warn_below_mu=spec.warn_below_mu,
                                  validity_duration_s=spec.validity_duration_s)
    except ValidationError as exc:  # one line, as every input error (pydantic's own text runs over several)
        what = describe_error(exc).removeprefix("field <root>: ")
        raise CosimError(f"v2x.rsus.{spec.name}: {what} (the unit stands at at_s_m={spec.at_s_m + 0.0:g})") from None


def _rsus(config: V2XConfig, ctx: SourceContext) -> list[Source]:
    sources = []
    for spec in config.rsus:
        unit = RoadsideUnit(rsu_config(spec, ctx.route), ctx.seed)
        # an insider measures nothing: it claims `reports_mu` on every lane it watches
        seen = ctx.lane_frictions
        if spec.reports_mu is not None:
            seen = {w.lane_id: spec.reports_mu for w in unit.config.watched}
        sources.append(lambda t, sample, unit=unit, seen=seen: unit.due(t, seen))
    return sources


def _vehicles(config: V2XConfig, ctx: SourceContext) -> list[Source]:
    if config.vehicles is None:
        return []
    reporter = VehicleReporter(config.vehicles, ctx.seed)

    def due(t: float, sample) -> list[Outgoing]:
        obs = [VehicleObservation(v.vehicle_id, v.x_m, v.y_m, v.lane_id, v.friction_reading, v.s_m)
               for v in sample.traffic if v.friction_reading is not None]
        return reporter.due(t, obs)

    return [due]


def _weather(config: V2XConfig, ctx: SourceContext) -> list[Source]:
    if config.weather_service is None:
        return []
    service = WeatherService(config.weather_service)
    return [lambda t, sample: service.due(t, ctx.weather_state(t, sample.s_m))]


def _spoofers(config: V2XConfig, ctx: SourceContext) -> list[Source]:
    return [lambda t, sample, s=Spoofer(spec, ctx.route): s.due(t) for spec in config.spoofers]


SOURCES: dict[str, SourceKind] = {
    "rsus": SourceKind(
        lambda c: [Declared(r.name, MessageKind.DENM, frozenset({r.station_id})) for r in c.rsus], _rsus),
    "vehicles": SourceKind(
        lambda c: [] if c.vehicles is None else [Declared(c.vehicles.name, MessageKind.FRICTION)], _vehicles),
    "weather_service": SourceKind(
        lambda c: [] if c.weather_service is None else [
            Declared(c.weather_service.name, MessageKind.WEATHER, frozenset({c.weather_service.station_id}))],
        _weather),
    "spoofers": SourceKind(
        lambda c: [Declared(s.name, MessageKind.FRICTION, trusted=False) for s in c.spoofers], _spoofers),
}
