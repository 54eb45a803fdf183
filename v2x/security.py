"""Ed25519 signing of V2X envelopes, a scenario-level trust list and a receiver-side verifier.

The signature covers the header (kind, key id, send time, sequence number) and the payload
bytes, see :func:`v2x.messages.signing_bytes`. A key's id is its HashedId8 (last 8 bytes of
SHA-256 of the public key, as in ETSI TS 103 097 / IEEE 1609.2). Runs sign with secret keys
(`cosim.v2x_keys`); keys derived from a seed string, ``SigningKey(sha256(seed))``, are for
tests and demos only: anyone who knows the string can sign with them.

The :class:`Verifier` never raises on bad bytes: every message is either accepted or counted
under exactly one :class:`RejectReason`.
"""

from __future__ import annotations

import enum
import hashlib
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import msgspec
from nacl.bindings import crypto_sign, crypto_sign_open, crypto_sign_seed_keypair
from nacl.exceptions import BadSignatureError
from nacl.signing import SigningKey, VerifyKey
from pydantic import Field, model_validator

from v2x.errors import MessageDecodeError, V2XError
from v2x.messages import (
    FrictionReport,
    MessageKind,
    Payload,
    RoadConditionWarning,
    SignedMessage,
    WeatherBroadcast,
    decode,
    decode_payload,
    encode,
    signing_bytes,
)
from v2x.params import Params


def signing_key_from_seed(seed: str) -> SigningKey:
    """Deterministic Ed25519 key: ``SigningKey(sha256(seed))``. For tests and demos only (anyone can derive it)."""
    return SigningKey(hashlib.sha256(seed.encode("utf-8")).digest())


def key_id_of(public_key: bytes | VerifyKey) -> bytes:
    """HashedId8 of a public key: the last 8 bytes of its SHA-256."""
    return hashlib.sha256(bytes(public_key)).digest()[-8:]


class Signer:
    """Signs envelopes for one sender and numbers them (sequence per sender, starting at 0).

    Parameters
    ----------
    name
        Sender name as it appears in the trust list (e.g. ``"rsu_north"``).
    signing_key
        Ed25519 private key (runs: secret ones, `cosim.v2x_keys`; tests: :func:`signing_key_from_seed`).
    """

    def __init__(self, name: str, signing_key: SigningKey) -> None:
        self.name = name
        self._key = signing_key
        self.key_id = key_id_of(signing_key.verify_key)
        self._next_seq = 0
        # the 64-byte secret key SigningKey.sign passes to libsodium's crypto_sign: called directly, the same signature
        self._secret = crypto_sign_seed_keypair(bytes(signing_key))[1]

    @classmethod
    def from_seed(cls, name: str, seed: str) -> Signer:
        """Signer whose key is derived from ``seed`` (see :func:`signing_key_from_seed`)."""
        return cls(name, signing_key_from_seed(seed))

    @property
    def public_key(self) -> bytes:
        """The 32-byte Ed25519 public key."""
        return bytes(self._key.verify_key)

    def skip(self) -> None:
        """Spend the next sequence number without signing: a message the simulated channel loses is sent (its
        number is used) but its bytes reach no one, so they need not be made."""
        self._next_seq = (self._next_seq + 1) % 2**32

    def sign(self, kind: MessageKind, payload: bytes, send_time_s: float) -> bytes:
        """Wrap ``payload`` in a signed :class:`~v2x.messages.SignedMessage` and return its bytes."""
        seq = self._next_seq
        self._next_seq = (seq + 1) % 2**32
        signature = crypto_sign(signing_bytes(kind, payload, self.key_id, send_time_s, seq), self._secret)[:64]
        return encode(SignedMessage(kind, payload, self.key_id, signature, float(send_time_s), seq))


@dataclass(frozen=True)
class TrustEntry:
    """One trusted sender: its name, public key and (optionally) the station ids it may speak for."""

    name: str
    public_key: bytes
    station_ids: frozenset[int] | None = None
    kinds: frozenset[MessageKind] | None = None

    @property
    def key_id(self) -> bytes:
        """HashedId8 of :attr:`public_key`."""
        return key_id_of(self.public_key)


@dataclass(frozen=True)
class TrustList:
    """Key id -> trusted sender, built from the scenario.

    Use :meth:`from_entries` or :meth:`from_seeds`; duplicate names or key ids are a :class:`V2XError`.
    """

    entries: Mapping[bytes, TrustEntry] = field(default_factory=dict)

    @classmethod
    def from_entries(cls, entries: Iterable[TrustEntry]) -> TrustList:
        """Build from explicit entries."""
        by_id: dict[bytes, TrustEntry] = {}
        names: set[str] = set()
        for entry in entries:
            if len(entry.public_key) != 32:
                n = len(entry.public_key)
                raise V2XError(f"trust list entry {entry.name!r}: public_key must be 32 bytes, got {n}")
            if entry.name in names or entry.key_id in by_id:
                raise V2XError(f"trust list: duplicate sender name or key for {entry.name!r}")
            names.add(entry.name)
            by_id[entry.key_id] = entry
        return cls(by_id)

    @classmethod
    def from_seeds(
        cls,
        seeds: Mapping[str, str],
        station_ids: Mapping[str, Iterable[int]] | None = None,
        kinds: Mapping[str, Iterable[MessageKind]] | None = None,
    ) -> TrustList:
        """Build from ``{sender name: key seed}``; optional per-sender station-id and kind bindings."""
        station_ids = station_ids or {}
        kinds = kinds or {}
        return cls.from_entries(
            TrustEntry(
                name=name,
                public_key=bytes(signing_key_from_seed(seed).verify_key),
                station_ids=frozenset(station_ids[name]) if name in station_ids else None,
                kinds=frozenset(MessageKind(k) for k in kinds[name]) if name in kinds else None,
            )
            for name, seed in seeds.items()
        )

    def get(self, key_id: bytes) -> TrustEntry | None:
        """The entry for ``key_id`` or ``None`` if the key is not trusted."""
        return self.entries.get(key_id)


class RejectReason(enum.StrEnum):
    """Why a received message was not accepted (exactly one per message)."""

    UNDECODABLE = "undecodable"
    UNSIGNED = "unsigned"
    UNTRUSTED_KEY = "untrusted_key"
    BAD_SIGNATURE = "bad_signature"
    NOT_AUTHORIZED = "not_authorized"
    """Trusted key, but the payload's station id or message kind is not bound to it."""
    REPLAYED = "replayed"
    STALE = "stale"
    FUTURE = "future"
    """Generation or send time later than the receiver's clock plus the allowed skew."""
    IMPLAUSIBLE_MU = "implausible_mu"
    IMPLAUSIBLE_POSITION = "implausible_position"


ACCEPTED = "accepted"


class VerifierConfig(Params):
    """Receiver policy (plausibility, freshness, replay window)."""

    mu_min: float = Field(0.0, ge=0.0, description="lowest plausible friction coefficient")
    mu_max: float = Field(1.2, gt=0.0, description="highest plausible friction coefficient")
    max_distance_to_road_m: float = Field(50.0, gt=0.0, description="farthest plausible position from the road")
    friction_report_validity_s: float = Field(2.0, gt=0.0, description="age after which a FrictionReport is stale")
    max_clock_skew_s: float = Field(0.5, ge=0.0, description="how far in the future a timestamp may lie")
    max_transit_s: float = Field(5.0, gt=0.0, description="age of the envelope's send time after which it is stale")
    # the bus bounds a sender to 64 frames a step (1 280/s), so within max_transit_s + skew (5.5 s) it has sent
    # at most ~7 000: at this bound no number is forgotten while a replay of it could still be fresh
    replay_window: int = Field(65_536, ge=1, description="sequence numbers remembered per sender (max_transit_s)")

    @model_validator(mode="after")
    def _mu_order(self) -> VerifierConfig:
        if self.mu_max <= self.mu_min:
            raise ValueError("mu_max must be greater than mu_min")
        return self


class VerifiedMessage(msgspec.Struct, frozen=True):
    """An accepted message: who sent it (trust-list name), envelope header and decoded payload."""

    sender: str
    kind: MessageKind
    seq: int
    send_time_s: float
    payload: Payload


def distance_from_point(x0_m: float, y0_m: float) -> Callable[[float, float], float]:
    """A ``distance_to_road`` stand-in for a max range around one point (e.g. the scenario centre)."""
    return lambda x_m, y_m: math.hypot(x_m - x0_m, y_m - y0_m)


class _ReplayWindow:
    """The sequence numbers one sender used within the transit window, with their (signed) send times.

    A replay is a sequence number seen before. Nothing is judged against a "highest so far": a
    message whose send time lies beyond the transit window is stale whatever its number (the
    freshness check), so only numbers sent within it are remembered, and one message with an
    absurd number (2^32 - 1, say) cannot make later honest ones look old.
    """

    def __init__(self, size: int, horizon_s: float) -> None:
        self.size, self.horizon_s = size, horizon_s
        self.seen: dict[int, float] = {}  # seq -> send time, in arrival order

    def check_and_add(self, seq: int, send_time_s: float, now_s: float) -> bool:
        """True if ``seq`` is new (and record it); False for a replay."""
        if seq in self.seen:
            return False
        self.seen[seq] = send_time_s
        if len(self.seen) > self.size:  # prune what is past the window, then the oldest beyond the bound
            floor = now_s - self.horizon_s
            self.seen = {s: t for s, t in self.seen.items() if t >= floor}
            while len(self.seen) > self.size:
                self.seen.pop(next(iter(self.seen)))
        return True


class Verifier:
    """Checks received envelopes: decoding, signature, trust, replay, freshness, plausibility.

    Parameters
    ----------
    trust
        Trusted senders.
    config
        Policy thresholds.
    distance_to_road
        ``distance_to_road(x_m, y_m) -> m``; positions farther than ``config.max_distance_to_road_m``
        are implausible. ``None`` skips the position check.

    Notes
    -----
    Check order: decode envelope -> unsigned -> untrusted key -> signature -> decode payload ->
    authorization -> replay -> future -> stale -> mu -> position. The replay window records a
    sequence number once the signature is valid, so a replayed copy of any authentic message is
    counted as ``replayed`` whatever else is wrong with it.
    """

    def __init__(
        self,
        trust: TrustList,
        config: VerifierConfig | None = None,
        distance_to_road: Callable[[float, float], float] | None = None,
    ) -> None:
        self.trust = trust
        self.config = config or VerifierConfig()
        self.distance_to_road = distance_to_road
        self._windows: dict[bytes, _ReplayWindow] = {}
        self._keys = {key_id: bytes(VerifyKey(e.public_key)) for key_id, e in trust.entries.items()}
        self._counts: dict[str, int] = {ACCEPTED: 0, **{r.value: 0 for r in RejectReason}}

    @property
    def counts(self) -> dict[str, int]:
        """Messages seen so far per outcome: ``"accepted"`` and every :class:`RejectReason` value."""
        return dict(self._counts)

    def verify(self, data: bytes, now_s: float) -> VerifiedMessage | None:
        """Check one envelope at receiver time ``now_s``; return it decoded or ``None`` (reason counted)."""
        outcome = self._check(data, now_s)
        if isinstance(outcome, RejectReason):
            self._counts[outcome.value] += 1
            return None
        self._counts[ACCEPTED] += 1
        return outcome

    def _check(self, data: bytes, now_s: float) -> VerifiedMessage | RejectReason:
        try:
            env: SignedMessage = decode(data, SignedMessage)
        except MessageDecodeError:
            return RejectReason.UNDECODABLE
        if not env.signature:
            return RejectReason.UNSIGNED
        entry = self.trust.get(env.key_id)
        if entry is None:
            return RejectReason.UNTRUSTED_KEY
        try:  # libsodium's crypto_sign_open over signature + signed bytes, as VerifyKey.verify calls it
            if len(env.signature) != 64:
                return RejectReason.BAD_SIGNATURE
            crypto_sign_open(env.signature + signing_bytes(env.kind, env.payload, env.key_id, env.send_time_s,
                                                           env.seq), self._keys[env.key_id])
        except (BadSignatureError, ValueError, TypeError):
            return RejectReason.BAD_SIGNATURE
        try:
            payload = decode_payload(env.kind, env.payload)
        except MessageDecodeError:
            return RejectReason.UNDECODABLE
        if (entry.kinds is not None and env.kind not in entry.kinds) or (
            entry.station_ids is not None and payload.station_id not in entry.station_ids
        ):
            return RejectReason.NOT_AUTHORIZED
        window = self._windows.get(env.key_id)
        if window is None:
            horizon = self.config.max_transit_s + self.config.max_clock_skew_s
            window = self._windows[env.key_id] = _ReplayWindow(self.config.replay_window, horizon)
        if not window.check_and_add(env.seq, env.send_time_s, now_s):
            return RejectReason.REPLAYED
        reason = self._check_time(env, payload, now_s) or self._check_plausible(payload)
        if reason is not None:
            return reason
        return VerifiedMessage(entry.name, env.kind, env.seq, env.send_time_s, payload)

    def _check_time(self, env: SignedMessage, payload: Payload, now_s: float) -> RejectReason | None:
        cfg = self.config
        if isinstance(payload, RoadConditionWarning):
            # ETSI: a DENM is valid for validityDuration after detectionTime; referenceTime >= detectionTime.
            generated_s = payload.reference_time_s
            expires_s = payload.detection_time_s + payload.validity_duration_s
        elif isinstance(payload, WeatherBroadcast):
            generated_s, expires_s = payload.generation_time_s, payload.generation_time_s + payload.validity_s
        else:
            generated_s = payload.generation_time_s
            expires_s = generated_s + cfg.friction_report_validity_s
        if max(generated_s, env.send_time_s) > now_s + cfg.max_clock_skew_s:
            return RejectReason.FUTURE
        if now_s > expires_s or now_s - env.send_time_s > cfg.max_transit_s:
            return RejectReason.STALE
        return None

    def _check_plausible(self, payload: Payload) -> RejectReason | None:
        cfg = self.config
        if isinstance(payload, FrictionReport):
            mu, position = payload.mu, payload.position
        elif isinstance(payload, RoadConditionWarning):
            mu, position = payload.mu_estimate, payload.event_position
        else:
            return None
        if not cfg.mu_min <= mu <= cfg.mu_max:
            return RejectReason.IMPLAUSIBLE_MU
        if self.distance_to_road is not None:
            try:
                distance_m = float(self.distance_to_road(position.x_m, position.y_m))
            except (ValueError, TypeError, ArithmeticError):
                return RejectReason.IMPLAUSIBLE_POSITION
            if not distance_m <= cfg.max_distance_to_road_m:  # also catches NaN
                return RejectReason.IMPLAUSIBLE_POSITION
        return None
