"""Encoding, decoding and range checks of the V2X messages."""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2x.errors import MessageDecodeError, V2XError
from v2x.messages import (
    SUBCAUSES,
    ActionId,
    CauseCode,
    FrictionMethod,
    FrictionReport,
    MessageKind,
    Position,
    PrecipitationType,
    RoadConditionWarning,
    SignedMessage,
    SurfaceState,
    WeatherBroadcast,
    confidence_from_sigma,
    decode,
    decode_payload,
    encode,
    sigma_from_confidence,
)


def friction(**kw) -> FrictionReport:
    base = dict(station_id=7, generation_time_s=1.25, position=Position(100.0, -3.5), lane_id="e1_0",
                mu=0.45, mu_sigma=0.1, method=FrictionMethod.DEVICE_FRICTION, s_m=120.0)
    return FrictionReport(**{**base, **kw})


def warning(**kw) -> RoadConditionWarning:
    base = dict(station_id=1, action_id=ActionId(1, 3), detection_time_s=1.0, reference_time_s=1.5,
                event_position=Position(300.0, 0.0), relevance_distance_m=500.0, validity_duration_s=10.0,
                transmission_interval_ms=500, cause=CauseCode.ADVERSE_WEATHER_ADHESION, subcause=5,
                mu_estimate=0.3, mu_confidence=0.8, event_length_m=100.0, lane_id="e1_0")
    return RoadConditionWarning(**{**base, **kw})


def weather(**kw) -> WeatherBroadcast:
    base = dict(station_id=9000, generation_time_s=2.0, precipitation=PrecipitationType.RAIN,
                precipitation_rate_mmph=4.0, visibility_m=2000.0, surface=SurfaceState.WET, water_film_mm=0.5,
                validity_s=60.0)
    return WeatherBroadcast(**{**base, **kw})


def raw_with(message, **fields) -> bytes:
    """Encode ``message`` with some fields replaced, bypassing construction-time checks."""
    items = msgspec.to_builtins(message, builtin_types=(bytes,))
    for name, value in fields.items():
        items[type(message).__struct_fields__.index(name)] = msgspec.to_builtins(value, builtin_types=(bytes,))
    return msgspec.msgpack.encode(items)


@pytest.mark.parametrize("message", [friction(), friction(s_m=None), warning(), warning(lane_id=None), weather()])
def test_roundtrip_is_exact(message):
    data = encode(message)
    assert decode(data, type(message)) == message
    assert encode(decode(data, type(message))) == data  # same Struct -> same bytes


def test_encoding_is_compact():
    # array_like MessagePack: no field names on the wire
    assert len(encode(friction())) == 63
    assert len(encode(warning())) == 97
    assert len(encode(weather())) == 51
    assert b"mu" not in encode(friction())


def test_decode_payload_by_kind():
    assert decode_payload(MessageKind.WEATHER, encode(weather())) == weather()
    with pytest.raises(MessageDecodeError):
        decode_payload(MessageKind.DENM, encode(weather()))


@pytest.mark.parametrize(
    ("message", "field"),
    [
        (friction(mu=2.5), "mu"),
        (friction(mu=-0.1), "mu"),
        (friction(mu=math.nan), "mu"),
        (friction(mu_sigma=1.5), "mu_sigma"),
        (friction(position=Position(1e8, 0.0)), "position.x_m"),
        (friction(generation_time_s=-1.0), "generation_time_s"),
        (friction(station_id=2**32), "station_id"),
        (friction(lane_id="x" * 200), "lane_id"),
        (friction(s_m=-5.0), "s_m"),
        (warning(transmission_interval_ms=0), "transmission_interval_ms"),
        (warning(validity_duration_s=90_000.0), "validity_duration_s"),
        (warning(mu_confidence=1.01), "mu_confidence"),
        (warning(event_position=Position(0.0, math.inf)), "event_position.y_m"),
        (warning(action_id=ActionId(1, 70_000)), "action_id.sequence"),
        (raw_with(warning(), subcause=11), "subcause"),
        (raw_with(warning(), cause=19, subcause=4), "subcause"),
        (raw_with(warning(), reference_time_s=0.5), "reference_time_s"),
        (raw_with(warning(), action_id=ActionId(2, 3)), "action_id"),
        (weather(visibility_m=-1.0), "visibility_m"),
        (raw_with(weather(), precipitation=0), "precipitation_rate_mmph"),
    ],
)
def test_out_of_range_fields_are_named(message, field):
    data = message if isinstance(message, bytes) else encode(message)
    struct_type = RoadConditionWarning if isinstance(message, bytes) and field != "precipitation_rate_mmph" else None
    struct_type = struct_type or (WeatherBroadcast if isinstance(message, bytes) else type(message))
    with pytest.raises(MessageDecodeError) as info:
        decode(data, struct_type)
    assert info.value.reason == "out_of_range"
    assert field in str(info.value)
    assert isinstance(info.value, V2XError) and isinstance(info.value, ValueError)


def test_cross_field_rules_hold_at_construction_too():
    with pytest.raises(ValueError, match="subcause"):
        warning(subcause=11)
    with pytest.raises(ValueError, match="precipitation"):
        weather(precipitation=PrecipitationType.NONE)


def test_unknown_enum_values_are_rejected():
    with pytest.raises(MessageDecodeError, match="cause"):
        decode(raw_with(warning(), cause=7), RoadConditionWarning)  # cause 7 is not one of ours


def test_every_listed_subcause_decodes():
    for cause, names in SUBCAUSES.items():
        for sub in range(len(names)):
            assert decode(encode(warning(cause=cause, subcause=sub)), RoadConditionWarning).subcause == sub
    assert SUBCAUSES[CauseCode.ADVERSE_WEATHER_ADHESION][10] == "roadsSalted"
    assert SUBCAUSES[CauseCode.ADVERSE_WEATHER_VISIBILITY][1] == "fog"
    assert (int(CauseCode.ADVERSE_WEATHER_ADHESION), int(CauseCode.HAZARDOUS_LOCATION_SURFACE_CONDITION),
            int(CauseCode.ADVERSE_WEATHER_VISIBILITY), int(CauseCode.ADVERSE_WEATHER_PRECIPITATION)) == (6, 9, 18, 19)


@pytest.mark.parametrize(
    "data", [b"", b"\xc1", b"abc", b"\x93\x01\x02", encode(weather()) + b"\x00", b"\xdd" + b"\xff" * 4]
)
def test_malformed_bytes_raise_decode_error(data):
    with pytest.raises(MessageDecodeError) as info:
        decode(data, FrictionReport)
    assert info.value.reason == "malformed"


def test_envelope_signature_length_is_checked():
    unsigned = SignedMessage(MessageKind.FRICTION, b"x", b"12345678", b"", 1.0, 0)
    assert decode(encode(unsigned), SignedMessage) == unsigned
    with pytest.raises(MessageDecodeError, match="signature"):
        decode(raw_with(unsigned, signature=b"\x00" * 63), SignedMessage)


def test_confidence_sigma_are_inverse():
    for c in (0.05, 0.5, 0.8, 0.99):
        assert confidence_from_sigma(sigma_from_confidence(c)) == pytest.approx(c, abs=1e-12)
    assert sigma_from_confidence(0.0) == math.inf and sigma_from_confidence(1.0) == 0.0
    assert confidence_from_sigma(0.1) == pytest.approx(0.6827, abs=1e-4)  # one sigma = 0.1


finite = st.floats(allow_nan=False, allow_infinity=False)
valid_friction = st.builds(
    FrictionReport,
    station_id=st.integers(0, 2**32 - 1),
    generation_time_s=st.floats(0.0, 1e9),
    position=st.builds(Position, st.floats(-1e7, 1e7), st.floats(-1e7, 1e7)),
    lane_id=st.text(max_size=128),
    mu=st.floats(0.0, 2.0),
    mu_sigma=st.floats(0.0, 1.0),
    method=st.sampled_from(FrictionMethod),
    s_m=st.none() | st.floats(0.0, 1e7),
)


@settings(max_examples=200, deadline=None)
@given(valid_friction)
def test_property_valid_reports_roundtrip(report):
    assert decode(encode(report), FrictionReport) == report


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.sampled_from([FrictionReport, RoadConditionWarning, WeatherBroadcast,
                                                 SignedMessage]))
def test_property_random_bytes_never_crash(data, struct_type):
    try:
        decode(data, struct_type)
    except MessageDecodeError as exc:
        assert exc.reason in ("malformed", "out_of_range")


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_property_mutated_valid_message_never_crashes(data):
    raw = bytearray(encode(warning()))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    try:
        msg = decode(bytes(raw), RoadConditionWarning)
    except MessageDecodeError:
        return
    # anything that decodes still satisfies every rule
    assert 0.0 <= msg.mu_estimate <= 2.0 and msg.subcause < len(SUBCAUSES[msg.cause])
    assert msg.reference_time_s >= msg.detection_time_s
