"""V2X in the episode loop: sources fed by the SUMO bridge, the Zenoh lockstep bus, the ego's world model.

World side (`WorldSideV2X`), per step: roadside units report the true friction of
the edges they watch (+ noise), vehicles ahead report their friction-device
readings, the weather service reports the worst surface ahead, spoofers send
their lies; every message is signed, passed through the channel model and
published with its delivery time, then the step's end marker.
Ego side (`EgoSideV2X`): waits for the marker, verifies what is due, folds it into
the world model and answers the scheduler's questions in plain data.
`V2XWorldRoad` runs the world side with the road (in this process, or in the world
process of split mode); `EgoV2X` is the ego's end; `embedded` wires both here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from controllers.schedulers.base import FrictionAhead, WeatherNow
from cosim.errors import CosimError
from cosim.v2x_config import RsuSpec, SpooferSpec, V2XConfig
from v2x.channel import ChannelModel
from v2x.errors import V2XError
from v2x.messages import FrictionMethod, FrictionReport, MessageKind, Position, PrecipitationType, SurfaceState
from v2x.pipeline import EgoSide, PublisherSide
from v2x.security import Signer, TrustList, Verifier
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
from v2x.world_model import WorldModel

# cosim.weather surface states -> the broadcast's, and back to the scheduler's names
TO_V2X_SURFACE = {"dry": SurfaceState.DRY, "damp": SurfaceState.DAMP, "wet": SurfaceState.WET,
                  "flooded": SurfaceState.STANDING_WATER, "snow": SurfaceState.SNOW, "ice": SurfaceState.ICE}
FROM_V2X_SURFACE = {SurfaceState.DRY: "dry", SurfaceState.DAMP: "damp", SurfaceState.WET: "wet",
                    SurfaceState.STANDING_WATER: "flooded", SurfaceState.SLUSH: "snow", SurfaceState.SNOW: "snow",
                    SurfaceState.FROST: "ice", SurfaceState.ICE: "ice", SurfaceState.BLACK_ICE: "ice"}
SURFACE_ORDER = ("dry", "damp", "wet", "flooded", "snow", "ice")  # increasingly slippery


def key_seeds(config: V2XConfig) -> dict[str, str]:
    """Source name -> key seed of every legitimate source: the ego's trust list."""
    seeds = {r.name: r.key_seed or f"cosim-{r.name}" for r in config.rsus}
    if config.vehicles is not None:
        seeds[config.vehicles.name] = config.vehicles_key_seed
    if config.weather_service is not None:
        seeds[config.weather_service.name] = config.weather_key_seed
    return seeds


def source_kinds(config: V2XConfig) -> dict[str, MessageKind]:
    kinds = {r.name: MessageKind.DENM for r in config.rsus}
    if config.vehicles is not None:
        kinds[config.vehicles.name] = MessageKind.FRICTION
    if config.weather_service is not None:
        kinds[config.weather_service.name] = MessageKind.WEATHER
    kinds.update({s.name: MessageKind.FRICTION for s in config.spoofers})
    return kinds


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
        if not self.spec.active_s[0] <= t_s < self.spec.active_s[1]:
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
    except ValueError as exc:
        raise CosimError(f"v2x.rsus.{spec.name}: {exc}") from None


class WorldSideV2X:
    """Builds and publishes each step's messages from what the SUMO bridge knows."""

    def __init__(self, config: V2XConfig, road, seed: int, publisher) -> None:
        bridge = road.bridge
        self.config, self.bridge, self.weather = config, bridge, road.config.weather
        route = bridge.route
        self.route = route
        self.rsus = [RoadsideUnit(rsu_config(spec, route), seed) for spec in config.rsus]
        self.vehicles = VehicleReporter(config.vehicles, seed) if config.vehicles is not None else None
        self.weather_service = WeatherService(config.weather_service) if config.weather_service is not None else None
        self.spoofers = [Spoofer(s, route) for s in config.spoofers]
        self._profiles = [(span, self.weather.profile(span.edge_id, (span.s0_m, span.s1_m)))
                          for span in route.lanes if not span.internal]  # compiled once: read every step
        signers = {name: Signer.from_seed(name, seed_text) for name, seed_text in key_seeds(config).items()}
        signers.update({s.name: Signer.from_seed(s.name, s.key_seed) for s in config.spoofers})
        self.side = PublisherSide(signers, ChannelModel(config.channel, seed), publisher)
        self.last_counts: dict[str, int] = {}  # frames per source of the last step: its lockstep marker

    def weather_state(self, t_s: float, s_m: float) -> WeatherState:
        worst, rain = "dry", 0.0
        for span, profile in self._profiles:
            if span.s1_m < s_m or span.s0_m > s_m + self.config.weather_radius_m:
                continue
            cond = profile.conditions_at(t_s)
            rain = max(rain, cond.rain_mm_h)
            if SURFACE_ORDER.index(cond.state) > SURFACE_ORDER.index(worst):
                worst = cond.state
        return WeatherState(precipitation=PrecipitationType.RAIN if rain > 0 else PrecipitationType.NONE,
                            precipitation_rate_mmph=rain, surface=TO_V2X_SURFACE[worst])

    def step(self, k: int, sample) -> dict[str, int]:
        t = sample.t_s
        outgoing: list[Outgoing] = []
        if self.rsus:
            lane_mu = self.bridge.lane_frictions()
            for rsu in self.rsus:
                outgoing += rsu.due(t, lane_mu)
        if self.vehicles is not None:
            obs = [VehicleObservation(v.vehicle_id, v.x_m, v.y_m, v.lane_id, v.friction_reading, v.s_m)
                   for v in sample.traffic if v.friction_reading is not None]
            outgoing += self.vehicles.due(t, obs)
        if self.weather_service is not None:
            outgoing += self.weather_service.due(t, self.weather_state(t, sample.s_m))
        for spoofer in self.spoofers:
            outgoing += spoofer.due(t)
        try:
            report = self.side.step(k, t, outgoing, (sample.x_m, sample.y_m))
        except V2XError as exc:
            raise CosimError(f"v2x: the bus failed at t={t:.2f} s: {exc}") from None
        self.last_counts = report.published
        return {"v2x_sent": report.offered, "v2x_lost": report.lost_in_channel, "v2x_dropped": report.dropped_by_bus}


class RouteLocator:
    """(s, lateral offset) of a point against the route, exact, from a grid of the segments near each cell.

    Every received message is located twice (plausibility, world-model bin). Each cell of
    ``cell_m`` lists the segments that come within ``margin_m`` of it, so the nearest of those is
    the nearest of the route whenever it lies within ``margin_m``; farther points (and points in
    no cell) take the search over the whole polyline. The last few answers are kept (RSUs repeat
    positions).
    """

    def __init__(self, route, cell_m: float = 10.0, margin_m: float = 20.0, memo: int = 256) -> None:
        self.route, self.cell_m, self.margin_m, self._memo_size = route, cell_m, margin_m, memo
        p0, p1 = route.points_m[:-1], route.points_m[1:]
        lo = np.floor((np.minimum(p0, p1) - margin_m) / cell_m).astype(int)
        hi = np.floor((np.maximum(p0, p1) + margin_m) / cell_m).astype(int)
        cells: dict[tuple[int, int], list[int]] = {}
        for j in range(len(p0)):
            for cx in range(lo[j, 0], hi[j, 0] + 1):
                for cy in range(lo[j, 1], hi[j, 1] + 1):
                    cells.setdefault((cx, cy), []).append(j)
        self._cells = {c: np.array(js) for c, js in cells.items()}
        self._memo: dict[tuple[float, float], tuple[float, float]] = {}

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        hit = self._memo.get((x, y))
        if hit is None:
            segments = self._cells.get((math.floor(x / self.cell_m), math.floor(y / self.cell_m)))
            hit = None if segments is None else self.route.project_on(segments, x, y)
            if hit is None or abs(hit[1]) > self.margin_m:
                hit = self.route.project(x, y)
            if len(self._memo) >= self._memo_size:
                self._memo.pop(next(iter(self._memo)))
            self._memo[(x, y)] = hit
        return hit


@dataclass
class EgoV2XStatus:
    friction_ahead: FrictionAhead | None
    weather: WeatherNow | None
    trace: dict[str, float] = field(default_factory=dict)


class EgoSideV2X:
    """Receives, verifies and folds messages into the world model; answers in plain data."""

    def __init__(self, config: V2XConfig, route, subscriber) -> None:
        self.config = config
        trust = TrustList.from_seeds(key_seeds(config))
        locate = RouteLocator(route)

        def distance_to_road(x: float, y: float) -> float:
            return abs(locate(x, y)[1])

        def s_of(x: float, y: float) -> float | None:
            s, offset = locate(x, y)
            return s if abs(offset) <= config.verifier.max_distance_to_road_m else None

        self.verifier = Verifier(trust, config.verifier, distance_to_road)
        self.world = WorldModel(s_of, config.world_model)
        self.side = EgoSide(subscriber, self.verifier, self.world)

    def step(self, k: int, t_s: float, s_m: float) -> EgoV2XStatus:
        try:
            report = self.side.step(k, t_s)
        except V2XError as exc:
            raise CosimError(f"v2x: the ego side failed at t={t_s:.2f} s: {exc}") from None
        rejected = len(report.deliveries) - len(report.accepted)  # each delivery is verified once
        est = self.world.friction_ahead(s_m, self.config.preview_m, t_s)
        info = self.world.weather(t_s)
        friction = None if est is None else FrictionAhead(mu=est.mu, age_s=est.age_s, confidence=est.confidence,
                                                       distance_m=est.distance_ahead_m)
        weather = None if info is None else WeatherNow(FROM_V2X_SURFACE[info.broadcast.surface], info.age_s)
        trace = {"v2x_delivered": len(report.deliveries), "v2x_accepted": len(report.accepted),
                 "v2x_rejected": rejected, "mu_est": est.mu if est else float("nan"),
                 "mu_est_age": est.age_s if est else float("nan"),
                 "mu_est_conf": est.confidence if est else float("nan")}
        return EgoV2XStatus(friction, weather, trace)

    def summary(self) -> dict[str, Any]:
        return {"receiver": dict(sorted(self.verifier.counts.items()))}


class V2XWorldRoad:
    """A SUMO road whose every advance also runs the world side of V2X; its counts join the road sample."""

    def __init__(self, road, config: V2XConfig, seed: int, publisher_factory, owns_publisher: bool = True) -> None:
        self.road, self.config, self.seed = road, config, seed
        self._factory, self._owns = publisher_factory, owns_publisher
        self.publisher = None
        self.world: WorldSideV2X | None = None

    @property
    def last(self):
        return self.road.last

    @property
    def render_log(self):
        return self.road.render_log

    def start(self) -> None:
        self.road.start()
        try:
            self.publisher = self._factory()
            self.publisher.wait_ready()
        except V2XError as exc:
            raise CosimError(f"v2x: the bus did not come up: {exc}") from None
        self.world = WorldSideV2X(self.config, self.road, self.seed, self.publisher)

    def advance(self, k: int):
        sample = self.road.advance(k)
        counts = self.world.step(k, self.road.last)
        return replace(sample, extra={**sample.extra, **counts})

    def preview(self, s_m: float, n: int):
        return self.road.preview(s_m, n)

    def write_back(self, x) -> None:
        self.road.write_back(x)

    def route_geometry(self):
        return self.road.route_geometry()

    def route_xy(self):
        return self.road.route_xy()

    def close(self) -> None:
        try:
            if self.publisher is not None and self._owns:
                self.publisher.close()
        finally:
            self.road.close()


class EgoV2X:
    """The ego's end of the bus: the receiver, world model and scheduler inputs (built once the route is known)."""

    def __init__(self, config: V2XConfig, subscriber, closer) -> None:
        self.config, self.subscriber, self._closer = config, subscriber, closer
        self.ego: EgoSideV2X | None = None

    def start(self, route) -> None:
        try:
            self.subscriber.wait_ready()
        except V2XError as exc:
            raise CosimError(f"v2x: the bus did not come up: {exc}") from None
        self.ego = EgoSideV2X(self.config, route, self.subscriber)

    def step(self, k: int, sample) -> EgoV2XStatus:
        return self.ego.step(k, sample.t_s, sample.s_m)

    def summary(self) -> dict[str, Any]:
        return self.ego.summary() if self.ego is not None else {}

    def close(self) -> None:
        self._closer()


def embedded(config: V2XConfig, road, seed: int, run_id: str) -> tuple[V2XWorldRoad, EgoV2X]:
    """Both ends in this process: two Zenoh peer sessions over loopback (explicit endpoints, no scouting)."""
    from v2x.sessions import EmbeddedBus

    bus_config = config.bus.model_copy(update={"run_id": run_id})
    try:
        bus = EmbeddedBus(bus_config, source_kinds(config))
    except V2XError as exc:
        raise CosimError(f"v2x: cannot open the Zenoh bus: {exc}") from None
    world = V2XWorldRoad(road, config, seed, lambda: bus.publisher, owns_publisher=False)  # the bus closes it
    return world, EgoV2X(config, bus.subscriber, bus.close)
