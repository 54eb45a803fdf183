"""What the bridge returns each step, and who shares a friction reading."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

BEHIND_M = 60.0  # how far behind the ego the bridge reports traffic, for the video (its view shows ~43 m back)


class VehicleSample(NamedTuple):
    """A vehicle downstream of the ego, from the ego's context subscription.

    Immutable (a named tuple: a tenth of a frozen dataclass's build cost, and there are
    tens of these per step).

    ``s_m`` is its arc length along the ego route (front bumper, like the ego's),
    ``distance_ahead_m`` = ``s_m`` − ego ``s_m``. ``friction_reading`` is its
    ``device.friction`` reading (lane μ + N(0, friction_noise_std), unclamped)
    or None if it has no device or does not share it.
    """

    vehicle_id: str
    s_m: float
    distance_ahead_m: float
    x_m: float
    y_m: float
    speed_mps: float
    lane_id: str
    friction_reading: float | None


class EgoSample(NamedTuple):
    """The ego after one step (immutable).

    ``t_s`` is episode time (0 when the ego starts), ``s_m`` the arc length of
    the ego's reference point (SUMO's front bumper) along the route polyline,
    ``x_m``/``y_m`` its SUMO position (with the lateral offset), ``edge_id`` /
    ``lane_id`` the route lane under it at s, ``friction`` the true μ of that lane.
    ``traffic`` is sorted by distance ahead (what V2X and the trace see); ``behind`` holds the
    vehicles up to ``BEHIND_M`` behind the ego, nearest first, without friction readings: only
    the video draws them.
    """

    t_s: float
    s_m: float
    x_m: float
    y_m: float
    speed_mps: float
    road_heading_rad: float
    road_kappa_per_m: float
    edge_id: str
    lane_id: str
    friction: float
    traffic: tuple[VehicleSample, ...]
    behind: tuple[VehicleSample, ...] = ()


@dataclass
class FrictionSharing:
    """Decides, once per vehicle, whether it reports its ``device.friction`` reading.

    A vehicle shares if its vType has ``has.friction.device=true`` and a draw
    from a generator seeded by (seed, crc32(vehicle id)) falls below ``share``:
    the decision does not depend on the order in which vehicles appear.
    """

    seed: int
    share: float
    _decided: dict[str, bool] = field(default_factory=dict)
    _type_has_device: dict[str, bool] = field(default_factory=dict)

    def shares(self, vtype_api, vehicle_id: str, vtype: str) -> bool:
        """Whether ``vehicle_id`` (of type ``vtype``) shares; ``vtype_api`` is the libsumo/traci ``vehicletype``."""
        decided = self._decided.get(vehicle_id)
        if decided is None:
            has = self._type_has_device.get(vtype)
            if has is None:
                has = vtype_api.getParameter(vtype, "has.friction.device").strip().lower() == "true"
                self._type_has_device[vtype] = has
            draw = np.random.default_rng([self.seed, zlib.crc32(vehicle_id.encode())]).random()
            decided = has and draw < self.share
            self._decided[vehicle_id] = decided
        return decided
