"""Message builders fed by plain data: roadside units, vehicles ahead, a weather service.

No SUMO here: the caller passes the ground truth of the step (lane frictions, vehicle states,
surface state) and each source returns the messages due at that time as :class:`Outgoing`
items. Each source keeps its own schedule; call ``due`` once per step with increasing times.
Randomness (the RSU's measurement noise) comes from a generator derived from the run seed and
the source name; which vehicles are equipped is a hash of (seed, source, vehicle id), so it does
not depend on the order in which vehicles appear.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType

import msgspec
import numpy as np
from pydantic import Field, model_validator

from v2x.channel import link_generator
from v2x.lockstep import SOURCE_PATTERN
from v2x.messages import (
    MU_DECODE_MAX,
    ActionId,
    AdhesionSubCause,
    CauseCode,
    FrictionMethod,
    FrictionReport,
    MessageKind,
    Payload,
    Position,
    PrecipitationType,
    RoadConditionWarning,
    SurfaceState,
    WeatherBroadcast,
    confidence_from_sigma,
)
from v2x.params import Params


class Outgoing(msgspec.Struct, frozen=True):
    """A message a source wants to send this step.

    ``tx_xy_m`` is the sender's position for the channel distance; ``None`` for a sender whose
    messages are not range-limited (e.g. a weather service on a backhaul).
    """

    source: str
    kind: MessageKind
    payload: Payload
    tx_xy_m: tuple[float, float] | None


def _unit_hash(*parts: object) -> float:
    """Uniform in [0, 1) from a SHA-256 of the parts (stable across runs and platforms)."""
    digest = hashlib.sha256("\x1f".join(map(str, parts)).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little") / 2.0**64


def station_id_for(*parts: object) -> int:
    """A stable 32-bit station id derived from names (e.g. ``station_id_for(seed, "vehicles", veh_id)``)."""
    return int(_unit_hash("station", *parts) * 2**32)


class RateSchedule:
    """Times ``phase_s + n / rate_hz``; :meth:`count_due` says how many fell in (last call, t].

    The first call starts the schedule at the current slot (no catch-up burst from time 0).
    """

    def __init__(self, rate_hz: float, phase_s: float = 0.0) -> None:
        self.period_s = 1.0 / rate_hz
        self.phase_s = phase_s
        self._next_index: int | None = None

    def count_due(self, t_s: float) -> int:
        """Number of scheduled times in the interval since the previous call, up to and including ``t_s``."""
        if t_s + 1e-9 < self.phase_s:
            return 0
        last = math.floor((t_s - self.phase_s) / self.period_s + 1e-9)
        if self._next_index is None:
            self._next_index = last
        n = last - self._next_index + 1
        if n <= 0:
            return 0
        self._next_index = last + 1
        return n


class WatchedLane(Params):
    """A lane section an RSU observes: where the section starts and how long it is."""

    lane_id: str = Field(min_length=1, max_length=128)
    x_m: float
    y_m: float
    length_m: float = Field(100.0, ge=0.0, description="stretch covered downstream of (x_m, y_m)")


class RoadsideUnitConfig(Params):
    """A roadside unit that measures lane friction and broadcasts DENM-like warnings."""

    name: str = Field(pattern=SOURCE_PATTERN)
    station_id: int = Field(ge=0, le=2**32 - 1)
    x_m: float
    y_m: float
    range_m: float = Field(500.0, gt=0.0, description="sensing range and DENM relevance distance")
    rate_hz: float = Field(2.0, gt=0.0, le=1000.0, description="repetition rate")
    watched: tuple[WatchedLane, ...] = Field(min_length=1)
    mu_noise_sigma: float = Field(0.05, ge=0.0, le=1.0, description="std dev of the RSU's friction measurement")
    warn_below_mu: float | None = Field(None, gt=0.0, description="only warn below this mu; None: always report")
    validity_duration_s: float = Field(600.0, gt=0.0, le=86_400.0, description="DENM validity (ETSI's default)")
    phase_s: float = Field(0.0, ge=0.0)

    @model_validator(mode="after")
    def _watched_in_range(self) -> RoadsideUnitConfig:
        for lane in self.watched:
            d = math.hypot(lane.x_m - self.x_m, lane.y_m - self.y_m)
            if d > self.range_m:
                raise ValueError(f"watched lane {lane.lane_id!r} is {d:.0f} m away, beyond range_m={self.range_m}")
        return self


_ADHESION_BY_SURFACE = MappingProxyType({
    SurfaceState.SNOW: AdhesionSubCause.SNOW_ON_ROAD,
    SurfaceState.ICE: AdhesionSubCause.ICE_ON_ROAD,
})


class RoadsideUnit:
    """Builds :class:`~v2x.messages.RoadConditionWarning` s from the true friction of its watched lanes.

    Parameters
    ----------
    config
        The unit's configuration.
    seed
        Run seed; the noise generator is ``link_generator(seed, "source/" + name)``.
    """

    def __init__(self, config: RoadsideUnitConfig, seed: int) -> None:
        self.config = config
        self._rng: np.random.Generator = link_generator(seed, f"source/{config.name}")
        self._schedule = RateSchedule(config.rate_hz, config.phase_s)
        self._action_seq = 0
        self._active: dict[str, int] = {}  # lane -> action sequence of its current event

    def _action_for(self, lane_id: str) -> int:
        seq = self._active.get(lane_id)
        if seq is None:
            seq = self._active[lane_id] = self._action_seq
            self._action_seq = (self._action_seq + 1) % 2**16
        return seq

    def due(
        self, t_s: float, lane_mu: Mapping[str, float], surface: SurfaceState | None = None
    ) -> list[Outgoing]:
        """Warnings due at ``t_s`` given the true friction per lane id (missing / non-finite lanes are skipped)."""
        cfg = self.config
        out: list[Outgoing] = []
        n_due = self._schedule.count_due(t_s)
        if n_due == 0:  # most steps: nothing to build
            return out
        subcause = AdhesionSubCause.UNAVAILABLE if surface is None else _ADHESION_BY_SURFACE.get(
            surface, AdhesionSubCause.UNAVAILABLE)
        interval_ms = min(max(round(1000.0 / cfg.rate_hz), 1), 10_000)
        confidence = confidence_from_sigma(cfg.mu_noise_sigma)
        for _ in range(n_due):
            noise = self._rng.normal(0.0, 1.0, size=len(cfg.watched)) * cfg.mu_noise_sigma  # one draw per lane
            for lane, eps in zip(cfg.watched, noise, strict=True):
                true_mu = lane_mu.get(lane.lane_id)
                if true_mu is None or not math.isfinite(true_mu):
                    continue
                measured = min(max(true_mu + float(eps), 0.0), MU_DECODE_MAX)
                if cfg.warn_below_mu is not None and measured >= cfg.warn_below_mu:
                    self._active.pop(lane.lane_id, None)  # event over: the next one gets a new action id
                    continue
                warning = RoadConditionWarning(
                    station_id=cfg.station_id,
                    action_id=ActionId(cfg.station_id, self._action_for(lane.lane_id)),
                    detection_time_s=float(t_s),
                    reference_time_s=float(t_s),
                    event_position=Position(float(lane.x_m), float(lane.y_m)),
                    relevance_distance_m=float(cfg.range_m),
                    validity_duration_s=float(cfg.validity_duration_s),
                    transmission_interval_ms=interval_ms,
                    cause=CauseCode.ADVERSE_WEATHER_ADHESION,
                    subcause=int(subcause),
                    mu_estimate=measured,
                    mu_confidence=confidence,
                    event_length_m=float(lane.length_m),
                    lane_id=lane.lane_id,
                )
                out.append(Outgoing(cfg.name, MessageKind.DENM, warning, (cfg.x_m, cfg.y_m)))
        return out


class VehicleObservation(msgspec.Struct, frozen=True):
    """What the caller knows about one vehicle this step (``mu_reading`` e.g. from device.friction)."""

    vehicle_id: str
    x_m: float
    y_m: float
    lane_id: str
    mu_reading: float
    s_m: float | None = None


class VehicleReporterConfig(Params):
    """Friction reports from equipped vehicles at a CAM-like rate (EN 302 637-2: 1-10 Hz)."""

    name: str = Field("vehicles", pattern=SOURCE_PATTERN)
    rate_hz: float = Field(10.0, gt=0.0, le=1000.0)
    equipped_share: float = Field(0.3, ge=0.0, le=1.0)
    method: FrictionMethod = FrictionMethod.DEVICE_FRICTION
    mu_sigma: float = Field(0.1, ge=0.0, le=1.0, description="reported one-sigma uncertainty of the reading")
    max_vehicles: int = Field(10_000, ge=1, description="bound on vehicles tracked at once")


class VehicleReporter:
    """Builds :class:`~v2x.messages.FrictionReport` s for the equipped share of the vehicles passed in.

    Each equipped vehicle reports at ``rate_hz`` with its own phase (hash of seed and id), so the
    fleet does not transmit in lockstep.
    """

    def __init__(self, config: VehicleReporterConfig, seed: int) -> None:
        self.config = config
        self.seed = seed
        self._schedules: dict[str, RateSchedule] = {}
        # vehicle id -> (equipped, station id): two SHA-256 per vehicle once, not per vehicle and step
        self._ids: dict[str, tuple[bool, int]] = {}

    def _identity(self, vehicle_id: str) -> tuple[bool, int]:
        hit = self._ids.get(vehicle_id)
        if hit is None:
            if len(self._ids) >= 2 * self.config.max_vehicles:  # a bound; the values are pure functions of the id
                self._ids.clear()
            equipped = _unit_hash(self.seed, self.config.name, vehicle_id, "equipped") < self.config.equipped_share
            hit = self._ids[vehicle_id] = (equipped, station_id_for(self.seed, self.config.name, vehicle_id))
        return hit

    def is_equipped(self, vehicle_id: str) -> bool:
        """Deterministic in (seed, source name, vehicle id); the expected share is ``equipped_share``."""
        return self._identity(vehicle_id)[0]

    def station_id(self, vehicle_id: str) -> int:
        """The vehicle's station id (stable hash)."""
        return self._identity(vehicle_id)[1]

    def due(self, t_s: float, vehicles: Sequence[VehicleObservation]) -> list[Outgoing]:
        """Reports due at ``t_s``, in vehicle-id order; vehicles absent from ``vehicles`` are forgotten."""
        cfg = self.config
        present = {v.vehicle_id: v for v in vehicles if self.is_equipped(v.vehicle_id)}
        for gone in set(self._schedules) - set(present):
            del self._schedules[gone]
        out: list[Outgoing] = []
        for vid in sorted(present):
            sched = self._schedules.get(vid)
            if sched is None:
                if len(self._schedules) >= cfg.max_vehicles:
                    continue
                phase = _unit_hash(self.seed, cfg.name, vid, "phase") / cfg.rate_hz
                sched = self._schedules[vid] = RateSchedule(cfg.rate_hz, phase)
            v = present[vid]
            n_due = sched.count_due(t_s)
            if n_due == 0 or not math.isfinite(v.mu_reading):
                continue
            report = FrictionReport(
                station_id=self.station_id(vid),
                generation_time_s=float(t_s),
                position=Position(float(v.x_m), float(v.y_m)),
                lane_id=v.lane_id[:128],
                mu=min(max(float(v.mu_reading), 0.0), MU_DECODE_MAX),
                mu_sigma=float(cfg.mu_sigma),
                method=cfg.method,
                s_m=None if v.s_m is None else max(float(v.s_m), 0.0),
            )
            out.extend([Outgoing(cfg.name, MessageKind.FRICTION, report, (v.x_m, v.y_m))] * n_due)
        return out


class WeatherState(msgspec.Struct, frozen=True):
    """Ground-truth weather the service reports."""

    precipitation: PrecipitationType = PrecipitationType.NONE
    precipitation_rate_mmph: float = 0.0
    visibility_m: float = 10_000.0
    surface: SurfaceState = SurfaceState.DRY
    water_film_mm: float = 0.0


class WeatherServiceConfig(Params):
    """A weather service broadcasting periodically and whenever the state changes."""

    name: str = Field("weather", pattern=SOURCE_PATTERN)
    station_id: int = Field(9000, ge=0, le=2**32 - 1)
    rate_hz: float = Field(0.2, gt=0.0, le=100.0)
    validity_s: float = Field(30.0, gt=0.0, le=86_400.0)
    tx_xy_m: tuple[float, float] | None = Field(None, description="transmitter position; None: not range-limited")
    phase_s: float = Field(0.0, ge=0.0)


class WeatherService:
    """Builds :class:`~v2x.messages.WeatherBroadcast` s: on its schedule, and at once when the state changes."""

    def __init__(self, config: WeatherServiceConfig) -> None:
        self.config = config
        self._schedule = RateSchedule(config.rate_hz, config.phase_s)
        self._last: WeatherState | None = None

    def due(self, t_s: float, state: WeatherState) -> list[Outgoing]:
        """At most one broadcast per call: when scheduled or when ``state`` differs from the last one sent."""
        cfg = self.config
        scheduled = self._schedule.count_due(t_s) > 0
        if not scheduled and state == self._last:
            return []
        self._last = state
        rate = state.precipitation_rate_mmph if state.precipitation is not PrecipitationType.NONE else 0.0
        msg = WeatherBroadcast(
            station_id=cfg.station_id,
            generation_time_s=float(t_s),
            precipitation=state.precipitation,
            precipitation_rate_mmph=min(max(float(rate), 0.0), 500.0),
            visibility_m=min(max(float(state.visibility_m), 0.0), 100_000.0),
            surface=state.surface,
            water_film_mm=min(max(float(state.water_film_mm), 0.0), 100.0),
            validity_s=float(cfg.validity_s),
        )
        return [Outgoing(cfg.name, MessageKind.WEATHER, msg, cfg.tx_xy_m)]
