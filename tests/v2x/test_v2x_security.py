"""Signing, trust list and every rejection reason of the verifier."""

from __future__ import annotations

import hashlib

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2x.errors import V2XError
from v2x.messages import (
    ActionId,
    CauseCode,
    FrictionReport,
    MessageKind,
    Position,
    PrecipitationType,
    RoadConditionWarning,
    SignedMessage,
    SurfaceState,
    WeatherBroadcast,
    decode,
    encode,
)
from v2x.security import (
    ACCEPTED,
    RejectReason,
    Signer,
    TrustEntry,
    TrustList,
    Verifier,
    VerifierConfig,
    distance_from_point,
    key_id_of,
    signing_key_from_seed,
)

TRUST = TrustList.from_seeds({"rsu1": "seed/rsu1", "veh": "seed/veh", "wx": "seed/wx"},
                             station_ids={"rsu1": [101]}, kinds={"wx": [MessageKind.WEATHER]})


def report(t: float = 1.0, mu: float = 0.5, x: float = 100.0, y: float = 0.0) -> FrictionReport:
    return FrictionReport(7, t, Position(x, y), "e0_0", mu, 0.1)


def denm(t: float = 1.0, station: int = 101, validity: float = 10.0, mu: float = 0.3) -> RoadConditionWarning:
    return RoadConditionWarning(station, ActionId(station, 0), t, t, Position(300.0, 0.0), 500.0, validity, 500,
                                CauseCode.ADVERSE_WEATHER_ADHESION, 5, mu, 0.8)


def wx(t: float = 1.0) -> WeatherBroadcast:
    return WeatherBroadcast(9000, t, PrecipitationType.RAIN, 3.0, 2000.0, SurfaceState.WET, 0.3, 30.0)


def sign(name: str, payload, t: float = 1.0, seed: str | None = None) -> bytes:
    kind = {FrictionReport: MessageKind.FRICTION, RoadConditionWarning: MessageKind.DENM,
            WeatherBroadcast: MessageKind.WEATHER}[type(payload)]
    return Signer.from_seed(name, seed or f"seed/{name}").sign(kind, encode(payload), t)


def outcome(data: bytes, now_s: float = 1.0, verifier: Verifier | None = None) -> str:
    v = verifier or Verifier(TRUST, distance_to_road=lambda x, y: abs(y))
    before = v.counts
    v.verify(data, now_s)
    (changed,) = [k for k, n in v.counts.items() if n != before[k]]
    return changed


def test_keys_are_deterministic_and_key_id_is_hashedid8():
    a, b = signing_key_from_seed("s"), signing_key_from_seed("s")
    assert bytes(a) == bytes(b) == hashlib.sha256(b"s").digest()
    assert key_id_of(a.verify_key) == hashlib.sha256(bytes(a.verify_key)).digest()[-8:]
    assert Signer.from_seed("x", "s").key_id == key_id_of(a.verify_key)


def test_an_empty_trust_list_trusts_no_one():
    empty = TrustList()
    assert dict(empty.entries) == {} and empty.get(key_id_of(signing_key_from_seed("s").verify_key)) is None
    message = Signer.from_seed("veh", "seed/veh").sign(MessageKind.FRICTION, encode(report()), 1.0)
    verifier = Verifier(empty)
    assert verifier.verify(message, 1.0) is None and verifier.counts[RejectReason.UNTRUSTED_KEY.value] == 1


def test_signer_numbers_messages():
    signer = Signer.from_seed("veh", "seed/veh")
    seqs = [decode(signer.sign(MessageKind.FRICTION, encode(report()), 1.0), SignedMessage).seq for _ in range(3)]
    assert seqs == [0, 1, 2]


@pytest.mark.parametrize("payload", [report(), denm(), wx()])
def test_valid_messages_are_accepted(payload):
    name = {FrictionReport: "veh", RoadConditionWarning: "rsu1", WeatherBroadcast: "wx"}[type(payload)]
    v = Verifier(TRUST, distance_to_road=lambda x, y: abs(y))
    msg = v.verify(sign(name, payload), 1.0)
    assert msg is not None and msg.sender == name and msg.payload == payload
    assert v.counts[ACCEPTED] == 1 and sum(v.counts.values()) == 1


def _tamper(data: bytes, **fields) -> bytes:
    env = decode(data, SignedMessage)
    return encode(msgspec.structs.replace(env, **fields))


def test_each_rejection_reason():
    good = sign("veh", report())
    env = decode(good, SignedMessage)
    cases = {
        RejectReason.UNDECODABLE: b"\x00garbage",
        RejectReason.UNSIGNED: _tamper(good, signature=b""),
        RejectReason.UNTRUSTED_KEY: sign("veh", report(), seed="not-in-the-list"),
        RejectReason.BAD_SIGNATURE: _tamper(good, payload=encode(report(mu=0.9))),
        RejectReason.NOT_AUTHORIZED: sign("rsu1", denm(station=202)),
        RejectReason.STALE: sign("veh", report(t=1.0), t=1.0),
        RejectReason.FUTURE: sign("veh", report(t=5.0), t=5.0),
        RejectReason.IMPLAUSIBLE_MU: sign("veh", report(mu=1.5)),
        RejectReason.IMPLAUSIBLE_POSITION: sign("veh", report(y=80.0)),
    }
    now = {RejectReason.STALE: 3.5}  # FrictionReport validity is 2 s
    for reason, data in cases.items():
        assert outcome(data, now.get(reason, 1.0)) == reason.value, reason
    # a bad signature also catches a changed header
    assert outcome(_tamper(good, send_time_s=env.send_time_s + 0.5)) == "bad_signature"
    assert outcome(_tamper(good, seq=env.seq + 1)) == "bad_signature"
    assert outcome(_tamper(good, signature=bytes(64))) == "bad_signature"


def test_authentic_envelope_with_garbage_payload_is_undecodable():
    data = Signer.from_seed("veh", "seed/veh").sign(MessageKind.FRICTION, b"\x93\x01\x02\x03", 1.0)
    assert outcome(data) == "undecodable"
    wrong_kind = Signer.from_seed("veh", "seed/veh").sign(MessageKind.DENM, encode(report()), 1.0)
    assert outcome(wrong_kind) == "undecodable"


def test_kind_binding():
    assert outcome(sign("wx", report(), seed="seed/wx")) == "not_authorized"


def test_replay_is_rejected_per_sender():
    v = Verifier(TRUST)
    a, b = sign("veh", report()), sign("rsu1", denm())  # both seq 0, different senders
    assert v.verify(a, 1.0) is not None and v.verify(b, 1.0) is not None
    assert v.verify(a, 1.0) is None and v.verify(b, 1.0) is None
    assert v.counts["replayed"] == 2 and v.counts[ACCEPTED] == 2


def test_replay_window_accepts_reordering_and_rejects_copies():
    signer = Signer.from_seed("veh", "seed/veh")
    msgs = [signer.sign(MessageKind.FRICTION, encode(report()), 1.0) for _ in range(12)]
    v = Verifier(TRUST, VerifierConfig(replay_window=64))
    order = (msgs[3], msgs[1], msgs[2], msgs[11], msgs[10], msgs[5], msgs[3], msgs[11])
    assert [v.verify(m, 1.0) is not None for m in order] == [True] * 6 + [False, False]  # late is fine, copies not
    assert v.counts["replayed"] == 2


def test_one_message_with_an_absurd_sequence_number_cannot_poison_the_window():
    """A signed message numbered 2^32 - 1 arrives first; the sender's next 100 honest messages all get through."""
    from nacl.signing import SigningKey

    from v2x.messages import SignedMessage, signing_bytes

    key = SigningKey(hashlib.sha256(b"seed/veh").digest())
    payload = encode(report())
    key_id = Signer.from_seed("veh", "seed/veh").key_id
    sig = key.sign(signing_bytes(MessageKind.FRICTION, payload, key_id, 1.0, 2**32 - 1)).signature
    poison = encode(SignedMessage(MessageKind.FRICTION, payload, key_id, sig, 1.0, 2**32 - 1))
    v = Verifier(TRUST)
    assert v.verify(poison, 1.0) is not None
    honest = Signer.from_seed("veh", "seed/veh")
    assert all(v.verify(honest.sign(MessageKind.FRICTION, encode(report()), 1.0), 1.0) for _ in range(100))
    assert v.counts["replayed"] == 0


def test_stale_by_message_validity():
    # detected at 1 s, valid 10 s, repeated at 10 s
    assert outcome(sign("rsu1", denm(t=1.0, validity=10.0), t=10.0), now_s=10.9) == "accepted"
    assert outcome(sign("rsu1", denm(t=1.0, validity=10.0), t=10.0), now_s=11.1) == "stale"
    assert outcome(sign("wx", wx(t=1.0), t=30.0), now_s=30.9) == "accepted"  # valid 30 s
    assert outcome(sign("wx", wx(t=1.0), t=30.0), now_s=31.1) == "stale"
    assert outcome(sign("veh", report(t=1.0), t=1.0), now_s=2.9) == "accepted"
    v = Verifier(TRUST, VerifierConfig(max_transit_s=20.0, friction_report_validity_s=100.0))
    assert outcome(sign("veh", report(t=1.0), t=1.0), now_s=20.9, verifier=v) == "accepted"
    assert outcome(sign("veh", report(t=1.0), t=1.0), now_s=21.1) == "stale"  # send time too old


def test_position_check_with_a_max_range():
    v = Verifier(TRUST, VerifierConfig(max_distance_to_road_m=1000.0), distance_from_point(0.0, 0.0))
    signer = Signer.from_seed("veh", "seed/veh")
    near, far = (signer.sign(MessageKind.FRICTION, encode(report(x=x)), 1.0) for x in (900.0, 1100.0))
    assert outcome(near, verifier=v) == "accepted"
    assert outcome(far, verifier=v) == "implausible_position"


def test_position_check_survives_a_broken_callable():
    v = Verifier(TRUST, distance_to_road=lambda x, y: float("nan"))
    assert outcome(sign("veh", report()), verifier=v) == "implausible_position"


def test_trust_list_rejects_duplicates_and_bad_keys():
    pk = bytes(signing_key_from_seed("a").verify_key)
    with pytest.raises(V2XError, match="duplicate"):
        TrustList.from_entries([TrustEntry("a", pk), TrustEntry("b", pk)])
    with pytest.raises(V2XError, match="32 bytes"):
        TrustList.from_entries([TrustEntry("a", b"short")])
    with pytest.raises(ValueError, match="mu_max"):
        VerifierConfig(mu_min=0.5, mu_max=0.4)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=200), max_size=5))
def test_property_random_bytes_are_counted_never_raise(blobs):
    v = Verifier(TRUST, distance_to_road=lambda x, y: abs(y))
    for blob in blobs:
        assert v.verify(blob, 1.0) is None
    assert sum(v.counts.values()) == len(blobs)


VALID = [sign("veh", report()), sign("rsu1", denm()), sign("wx", wx())]


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1, max_size=6))
def test_property_mutated_envelopes_are_counted_never_raise(data, edits):
    raw = bytearray(data)
    for pos, value in edits:
        raw[pos % len(raw)] = value
    v = Verifier(TRUST, distance_to_road=lambda x, y: abs(y))
    result = v.verify(bytes(raw), 1.0)
    assert sum(v.counts.values()) == 1
    if result is not None:  # only a byte change that decodes to the authentic envelope can pass
        assert decode(bytes(raw), SignedMessage) == decode(data, SignedMessage)
