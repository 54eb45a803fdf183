"""World model: binning, fusion, preview minimum, ages, weather, last seen."""

from __future__ import annotations

import math

import pytest

from v2x.messages import (
    ActionId,
    CauseCode,
    FrictionReport,
    MessageKind,
    Position,
    PrecipitationType,
    RoadConditionWarning,
    SurfaceState,
    WeatherBroadcast,
    confidence_from_sigma,
)
from v2x.security import VerifiedMessage
from v2x.world_model import WorldModel, WorldModelConfig


def s_of(x: float, y: float) -> float | None:
    return x if abs(y) < 10.0 and x >= 0.0 else None


def fr(x: float, mu: float, t: float = 0.0, sigma: float = 0.1, station: int = 1, s_m: float | None = None):
    return VerifiedMessage("vehicles", MessageKind.FRICTION, 0, t,
                           FrictionReport(station, t, Position(x, 0.0), "l", mu, sigma, s_m=s_m))


def dn(x: float, mu: float, length: float, t: float = 0.0, conf: float = 0.9, validity: float = 10.0):
    payload = RoadConditionWarning(5, ActionId(5, 0), t, t, Position(x, 0.0), 300.0, validity, 500,
                                   CauseCode.ADVERSE_WEATHER_ADHESION, 0, mu, conf, event_length_m=length)
    return VerifiedMessage("rsu1", MessageKind.DENM, 0, t, payload)


def test_min_within_preview_with_age_and_confidence():
    wm = WorldModel(s_of, WorldModelConfig(bin_size_m=10.0))
    wm.ingest(fr(55.0, 0.8, t=0.0), 0.0)
    wm.ingest(fr(125.0, 0.3, t=0.5), 0.5)
    wm.ingest(fr(400.0, 0.1, t=0.5), 0.5)  # beyond the preview
    est = wm.friction_ahead(50.0, 100.0, now_s=1.0)
    assert est is not None
    assert est.mu == 0.3 and est.s_m == 120.0 and est.distance_ahead_m == 70.0
    assert est.age_s == pytest.approx(0.5) and est.n_observations == 1 and est.senders == ("vehicles",)
    q = wm.config.mu_drift_per_sqrt_s  # the report's sigma grows with its age (0.5 s)
    assert est.confidence == pytest.approx(confidence_from_sigma(math.sqrt(0.1**2 + q**2 * 0.5)))
    assert wm.friction_ahead(0.0, 40.0, 1.0) is None  # nothing in [0, 40]


def test_inverse_variance_fusion_in_a_bin():
    wm = WorldModel(s_of)
    wm.ingest(fr(101.0, 0.4, sigma=0.1, station=1), 0.0)
    wm.ingest(fr(103.0, 0.6, sigma=0.2, station=2), 0.0)
    est = wm.friction_ahead(100.0, 5.0, 0.0)
    w1, w2 = 1 / 0.1**2, 1 / 0.2**2
    assert est.mu == pytest.approx((0.4 * w1 + 0.6 * w2) / (w1 + w2))
    assert est.sigma == pytest.approx(1 / math.sqrt(w1 + w2)) and est.n_observations == 2


def test_newer_report_from_same_station_replaces_older():
    wm = WorldModel(s_of)
    wm.ingest(fr(100.0, 0.4, t=1.0), 1.0)
    wm.ingest(fr(100.0, 0.7, t=2.0), 2.0)
    wm.ingest(fr(100.0, 0.1, t=0.5), 2.0)  # late arrival of an older report
    assert wm.friction_ahead(95.0, 10.0, 2.0).mu == 0.7


def test_denm_covers_its_event_length_and_expires():
    wm = WorldModel(s_of, WorldModelConfig(bin_size_m=10.0))
    wm.ingest(dn(200.0, 0.25, length=50.0, t=1.0, validity=5.0), 1.0)
    assert [b[0] for b in wm.bins(1.0)] == [200.0, 210.0, 220.0, 230.0, 240.0]
    assert wm.friction_ahead(150.0, 60.0, 2.0).mu == 0.25
    assert wm.friction_ahead(150.0, 49.0, 2.0) is None
    assert wm.friction_ahead(150.0, 200.0, 6.1) is None  # past detection + validity
    wm.prune(6.1)
    assert wm.bins(6.1) == []


def test_friction_reports_age_out():
    wm = WorldModel(s_of, WorldModelConfig(friction_report_max_age_s=2.0))
    wm.ingest(fr(100.0, 0.3, t=1.0), 1.0)
    assert wm.friction_ahead(90.0, 20.0, 3.0) is not None
    assert wm.friction_ahead(90.0, 20.0, 3.1) is None


def test_route_mapping_uses_s_m_then_callable():
    wm = WorldModel(s_of)
    assert wm.ingest(fr(100.0, 0.3, s_m=500.0), 0.0)
    assert wm.friction_ahead(495.0, 10.0, 0.0).mu == 0.3
    off_road = VerifiedMessage("vehicles", MessageKind.FRICTION, 0, 0.0,
                               FrictionReport(1, 0.0, Position(10.0, 50.0), "l", 0.3, 0.1))
    assert not wm.ingest(off_road, 0.0) and wm.unmapped == 1


def test_weather_and_last_seen():
    wm = WorldModel(s_of)
    rain = WeatherBroadcast(9, 1.0, PrecipitationType.RAIN, 4.0, 1500.0, SurfaceState.WET, 0.5, 10.0)
    wm.ingest(VerifiedMessage("weather", MessageKind.WEATHER, 0, 1.0, rain), 1.2)
    wm.ingest(fr(100.0, 0.5, t=2.0), 2.0)
    info = wm.weather(3.0)
    assert info.broadcast == rain and info.sender == "weather" and info.age_s == pytest.approx(2.0)
    assert wm.weather(11.5) is None
    assert wm.last_seen == {"weather": 1.2, "vehicles": 2.0}


def test_bins_are_bounded():
    wm = WorldModel(s_of, WorldModelConfig(max_observers_per_bin=4, max_event_bins=10))
    for i in range(50):
        wm.ingest(fr(100.0, 0.5, t=i * 0.01, station=i), i * 0.01)
    assert wm.friction_ahead(100.0, 1.0, 0.5).n_observations == 4
    wm.ingest(dn(1000.0, 0.2, length=50_000.0), 0.0)
    assert len([b for b in wm.bins(0.0) if b[0] >= 1000.0]) == 10


def _reference_friction_ahead(wm: WorldModel, s_ego_m: float, preview_m: float, now_s: float):
    """friction_ahead as first written: every bin fused by `_fuse`, the lowest kept."""
    from v2x.world_model import FrictionEstimate

    best = None
    for b in range(wm._bin(s_ego_m), wm._bin(s_ego_m + max(preview_m, 0.0)) + 1):
        cell = wm._bins.get(b)
        if not cell:
            continue
        mu, sigma, age, n, senders = wm._fuse(cell, now_s)
        if n == 0 or (best is not None and mu >= best.mu):
            continue
        s_m = b * wm.config.bin_size_m
        best = FrictionEstimate(mu, sigma, confidence_from_sigma(sigma), max(age, 0.0), s_m,
                                max(s_m - s_ego_m, 0.0), n, senders)
    return best


def test_friction_ahead_equals_fusing_every_bin_to_the_bit():
    """The fast path (fresh sets kept per bin, bins that cannot win skipped) gives the reference's exact floats."""
    import random

    from v2x.world_model import _Obs

    rng = random.Random(12)
    mus = [lambda: rng.uniform(0.05, 1.2)] * 6 + [lambda: 0.0, lambda: 1e-4, lambda: math.nan, lambda: 1e300]
    sigmas = [lambda: rng.uniform(0.01, 0.3)] * 6 + [lambda: math.inf, lambda: 0.0, lambda: 1e-120]
    for trial in range(60):
        wm = WorldModel(s_of, WorldModelConfig(max_observers_per_bin=3))
        now = 0.0
        for _ in range(120):
            now += rng.choice([0.05, 0.05, 0.5, 7.0])
            for _ in range(rng.choice([0, 0, 1, 3])):  # new observations (through _put: the caches follow)
                sigma, t = rng.choice(sigmas)(), now - rng.uniform(0.0, 20.0)
                obs = _Obs(rng.choice(mus)(), sigma, t, t + rng.choice([5.0, 30.0, 600.0]), f"s{rng.randrange(4)}",
                           wm._var(sigma))
                wm._put(rng.randrange(30), (obs.sender, rng.randrange(3)), obs)
            if rng.random() < 0.05:
                wm.prune(now)
            s_ego, preview = rng.uniform(-20.0, 300.0), rng.choice([0.0, 50.0, 150.0, 1e20])
            # the reference walks every bin: for a preview past every held bin, walk only up to the last one
            upto = min(preview, max([b + 1 for b in wm._bins] + [0]) * wm.config.bin_size_m - s_ego)
            got, want = wm.friction_ahead(s_ego, preview, now), _reference_friction_ahead(wm, s_ego, upto, now)
            assert repr(got) == repr(want), (trial, now, preview)
