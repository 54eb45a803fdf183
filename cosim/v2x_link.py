"""V2X in the episode loop: sources fed by the SUMO bridge, the Zenoh lockstep bus, the ego's world model.

World side (`WorldSideV2X`), a step listener of the SUMO road: per step, roadside units
report the true friction of the edges they watch (+ noise), vehicles ahead report their
friction-device readings, the weather service reports the worst surface ahead, spoofers
send their lies; every message is signed, passed through the channel model and published
with its delivery time, then the step's end marker.
Ego side (`EgoV2X`): waits for the marker, verifies what is due, folds it into the world
model and answers the scheduler's questions in plain data. With the ego's own state it also
witnesses: `controllers.friction_evidence` turns its model residual and lateral acceleration into
an interval for the friction under it, and the world model judges the reports of that place
against it (`v2x.misbehaviour`, ``own``).
Which process holds which side, and who opens and closes the bus, is `cosim.world`'s
(embedded) and `cosim.split`'s (split mode) business; both sides here only take what they use.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Mapping
from typing import Any

import msgspec
import numpy as np

from controllers.friction_evidence import OwnFrictionEvidence
from controllers.schedulers.base import FrictionAhead, WeatherNow
from controllers.vehicle import VehicleParams
from cosim.errors import CosimError
from cosim.v2x_config import V2XConfig
from cosim.v2x_sources import SOURCES, SourceContext
from cosim.weather import WeatherTimeline
from v2x.bus import BusPublisher, BusSubscriber
from v2x.channel import ChannelModel
from v2x.errors import V2XError
from v2x.messages import PrecipitationType, SurfaceState
from v2x.pipeline import EgoSide, PublisherSide
from v2x.security import Signer, TrustList, Verifier
from v2x.sources import (
    Outgoing,
    WeatherState,
)
from v2x.world_model import WorldModel

SURFACE_LABELS = {s: s.label for s in SurfaceState}  # a look-up per step, not a property call


class WorldSideV2X:
    """Builds and publishes each step's messages from what SUMO knows: a step listener of the SUMO road.

    ``lane_frictions`` is the road's live view of the route lanes' true friction (what the RSUs
    measure), ``weather`` the scenario's timeline (what the weather service reports).
    """

    def __init__(self, config: V2XConfig, route, lane_frictions: Mapping[str, float], weather: WeatherTimeline,
                 seed: int, publisher: BusPublisher, signers: Mapping[str, Signer]) -> None:
        self.config, self.weather = config, weather
        self._profiles = [(span, self.weather.profile(span.edge_id, (span.s0_m, span.s1_m)))
                          for span in route.lanes if not span.internal]  # compiled once: read every step
        # the spans in route order: those meeting [s, s + radius] are one slice, found by bisection
        s0s, s1s = [span.s0_m for span, _ in self._profiles], [span.s1_m for span, _ in self._profiles]
        ordered = all(a <= b for a, b in zip(s0s, s0s[1:], strict=False)) and all(
            a <= b for a, b in zip(s1s, s1s[1:], strict=False))
        self._span_bounds = (s0s, s1s) if ordered else None
        context = SourceContext(route, lane_frictions, self.weather_state, seed)
        self.sources = [source for kind in SOURCES.values() for source in kind.build(config, context)]
        self.side = PublisherSide(signers, ChannelModel(config.channel, seed), publisher)
        self.last_counts: dict[str, int] = {}  # frames per source of the last step: its lockstep marker

    def weather_state(self, t_s: float, s_m: float) -> WeatherState:
        worst, rain = SurfaceState.DRY, 0.0  # the states are ordered by slipperiness
        profiles, end_m = self._profiles, s_m + self.config.weather_radius_m
        if self._span_bounds is not None:  # the slice with s1 >= s_m and s0 <= end_m, in the same order
            s0s, s1s = self._span_bounds
            profiles = profiles[bisect_left(s1s, s_m):bisect_right(s0s, end_m)]
        for span, profile in profiles:
            if span.s1_m < s_m or span.s0_m > end_m:
                continue
            cond = profile.conditions_at(t_s)
            rain = max(rain, cond.rain_mm_h)
            worst = max(worst, cond.state)
        return WeatherState(precipitation=PrecipitationType.RAIN if rain > 0 else PrecipitationType.NONE,
                            precipitation_rate_mmph=rain, surface=worst)

    def step(self, k: int, sample) -> dict[str, int]:
        """The road's step listener: this step's messages from the bridge's sample; their counts for the trace."""
        t = sample.t_s
        outgoing: list[Outgoing] = []
        for source in self.sources:
            outgoing += source(t, sample)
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


class EgoV2XStatus(msgspec.Struct):
    friction_ahead: FrictionAhead | None
    weather: WeatherNow | None
    trace: dict[str, float] = msgspec.field(default_factory=dict)
    silent_s: float | None = None  # since any source was last heard (accepted); None: never heard


class EgoV2X:
    """The ego's end of V2X: receiver, world model and the scheduler's inputs in plain data.

    Built once the route is known, on a subscriber that is ready; whoever opened the
    subscriber closes it.
    """

    def __init__(self, config: V2XConfig, route, subscriber: BusSubscriber, trust: TrustList,
                 vehicle: VehicleParams | None = None) -> None:
        self.config = config
        own = config.world_model.misbehaviour.own
        self.evidence = None if vehicle is None or not (own.enabled and config.world_model.misbehaviour.enabled) \
            else OwnFrictionEvidence(vehicle, nominal_ratio=own.nominal_ratio, mismatch_ratio=own.mismatch_ratio,
                                     transient_margin=own.transient_margin,
                                     min_lateral_accel_mps2=own.min_lateral_accel_mps2)
        self.witnessed_steps = 0  # steps whose own evidence made a claim
        locate = RouteLocator(route)

        def distance_to_road(x: float, y: float) -> float:
            return abs(locate(x, y)[1])

        def s_of(x: float, y: float) -> float | None:
            s, offset = locate(x, y)
            return s if abs(offset) <= config.verifier.max_distance_to_road_m else None

        self.verifier = Verifier(trust, config.verifier, distance_to_road)
        self.world = WorldModel(s_of, config.world_model)
        self.side = EgoSide(subscriber, self.verifier, self.world)
        self.subscriber = subscriber
        self.markers_expected = self.markers_received = 0  # lockstep markers: one per step expected

    def step(self, k: int, t_s: float, s_m: float, own: tuple[np.ndarray, float, float] | None = None) -> EgoV2XStatus:
        """``own``: the ego's (x_k, delta_{k-1}, kappa_{k-1}), its own friction evidence (None: no witness)."""
        try:
            report = self.side.step(k, t_s)
        except V2XError as exc:
            raise CosimError(f"v2x: the ego side failed at t={t_s:.2f} s: {exc}") from None
        if self.evidence is not None and own is not None:
            evidence = self.evidence.update(t_s, *own)
            if evidence is not None:
                self.witnessed_steps += 1
                self.world.witness(s_m, t_s, evidence.mu_low, evidence.mu_high)
        rejected = len(report.deliveries) - len(report.accepted)  # each delivery is verified once
        markers = self.subscriber.markers_last_step
        self.markers_expected += 1
        self.markers_received += markers
        est = self.world.friction_ahead(s_m, self.config.preview_m, t_s)
        info = self.world.weather(t_s)
        friction = None if est is None else FrictionAhead(mu=est.mu, age_s=est.age_s, confidence=est.confidence,
                                                       distance_m=est.distance_ahead_m)
        weather = None if info is None else WeatherNow(SURFACE_LABELS[info.broadcast.surface], info.age_s)
        trace = {"v2x_delivered": len(report.deliveries), "v2x_accepted": len(report.accepted),
                 "v2x_rejected": rejected, "mu_est": est.mu if est else float("nan"),
                 "mu_est_age": est.age_s if est else float("nan"),
                 "mu_est_conf": est.confidence if est else float("nan"),
                 "v2x_markers_expected": 1.0, "v2x_markers_received": float(markers)}
        heard = self.world.last_heard_s
        return EgoV2XStatus(friction, weather, trace, None if heard is None else max(t_s - heard, 0.0))

    def share_residual(self, monitor) -> bool:
        """Let the own-evidence check read ``monitor`` (the scheduler's model-residual filter) rather than run a
        second copy of it; True if it does (same model and window), False if it keeps its own or has none."""
        return self.evidence is not None and self.evidence.share(monitor)

    def marker_totals(self) -> dict[str, int]:
        """Lockstep markers over the episode: expected (one per step), received for those steps, and for no step."""
        return {"expected": self.markers_expected, "received": self.markers_received,
                "unplaced": self.subscriber.markers_unplaced()}

    def lockstep_error(self, totals: dict[str, int]) -> str | None:
        """The episode's error when another sender disturbed the lockstep (markers it did not expect), else None."""
        if totals["received"] == totals["expected"] and totals["unplaced"] == 0:
            return None
        return (f"v2x: the lockstep was disturbed: {totals['expected']} step markers expected, "
                f"{totals['received']} received for those steps and {totals['unplaced']} for no step "
                "(another sender on the run's keys; see v2x_markers_* in the trace)")

    def summary(self) -> dict[str, Any]:
        mb = self.world.misbehaviour
        return {"receiver": dict(sorted(self.verifier.counts.items())), "markers": self.marker_totals(),
                "misbehaviour": {"distrusted": sorted(mb.distrusted), "judged": mb.judged,
                                 "disagreements": mb.disagreements, "unused": self.world.distrusted_messages,
                                 "own": {"steps": self.witnessed_steps, "judged": mb.own_judged,
                                         "contradictions": mb.own_contradictions}}}
