"""The ego's V2X world model as plain data: friction ahead along the route, weather, ages.

Accepted messages (:class:`v2x.security.VerifiedMessage`) are mapped to route arc length with a
caller-supplied ``s_of(x_m, y_m) -> s_m | None`` and stored per distance bin, one observation per
(sender, station) and bin, the newest replacing the older. A query fuses the fresh observations of
each bin by inverse variance and returns the *lowest* bin value within the preview:

    mu_bin = sum(mu_i / sigma_i^2) / sum(1 / sigma_i^2),   sigma_bin = (sum(1 / sigma_i^2))^(-1/2)

(sigma_i floored at ``sigma_floor``; independence is assumed, which is optimistic for one RSU
repeating itself, hence one observation per sender and bin). Taking the minimum over bins is
deliberately conservative: with noisy single reports it is biased low, which only moves authority
toward the MPC.

A surface report describes a place, not a moment. It stays tied to its route bin for its
validity: a DENM's own ``validity_duration_s`` (the sender's; ETSI EN 302 637-3 defaults
validityDuration to 600 s), a vehicle's friction report ``friction_report_max_age_s`` (600 s
by default: minutes, like a DENM). Meanwhile the surface may change, so the report's
uncertainty grows with its age as a random walk of the friction,

    sigma_i(age)^2 = max(sigma_i, sigma_floor)^2 + q^2 age,   q = ``mu_drift_per_sqrt_s``,

which lowers the fused confidence with age and lets newer reports outweigh older ones.
A hazard ahead therefore stays ahead, with a fading confidence, until the ego has passed
its bin (``friction_ahead`` looks from the ego's bin on) or its validity ends; no
reception (a blackout) is needed for that.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import msgspec
from pydantic import Field

from v2x.messages import (
    FrictionReport,
    RoadConditionWarning,
    WeatherBroadcast,
    confidence_from_sigma,
    sigma_from_confidence,
)
from v2x.misbehaviour import MisbehaviourConfig, MisbehaviourDetector
from v2x.params import Params
from v2x.security import VerifiedMessage


class WorldModelConfig(Params):
    """Binning and freshness of the world model."""

    bin_size_m: float = Field(10.0, gt=0.0, description="length of one friction bin along the route")
    friction_report_max_age_s: float = Field(
        600.0, gt=0.0, description="validity of a vehicle's friction report (s): it stays tied to its place this long")
    mu_drift_per_sqrt_s: float = Field(
        0.1 / math.sqrt(60.0), ge=0.0,
        description="q: a report's sigma grows as sqrt(sigma^2 + q^2 age); default +0.1 in quadrature per minute")
    sigma_floor: float = Field(0.01, gt=0.0, description="lowest sigma used in fusion weights")
    max_observers_per_bin: int = Field(32, ge=1, description="observations kept per bin (oldest evicted)")
    max_event_bins: int = Field(500, ge=1, description="bins one warning may cover (caps event_length_m)")
    prune_every: int = Field(256, ge=1, description="ingests between sweeps of expired observations")
    misbehaviour: MisbehaviourConfig = MisbehaviourConfig()


class FrictionEstimate(msgspec.Struct, frozen=True):
    """Lowest fused friction within the preview window.

    Attributes
    ----------
    mu
        Fused friction coefficient of the worst bin.
    sigma
        Its one-sigma uncertainty (``inf`` if every contributor had zero confidence).
    confidence
        P(|mu_true - mu| <= 0.1) under a Gaussian error, from ``sigma``.
    age_s
        Time since the newest observation in that bin.
    s_m
        Start of that bin along the route.
    distance_ahead_m
        ``max(s_m - s_ego_m, 0)``.
    n_observations
        Observations fused in that bin.
    senders
        Trust-list names that contributed, sorted.
    """

    mu: float
    sigma: float
    confidence: float
    age_s: float
    s_m: float
    distance_ahead_m: float
    n_observations: int
    senders: tuple[str, ...]


class WeatherInfo(msgspec.Struct, frozen=True):
    """The latest valid weather broadcast, who sent it and how old it is."""

    broadcast: WeatherBroadcast
    sender: str
    age_s: float


class _Obs(msgspec.Struct, frozen=True):
    mu: float
    sigma: float
    time_s: float
    expires_s: float
    sender: str
    var: float = math.nan  # max(sigma, sigma_floor)**2, set by the world model (fusion reads it every step)


# A bin cannot win when its lowest mu is above the best fused mu found so far by this factor: its fused mu
# is a weighted mean of its mus, >= min(mu) (1 - (2n + 3) 2^-53) in floating point as long as no weight or
# product leaves the normal range (the guards: n, the mus, the variances, the ages). Skipping it is exact.
_ABOVE = 1.0 + 1e-9
_BOUND_MAX_N = 1000
_BOUND_MIN_MU = 1e-3
_BOUND_VAR = (1e-200, 1e200)


class _FreshCell(msgspec.Struct, frozen=True):
    """A bin's observations valid at every time in (lo_s, hi_s], in the cell's order, and their bound.

    ``floor_mu`` (the lowest mu) is None where the bound does not apply; ``max_var`` is the largest
    floored variance of those with a finite sigma and ``t0_s`` the oldest time: the weights stay above
    1 / (max_var + q^2 (now - t0)).
    """

    fresh: list[_Obs]
    lo_s: float
    hi_s: float
    floor_mu: float | None
    max_var: float
    t0_s: float

    @classmethod
    def of(cls, cell: dict[tuple[str, int], _Obs], now_s: float) -> _FreshCell:
        fresh = [o for o in cell.values() if o.expires_s >= now_s]
        stale = [o.expires_s for o in cell.values() if o.expires_s < now_s]  # a NaN expiry is never fresh
        lo = max(stale) if stale else -math.inf
        hi = min(o.expires_s for o in fresh) if fresh else math.inf
        if now_s != now_s:  # NaN: valid at no time
            lo = hi = math.nan
        vars_ = [o.var for o in fresh if o.sigma != math.inf]
        floor_mu, max_var, t0 = None, math.inf, -math.inf
        if (fresh and len(fresh) <= _BOUND_MAX_N and all(_BOUND_MIN_MU <= o.mu < math.inf for o in fresh)
                and all(_BOUND_VAR[0] <= v <= _BOUND_VAR[1] for v in vars_)
                and all(math.isfinite(o.time_s) for o in fresh)):
            floor_mu = min(o.mu for o in fresh)
            max_var = max(vars_, default=0.0)
            t0 = min(o.time_s for o in fresh)
        return cls(fresh, lo, hi, floor_mu, max_var, t0)

    def cannot_beat(self, best_mu: float, now_s: float, q2: float) -> bool:
        """True if this bin's fused mu at ``now_s`` is certainly above ``best_mu`` (>= 0)."""
        return (self.floor_mu is not None and self.floor_mu > best_mu * _ABOVE
                and self.max_var + q2 * max(now_s - self.t0_s, 0.0) <= _BOUND_VAR[1])


class WorldModel:
    """Friction-ahead bins, latest weather and per-sender last-seen times.

    Parameters
    ----------
    s_of
        ``s_of(x_m, y_m) -> s_m | None``: arc length along the ego's route of a point, ``None`` if the
        point is not on (near) the route.
    config
        Binning and freshness.
    """

    def __init__(self, s_of: Callable[[float, float], float | None], config: WorldModelConfig | None = None) -> None:
        self.s_of = s_of
        self.config = config or WorldModelConfig()
        self._bins: dict[int, dict[tuple[str, int], _Obs]] = {}
        self._fresh: dict[int, _FreshCell] = {}  # bin -> its fresh observations over a time span (friction_ahead)
        self._weather: dict[str, WeatherBroadcast] = {}
        self._last_seen: dict[str, float] = {}
        self._last_heard_s: float | None = None
        self._ingested = 0
        self.unmapped = 0
        """Messages whose position did not map onto the route."""
        self.misbehaviour = MisbehaviourDetector(self.config.misbehaviour)
        self.distrusted_messages = 0
        """Accepted messages of a sender found misbehaving, not used."""
        self._witnessed: dict[tuple[str, int], float] = {}  # (sender, station) -> time of its report last judged

    @property
    def last_seen(self) -> dict[str, float]:
        """Sender name -> receiver time of its last accepted message."""
        return dict(self._last_seen)

    @property
    def last_heard_s(self) -> float | None:
        """Receiver time of the newest accepted message from any sender; None if none ever was."""
        return self._last_heard_s

    def ingest(self, message: VerifiedMessage, now_s: float) -> bool:
        """Fold one accepted message in; False if it could not be placed on the route."""
        self._last_seen[message.sender] = now_s
        if self._last_heard_s is None or now_s > self._last_heard_s:
            self._last_heard_s = now_s
        self._ingested += 1
        if self._ingested % self.config.prune_every == 0:
            self.prune(now_s)
        payload = message.payload
        if message.sender in self.misbehaviour.distrusted:
            self.distrusted_messages += 1
            return False
        if isinstance(payload, WeatherBroadcast):
            self._weather[message.sender] = payload
            return True
        if isinstance(payload, FrictionReport):
            s_m = payload.s_m if payload.s_m is not None else self._s_of(payload.position.x_m, payload.position.y_m)
            if s_m is None:
                self.unmapped += 1
                return False
            obs = _Obs(payload.mu, payload.mu_sigma, payload.generation_time_s,
                       payload.generation_time_s + self.config.friction_report_max_age_s, message.sender,
                       self._var(payload.mu_sigma))
            if not self._judge(range(self._bin(s_m), self._bin(s_m) + 1), obs, now_s):
                return False
            self._put(self._bin(s_m), (message.sender, payload.station_id), obs)
            return True
        if isinstance(payload, RoadConditionWarning):
            s0 = self._s_of(payload.event_position.x_m, payload.event_position.y_m)
            if s0 is None:
                self.unmapped += 1
                return False
            sigma = sigma_from_confidence(payload.mu_confidence)
            obs = _Obs(payload.mu_estimate, sigma, payload.reference_time_s,
                       payload.detection_time_s + payload.validity_duration_s, message.sender, self._var(sigma))
            first = self._bin(s0)
            last = self._bin(s0 + payload.event_length_m)
            if payload.event_length_m > 0.0 and (s0 + payload.event_length_m) % self.config.bin_size_m == 0.0:
                last -= 1  # an event ending exactly on a bin edge does not cover the next bin
            covered = range(first, min(max(last, first), first + self.config.max_event_bins - 1) + 1)
            if not self._judge(self._inner(covered, s0, s0 + payload.event_length_m), obs, now_s):
                return False
            for b in covered:
                self._put(b, (message.sender, payload.station_id), obs)
            return True
        return False

    def _judge(self, bins: range, obs: _Obs, now_s: float) -> bool:
        """Check the report against the other senders in the bins it covers; False once its sender is distrusted."""
        if self.config.misbehaviour.enabled:
            peers = [[(o.sender, o.mu, o.sigma, o.time_s) for o in self._bins[b].values() if o.expires_s >= now_s]
                     for b in bins if b in self._bins]
            self.misbehaviour.judge(obs.sender, obs.mu, obs.sigma, obs.time_s, peers, self.config.sigma_floor)
        if obs.sender not in self.misbehaviour.distrusted:
            return True
        self._forget(obs.sender)
        self.distrusted_messages += 1
        return False

    def _inner(self, covered: range, s0_m: float, s1_m: float) -> range:
        """The bins of ``covered`` wholly inside [s0_m, s1_m]: a partial edge bin holds reports of the
        surface beside the event, which are not peers of it (all of ``covered`` if none is whole)."""
        size = self.config.bin_size_m
        first = covered.start + (s0_m % size != 0.0)
        stop = covered.stop - (covered.stop - 1 == self._bin(s1_m) and s1_m % size != 0.0)
        return range(first, stop) if stop > first else covered

    def _forget(self, sender: str) -> None:
        for cell in self._bins.values():  # what it said before it was caught goes too
            for key in [k for k, o in cell.items() if o.sender == sender]:
                del cell[key]
        self._fresh.clear()  # the bins' cached fusions held its observations
        self._weather.pop(sender, None)

    def witness(self, s_ego_m: float, now_s: float, mu_low: float, mu_high: float) -> None:
        """The ego's own evidence mu in [mu_low, mu_high] where it is: judge each report of its bin once."""
        mb = self.misbehaviour
        cell = self._bins.get(self._bin(s_ego_m))
        if not cell or not (mb.config.enabled and mb.config.own.enabled):
            return
        window = mb.config.peer_window_s
        for key, o in list(cell.items()):
            if o.expires_s < now_s or now_s - o.time_s > window or self._witnessed.get(key) == o.time_s:
                continue
            self._witnessed[key] = o.time_s
            mb.judge_own(o.sender, o.mu, o.sigma, mu_low, mu_high, self.config.sigma_floor)
            if o.sender in mb.distrusted:
                self._forget(o.sender)

    def _s_of(self, x_m: float, y_m: float) -> float | None:
        s_m = self.s_of(x_m, y_m)
        return None if s_m is None or not math.isfinite(s_m) else float(s_m)

    def _var(self, sigma: float) -> float:
        return max(sigma, self.config.sigma_floor) ** 2

    def _bin(self, s_m: float) -> int:
        return math.floor(s_m / self.config.bin_size_m)

    def _put(self, b: int, key: tuple[str, int], obs: _Obs) -> None:
        cell = self._bins.setdefault(b, {})
        old = cell.get(key)
        if old is not None and old.time_s > obs.time_s:
            return  # an older message arriving late does not overwrite a newer one
        self._fresh.pop(b, None)
        cell[key] = obs
        if len(cell) > self.config.max_observers_per_bin:
            oldest = min(cell, key=lambda k: (cell[k].time_s, k))
            del cell[oldest]

    def prune(self, now_s: float) -> None:
        """Drop expired observations and empty bins, and weather past its validity."""
        self._fresh.clear()
        for b in list(self._bins):
            cell = self._bins[b]
            for key in [k for k, o in cell.items() if o.expires_s < now_s]:
                del cell[key]
            if not cell:
                del self._bins[b]
        for sender in [s for s, w in self._weather.items() if w.generation_time_s + w.validity_s < now_s]:
            del self._weather[sender]

    def _fuse(
        self, cell: dict[tuple[str, int], _Obs], now_s: float
    ) -> tuple[float, float, float, int, tuple[str, ...]]:
        """(mu, sigma, age_s, n, senders) of the observations in ``cell`` still valid at ``now_s``."""
        fresh = [o for o in cell.values() if o.expires_s >= now_s]
        if not fresh:
            return math.nan, math.inf, math.inf, 0, ()
        floor, q2 = self.config.sigma_floor, self.config.mu_drift_per_sqrt_s**2
        weights = [0.0 if o.sigma == math.inf else 1.0 / (max(o.sigma, floor) ** 2 + q2 * max(now_s - o.time_s, 0.0))
                   for o in fresh]
        total = sum(weights)
        if total > 0.0:
            mu = sum(w * o.mu for w, o in zip(weights, fresh, strict=True)) / total
            sigma = 1.0 / math.sqrt(total)
        else:
            mu, sigma = sum(o.mu for o in fresh) / len(fresh), math.inf
        age = now_s - max(o.time_s for o in fresh)
        return mu, sigma, age, len(fresh), tuple(sorted({o.sender for o in fresh}))

    def friction_ahead(self, s_ego_m: float, preview_m: float, now_s: float) -> FrictionEstimate | None:
        """Lowest fused friction over bins meeting ``[s_ego_m, s_ego_m + preview_m]``; ``None`` without fresh data.

        Called every step over ~15 bins: each bin's fused mu is computed as in :meth:`_fuse` (the same
        operations in the same order, so the same floats), the rest only for the bin that wins.
        """
        best = None
        best_mu = 0.0
        bins, q2, inf = self._bins, self.config.mu_drift_per_sqrt_s**2, math.inf
        fresh_cache = self._fresh
        lo, hi = self._bin(s_ego_m), self._bin(s_ego_m + max(preview_m, 0.0))
        # the bins in order; past as many bins as are held, only the held ones (the others are skipped anyway),
        # so a preview of any length costs what the world model holds, not what it spans
        span = range(lo, hi + 1) if hi - lo < len(bins) else sorted(b for b in bins if lo <= b <= hi)
        for b in span:
            cell = bins.get(b)
            if not cell:
                continue
            fc = fresh_cache.get(b)
            if fc is None or not fc.lo_s < now_s <= fc.hi_s:
                fc = fresh_cache[b] = _FreshCell.of(cell, now_s)
            fresh = fc.fresh
            if not fresh:
                continue
            if best is not None and best_mu >= 0.0 and fc.cannot_beat(best_mu, now_s, q2):
                continue  # its fused mu (a weighted mean of these mus) is higher: it would be skipped below
            weights, terms = [], []  # the sums below run over the same lists as _fuse's
            for o in fresh:
                if o.sigma == inf:
                    w = 0.0
                else:  # o.var is _fuse's max(sigma, floor)**2; max(dt, 0.0) is `0.0 if 0.0 > dt else dt`
                    dt = now_s - o.time_s
                    w = 1.0 / (o.var + q2 * (0.0 if 0.0 > dt else dt))
                weights.append(w)
                terms.append(w * o.mu)
            total = sum(weights)
            if total > 0.0:
                mu = sum(terms) / total
            else:
                mu = sum([o.mu for o in fresh]) / len(fresh)
            if best is not None and mu >= best_mu:
                continue
            best, best_mu = (b, fresh, total), mu
        if best is None:
            return None
        b, fresh, total = best
        sigma = 1.0 / math.sqrt(total) if total > 0.0 else inf
        age = now_s - max(o.time_s for o in fresh)
        s_m = b * self.config.bin_size_m
        return FrictionEstimate(best_mu, sigma, confidence_from_sigma(sigma), max(age, 0.0), s_m,
                                max(s_m - s_ego_m, 0.0), len(fresh), tuple(sorted({o.sender for o in fresh})))

    def weather(self, now_s: float) -> WeatherInfo | None:
        """Newest weather broadcast still valid at ``now_s`` (ties broken by sender name)."""
        valid = [(w.generation_time_s, s, w) for s, w in self._weather.items()
                 if w.generation_time_s + w.validity_s >= now_s]
        if not valid:
            return None
        t, sender, w = max(valid, key=lambda v: (v[0], v[1]))
        return WeatherInfo(w, sender, max(now_s - t, 0.0))

    def bins(self, now_s: float) -> list[tuple[float, float, float, float]]:
        """Every bin with fresh data as ``(s_start_m, mu, sigma, age_s)``, by ``s`` (for traces and plots)."""
        out = []
        for b in sorted(self._bins):
            mu, sigma, age, n, _ = self._fuse(self._bins[b], now_s)
            if n:
                out.append((b * self.config.bin_size_m, mu, sigma, max(age, 0.0)))
        return out
