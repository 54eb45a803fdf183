"""Per-link radio channel model: delivery ratio vs distance, latency, outage windows.

A :class:`LinkChannel` decides for each message whether it is delivered and when:
``decide(send_time_s, distance_m) -> delivery_time_s | None``. ``None`` means lost; lost
messages never reach the bus. Every link has its own ``numpy.random.Generator`` derived from
the run seed and the link name, so adding a link does not change any other link's draws,
and every decision consumes exactly two uniforms whatever its outcome, so changing the
delivery-ratio parameters does not shift the latency draws.

Packet delivery ratio (logistic in distance)::

    PDR(d) = pdr_max / (1 + exp((d - d50_m) / width_m))

Latency::

    latency_ms = base_ms + X,   X ~ lognormal(ln median_ms, sigma) | exponential(mean_ms) | uniform(0, span_ms)

Default values (:meth:`ChannelConfig.its_g5`, :meth:`ChannelConfig.c_v2x`) are *typical*
orders of magnitude for 5.9 GHz sidelink in line of sight, not a calibration:

- ITS-G5 / DSRC (IEEE 802.11p): highway LOS field measurements put the 50 % delivery range
  at roughly 300-500 m (e.g. Bai, Stancil & Krishnan, "Toward understanding characteristics of
  dedicated short range communications (DSRC) from a perspective of vehicular network
  engineers", ACM MobiCom 2010); one-hop access latency at low channel load is a few ms.
- C-V2X PC5 mode 4 (LTE-V2X): longer range than 802.11p at equal power in the 5GAA field
  tests ("V2X Functional and Performance Test Report; Test Procedures and Results", 5GAA,
  2018); semi-persistent scheduling spreads latency over the selection window of up to
  100 ms, typically configured to 20-100 ms (Molina-Masegosa & Gozalvez, "LTE-V for sidelink
  5G V2X vehicular communications", IEEE Vehicular Technology Magazine 12(4), 2017).
"""

from __future__ import annotations

import hashlib
import math
from statistics import NormalDist
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from v2x.errors import V2XError
from v2x.params import Params

_STANDARD_NORMAL = NormalDist()  # read-only: its methods keep no state


class OutageWindow(Params):
    """No delivery for sends in ``[t_start_s, t_end_s)``; optionally only inside a circular region.

    A regional outage applies when the receiver position given to :meth:`LinkChannel.decide` lies
    within ``radius_m`` of ``center_xy_m``; if no receiver position is given it is treated as global
    (conservative: a tunnel you cannot locate is assumed to cover you).
    """

    t_start_s: float = Field(ge=0.0)
    t_end_s: float = Field(ge=0.0)
    center_xy_m: tuple[float, float] | None = None
    radius_m: float | None = Field(None, gt=0.0)

    @model_validator(mode="after")
    def _check(self) -> OutageWindow:
        if self.t_end_s <= self.t_start_s:
            raise ValueError("t_end_s must be greater than t_start_s")
        if (self.center_xy_m is None) != (self.radius_m is None):
            raise ValueError("center_xy_m and radius_m must be given together (or neither for a global outage)")
        return self

    def covers(self, t_s: float, rx_xy_m: tuple[float, float] | None) -> bool:
        """True if a message sent at ``t_s`` to a receiver at ``rx_xy_m`` falls in this outage."""
        if not self.t_start_s <= t_s < self.t_end_s:
            return False
        if self.center_xy_m is None or self.radius_m is None or rx_xy_m is None:
            return True
        cx, cy = self.center_xy_m
        return math.hypot(rx_xy_m[0] - cx, rx_xy_m[1] - cy) <= self.radius_m


class ChannelConfig(Params):
    """Parameters of one link type (see the module docstring for the equations and sources)."""

    d50_m: float = Field(400.0, gt=0.0, description="distance at which PDR = pdr_max / 2")
    width_m: float = Field(60.0, gt=0.0, description="logistic width; PDR falls 0.88->0.12 of pdr_max over 4 widths")
    pdr_max: float = Field(1.0, ge=0.0, le=1.0, description="delivery ratio at zero distance")
    latency_base_ms: float = Field(1.0, ge=0.0, description="fixed part of the latency")
    latency_kind: Literal["lognormal", "exponential", "uniform", "none"] = "lognormal"
    latency_median_ms: float = Field(2.0, gt=0.0, description="lognormal median of the random part")
    latency_sigma: float = Field(0.6, ge=0.0, description="lognormal shape (sigma of ln X)")
    latency_mean_ms: float = Field(5.0, gt=0.0, description="exponential mean of the random part")
    latency_span_ms: float = Field(100.0, gt=0.0, description="uniform span of the random part")
    latency_max_ms: float = Field(1000.0, gt=0.0, description="cap on the total latency")
    outages: tuple[OutageWindow, ...] = ()

    @classmethod
    def its_g5(cls, **overrides: object) -> ChannelConfig:
        """ITS-G5 / 802.11p LOS highway: d50 = 400 m, width 60 m; latency 1 ms + lognormal(median 2 ms, 0.6)."""
        return cls.model_validate({"d50_m": 400.0, "width_m": 60.0, **overrides})

    @classmethod
    def c_v2x(cls, **overrides: object) -> ChannelConfig:
        """C-V2X PC5 mode 4 LOS: d50 = 600 m, width 100 m; latency 2 ms + uniform(0, 20 ms) (SPS window)."""
        base = {"d50_m": 600.0, "width_m": 100.0, "latency_base_ms": 2.0, "latency_kind": "uniform",
                "latency_span_ms": 20.0}
        return cls.model_validate({**base, **overrides})


def packet_delivery_ratio(distance_m: float, config: ChannelConfig) -> float:
    """PDR(d) = pdr_max / (1 + exp((d - d50_m) / width_m)); 0 for a non-finite distance."""
    if not math.isfinite(distance_m):
        return 0.0
    z = (max(distance_m, 0.0) - config.d50_m) / config.width_m
    if z > 700.0:  # exp overflow; PDR is 0 to double precision anyway
        return 0.0
    return config.pdr_max / (1.0 + math.exp(z))


def link_generator(seed: int, link: str) -> np.random.Generator:
    """Generator for one link: ``SeedSequence(seed, spawn_key=(sha256(link)[:8],))``; order-independent."""
    key = int.from_bytes(hashlib.sha256(link.encode("utf-8")).digest()[:8], "little")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


class LinkChannel:
    """One sender -> receiver link with its own random stream.

    Parameters
    ----------
    config
        Link parameters.
    rng
        The link's generator (see :func:`link_generator`).
    """

    def __init__(self, config: ChannelConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self.sent = 0
        self.lost = 0

    def latency_ms(self, u: float) -> float:
        """Latency for a uniform draw ``u`` in (0, 1) by inverse CDF (one draw whatever the kind)."""
        cfg = self.config
        u = min(max(u, 1e-12), 1.0 - 1e-12)
        if cfg.latency_kind == "lognormal":
            extra = cfg.latency_median_ms * math.exp(cfg.latency_sigma * _STANDARD_NORMAL.inv_cdf(u))
        elif cfg.latency_kind == "exponential":
            extra = -cfg.latency_mean_ms * math.log1p(-u)
        elif cfg.latency_kind == "uniform":
            extra = cfg.latency_span_ms * u
        else:
            extra = 0.0
        return min(cfg.latency_base_ms + extra, cfg.latency_max_ms)

    def decide(
        self, send_time_s: float, distance_m: float, rx_xy_m: tuple[float, float] | None = None
    ) -> float | None:
        """Delivery time in seconds for a message sent at ``send_time_s`` over ``distance_m``, or ``None`` if lost.

        Parameters
        ----------
        send_time_s
            Simulation time of sending.
        distance_m
            Sender-receiver distance.
        rx_xy_m
            Receiver position, used only by regional outage windows.
        """
        u_loss, u_latency = self._rng.random(2)
        self.sent += 1
        in_outage = any(o.covers(send_time_s, rx_xy_m) for o in self.config.outages)
        if in_outage or u_loss >= packet_delivery_ratio(distance_m, self.config):
            self.lost += 1
            return None
        return send_time_s + 1e-3 * self.latency_ms(float(u_latency))


class ChannelModel:
    """All links of a run: one :class:`LinkChannel` per link name, created on first use.

    Parameters
    ----------
    default
        Parameters for links without an override.
    seed
        Run seed; each link's stream is :func:`link_generator` ``(seed, name)``.
    overrides
        Per-link parameters, e.g. ``{"rsu_north": ChannelConfig.c_v2x()}``.
    """

    def __init__(self, default: ChannelConfig, seed: int, overrides: dict[str, ChannelConfig] | None = None) -> None:
        if seed < 0:
            raise V2XError(f"channel seed must be a non-negative integer, got {seed}")
        self.default = default
        self.seed = seed
        self._overrides = dict(overrides or {})
        self._links: dict[str, LinkChannel] = {}

    def link(self, name: str) -> LinkChannel:
        """The link called ``name`` (usually the sending source's name)."""
        found = self._links.get(name)
        if found is None:
            found = LinkChannel(self._overrides.get(name, self.default), link_generator(self.seed, name))
            self._links[name] = found
        return found

    def decide(
        self, link: str, send_time_s: float, distance_m: float, rx_xy_m: tuple[float, float] | None = None
    ) -> float | None:
        """Shorthand for ``self.link(link).decide(...)``."""
        return self.link(link).decide(send_time_s, distance_m, rx_xy_m)
