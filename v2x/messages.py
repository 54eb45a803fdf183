"""Typed V2X payloads and the signed envelope, MessagePack-encoded with msgspec.

Every Struct is ``array_like`` (fields encoded positionally: a MessagePack array, no field
names on the wire), ``frozen`` and range-checked on decode through ``msgspec.Meta``
constraints plus ``__post_init__`` cross-field rules. Decoding never raises anything but
:class:`~v2x.errors.MessageDecodeError` on bad bytes.

Cause and sub-cause codes follow ETSI TS 102 894-2 (Common Data Dictionary) as used by the
DENM of ETSI EN 302 637-3. Times are simulation seconds (``*_time_s``), positions are in the
scenario's metric x/y frame (``x_m``, ``y_m``).
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from statistics import NormalDist
from types import MappingProxyType
from typing import Annotated, Any

import msgspec
from msgspec import Meta

from v2x.errors import MessageDecodeError

# Decode-time ranges: physically possible values. Plausibility (e.g. mu <= 1.2) is a
# receiver policy and lives in v2x.security, so an implausible-but-well-formed message is
# counted as implausible rather than as garbage.
MU_DECODE_MAX = 2.0
MU_CONFIDENCE_TOLERANCE = 0.1
"""Half-width of the interval that ``mu_confidence`` refers to: P(|mu_true - mu_estimate| <= 0.1)."""
_STANDARD_NORMAL = NormalDist()  # read-only: its methods keep no state

UInt32 = Annotated[int, Meta(ge=0, le=2**32 - 1)]
UInt16 = Annotated[int, Meta(ge=0, le=2**16 - 1)]
TimeS = Annotated[float, Meta(ge=0.0, le=1e9)]
CoordM = Annotated[float, Meta(ge=-1e7, le=1e7)]
RouteM = Annotated[float, Meta(ge=0.0, le=1e7)]
Mu = Annotated[float, Meta(ge=0.0, le=MU_DECODE_MAX)]
Unit = Annotated[float, Meta(ge=0.0, le=1.0)]
LaneId = Annotated[str, Meta(max_length=128)]


class MessageKind(enum.IntEnum):
    """What an envelope carries; also the ``{denm,friction,weather}`` segment of the key expression."""

    DENM = 1
    FRICTION = 2
    WEATHER = 3

    @property
    def topic(self) -> str:
        """Key-expression segment, e.g. ``"denm"``."""
        return _TOPICS[self]


_TOPICS = MappingProxyType({MessageKind.DENM: "denm", MessageKind.FRICTION: "friction", MessageKind.WEATHER: "weather"})


class CauseCode(enum.IntEnum):
    """DENM direct cause codes used here (ETSI TS 102 894-2, CauseCodeType)."""

    ADVERSE_WEATHER_ADHESION = 6
    HAZARDOUS_LOCATION_SURFACE_CONDITION = 9
    ADVERSE_WEATHER_EXTREME = 17
    ADVERSE_WEATHER_VISIBILITY = 18
    ADVERSE_WEATHER_PRECIPITATION = 19


SUBCAUSES: Mapping[CauseCode, tuple[str, ...]] = MappingProxyType({
    # Index = sub-cause code. TS 102 894-2 V1.3.1 / V2.x.
    CauseCode.ADVERSE_WEATHER_ADHESION: (
        "unavailable", "heavyFrostOnRoad", "fuelOnRoad", "mudOnRoad", "snowOnRoad", "iceOnRoad",
        "blackIceOnRoad", "oilOnRoad", "looseChippings", "instantBlackIce", "roadsSalted",
    ),
    CauseCode.HAZARDOUS_LOCATION_SURFACE_CONDITION: (
        "unavailable", "rockfalls", "earthquakeDamage", "sewerCollapse", "subsidence", "snowDrifts",
        "stormDamage", "burstPipe", "volcanoEruption", "fallingIce", "fire",  # fire(10): CDD V2.x
    ),
    CauseCode.ADVERSE_WEATHER_EXTREME: (
        "unavailable", "strongWinds", "damagingHail", "hurricane", "thunderstorm", "tornado", "blizzard",
    ),
    CauseCode.ADVERSE_WEATHER_VISIBILITY: (
        "unavailable", "fog", "smoke", "heavySnowfall", "heavyRain", "heavyHail", "lowSunGlare",
        "sandstorms", "swarmsOfInsects",
    ),
    CauseCode.ADVERSE_WEATHER_PRECIPITATION: ("unavailable", "heavyRain", "heavySnowfall", "softHail"),
})
"""Sub-cause names per cause; the tuple index is the sub-cause code."""


class AdhesionSubCause(enum.IntEnum):
    """Sub-causes of cause 6, adverse weather condition - adhesion."""

    UNAVAILABLE = 0
    HEAVY_FROST = 1
    FUEL_ON_ROAD = 2
    MUD_ON_ROAD = 3
    SNOW_ON_ROAD = 4
    ICE_ON_ROAD = 5
    BLACK_ICE = 6
    OIL_ON_ROAD = 7
    LOOSE_CHIPPINGS = 8
    INSTANT_BLACK_ICE = 9
    ROADS_SALTED = 10


class FrictionMethod(enum.IntEnum):
    """How a vehicle obtained its friction reading (sent as an int for compactness)."""

    DEVICE_FRICTION = 1
    """SUMO's ``device.friction`` (lane mu plus Gaussian noise)."""
    WHEEL_SLIP = 2
    OPTICAL = 3
    MODEL = 4

    @property
    def label(self) -> str:
        """Dotted name, e.g. ``"device.friction"``."""
        return _METHOD_LABELS[self]


_METHOD_LABELS = MappingProxyType({
    FrictionMethod.DEVICE_FRICTION: "device.friction",
    FrictionMethod.WHEEL_SLIP: "wheel.slip",
    FrictionMethod.OPTICAL: "optical",
    FrictionMethod.MODEL: "model",
})


class PrecipitationType(enum.IntEnum):
    """Kind of precipitation reported by the weather service."""

    NONE = 0
    DRIZZLE = 1
    RAIN = 2
    FREEZING_RAIN = 3
    SLEET = 4
    SNOW = 5
    HAIL = 6


class SurfaceState(enum.IntEnum):
    """The project's one vocabulary of road surface states, in order of increasing slipperiness.

    The weather timeline (``cosim.weather``), the broadcasts and the scheduler's weather
    signal all speak it: in scenario files and to the scheduler a state is its lower-case
    name (:attr:`label`), on the wire its number (loosely after road weather information
    systems, whose numbering it keeps).
    """

    DRY = 0
    DAMP = 1
    WET = 2
    FLOODED = 3
    SNOW = 5
    ICE = 7

    @property
    def label(self) -> str:
        """The state's name in scenario files, traces and the scheduler's gain table: ``"wet"``."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> SurfaceState:
        try:
            return cls[label.upper()]
        except KeyError:
            raise ValueError(f"expected a surface state {[s.label for s in cls]}, got {label!r}") from None


class Position(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """A point in the scenario frame, metres."""

    x_m: CoordM
    y_m: CoordM


class ActionId(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """DENM action identifier: originating station and a per-station event sequence number."""

    station_id: UInt32
    sequence: UInt16


class FrictionReport(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """A vehicle's friction reading (CAM-like, periodic).

    ``mu_sigma`` is the one-sigma uncertainty of ``mu``; ``s_m`` the sender's arc length along
    the shared route when it knows it (``None`` otherwise; the receiver then maps ``position``).
    """

    station_id: UInt32
    generation_time_s: TimeS
    position: Position
    lane_id: LaneId
    mu: Mu
    mu_sigma: Unit
    method: FrictionMethod = FrictionMethod.DEVICE_FRICTION
    s_m: RouteM | None = None


class RoadConditionWarning(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """DENM-like road-condition warning from a roadside unit (ETSI EN 302 637-3 semantics).

    The event is valid from ``detection_time_s`` for ``validity_duration_s`` (ETSI
    ValidityDuration, 0..86400 s); it is repeated every ``transmission_interval_ms`` (ETSI
    TransmissionInterval, 1..10000 ms). ``event_length_m`` is the stretch of road downstream of
    ``event_position`` the condition covers (it stands in for the DENM traces / event zone).
    ``mu_confidence`` is P(|mu_true - mu_estimate| <= 0.1), see :func:`sigma_from_confidence`.
    """

    station_id: UInt32
    action_id: ActionId
    detection_time_s: TimeS
    reference_time_s: TimeS
    event_position: Position
    relevance_distance_m: Annotated[float, Meta(ge=0.0, le=100_000.0)]
    validity_duration_s: Annotated[float, Meta(ge=0.0, le=86_400.0)]
    transmission_interval_ms: Annotated[int, Meta(ge=1, le=10_000)]
    cause: CauseCode
    subcause: Annotated[int, Meta(ge=0, le=255)]
    mu_estimate: Mu
    mu_confidence: Unit
    event_length_m: Annotated[float, Meta(ge=0.0, le=100_000.0)] = 0.0
    lane_id: LaneId | None = None

    def __post_init__(self) -> None:
        if self.subcause >= len(SUBCAUSES[self.cause]):
            top = len(SUBCAUSES[self.cause]) - 1
            raise ValueError(f"subcause {self.subcause} must be 0..{top} for cause {int(self.cause)} - at `subcause`")
        if self.reference_time_s < self.detection_time_s:
            raise ValueError("reference_time_s must be >= detection_time_s - at `reference_time_s`")
        if self.action_id.station_id != self.station_id:
            raise ValueError("action_id.station_id must equal station_id - at `action_id`")


class WeatherBroadcast(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """Area weather from a weather service, valid for ``validity_s`` after ``generation_time_s``."""

    station_id: UInt32
    generation_time_s: TimeS
    precipitation: PrecipitationType
    precipitation_rate_mmph: Annotated[float, Meta(ge=0.0, le=500.0)]
    visibility_m: Annotated[float, Meta(ge=0.0, le=100_000.0)]
    surface: SurfaceState
    water_film_mm: Annotated[float, Meta(ge=0.0, le=100.0)]
    validity_s: Annotated[float, Meta(ge=0.0, le=86_400.0)]

    def __post_init__(self) -> None:
        if self.precipitation is PrecipitationType.NONE and self.precipitation_rate_mmph > 0.0:
            raise ValueError("precipitation_rate_mmph must be 0 when precipitation is NONE")


class SignedMessage(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """Envelope: header + payload bytes + Ed25519 signature over both (see :func:`signing_bytes`).

    ``key_id`` is the HashedId8 of the sender's public key (last 8 bytes of its SHA-256, as in
    ETSI TS 103 097); an empty ``signature`` marks an unsigned message (rejected by receivers).
    """

    kind: MessageKind
    payload: Annotated[bytes, Meta(max_length=4096)]
    key_id: Annotated[bytes, Meta(min_length=8, max_length=8)]
    signature: Annotated[bytes, Meta(max_length=64)]
    send_time_s: TimeS
    seq: UInt32

    def __post_init__(self) -> None:
        if len(self.signature) not in (0, 64):
            raise ValueError("signature must be empty (unsigned) or 64 bytes - at `signature`")


Payload = FrictionReport | RoadConditionWarning | WeatherBroadcast
PAYLOAD_TYPES: Mapping[MessageKind, type[Payload]] = MappingProxyType({
    MessageKind.DENM: RoadConditionWarning,
    MessageKind.FRICTION: FrictionReport,
    MessageKind.WEATHER: WeatherBroadcast,
})
KIND_OF: Mapping[type, MessageKind] = MappingProxyType({t: k for k, t in PAYLOAD_TYPES.items()})

_ENCODER = msgspec.msgpack.Encoder()
_DECODERS: Mapping[type, msgspec.msgpack.Decoder[Any]] = MappingProxyType({
    t: msgspec.msgpack.Decoder(t) for t in (*PAYLOAD_TYPES.values(), SignedMessage)
})
_PATH_RE = re.compile(r"`\$((?:\[\d+\])+)`")
_RANGE_RE = re.compile(r"Expected `\w+` (?:of length )?[<>]=?|Invalid enum value|must|Expected `(?:str|bytes)` of")


def encode(message: Payload | SignedMessage) -> bytes:
    """Encode a Struct to MessagePack bytes (deterministic: same Struct, same bytes)."""
    return _ENCODER.encode(message)


def _field_path(struct_type: type, indices: list[int]) -> str:
    """Translate msgspec's positional path ``$[4][0]`` into ``event_position.x_m``."""
    names: list[str] = []
    current: Any = struct_type
    for i in indices:
        fields = getattr(current, "__struct_fields__", None)
        if fields is None or i >= len(fields):
            names.append(f"[{i}]")
            break
        names.append(fields[i])
        current = msgspec.structs.fields(current)[i].type
        current = next((a for a in getattr(current, "__args__", ()) if hasattr(a, "__struct_fields__")), current)
    return ".".join(names)


def decode(data: bytes | bytearray | memoryview, struct_type: type[Any]) -> Any:
    """Decode bytes into ``struct_type`` with every range and cross-field rule checked.

    Parameters
    ----------
    data
        MessagePack bytes.
    struct_type
        One of the payload types or :class:`SignedMessage`.

    Returns
    -------
    An instance of ``struct_type``.

    Raises
    ------
    MessageDecodeError
        ``reason="malformed"`` if the bytes are not MessagePack of the right shape,
        ``reason="out_of_range"`` if a field violates its range; the message names the field.
    """
    decoder = _DECODERS.get(struct_type)
    if decoder is None:
        raise MessageDecodeError(f"no decoder for {struct_type!r}; expected a payload type or SignedMessage")
    try:
        return decoder.decode(data)
    except msgspec.ValidationError as exc:
        text = str(exc)
        match = _PATH_RE.search(text)
        if match:
            idx = [int(i) for i in re.findall(r"\d+", match.group(1))]
            text = _PATH_RE.sub(f"`{_field_path(struct_type, idx)}`", text)
        reason = "out_of_range" if _RANGE_RE.search(text) else "malformed"
        raise MessageDecodeError(f"{struct_type.__name__}: {text}", reason) from None
    except (msgspec.DecodeError, TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise MessageDecodeError(f"{struct_type.__name__}: {exc}", "malformed") from None


def decode_payload(kind: MessageKind, data: bytes | bytearray | memoryview) -> Payload:
    """Decode the payload of an envelope of the given kind (see :func:`decode`)."""
    return decode(data, PAYLOAD_TYPES[MessageKind(kind)])


def signing_bytes(kind: MessageKind, payload: bytes, key_id: bytes, send_time_s: float, seq: int) -> bytes:
    """Bytes covered by the signature: header and payload, MessagePack array ``[kind, key_id, t, seq, payload]``."""
    return _ENCODER.encode((int(kind), key_id, float(send_time_s), int(seq), payload))


def sigma_from_confidence(confidence: float) -> float:
    """Gaussian sigma for which P(|err| <= 0.1) equals ``confidence``; ``inf`` for 0, 0 for 1.

    sigma = 0.1 / Phi^{-1}((1 + c) / 2), Phi the standard normal CDF.
    """
    if confidence <= 0.0:
        return float("inf")
    if confidence >= 1.0:
        return 0.0
    return MU_CONFIDENCE_TOLERANCE / _STANDARD_NORMAL.inv_cdf(0.5 * (1.0 + confidence))


def confidence_from_sigma(sigma: float) -> float:
    """Inverse of :func:`sigma_from_confidence`: c = 2 Phi(0.1 / sigma) - 1."""
    if sigma <= 0.0:
        return 1.0
    if sigma == float("inf"):
        return 0.0
    return 2.0 * _STANDARD_NORMAL.cdf(MU_CONFIDENCE_TOLERANCE / sigma) - 1.0
