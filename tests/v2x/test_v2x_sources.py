"""Message builders: schedules, noise, equipped share, event ids."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from v2x.messages import (
    CauseCode,
    FrictionReport,
    MessageKind,
    PrecipitationType,
    RoadConditionWarning,
    SurfaceState,
    WeatherBroadcast,
    decode,
    encode,
)
from v2x.sources import (
    RateSchedule,
    RoadsideUnit,
    RoadsideUnitConfig,
    VehicleObservation,
    VehicleReporter,
    VehicleReporterConfig,
    WatchedLane,
    WeatherService,
    WeatherServiceConfig,
    WeatherState,
)

DT = 0.05
LANES = (WatchedLane(lane_id="a_0", x_m=100.0, y_m=0.0, length_m=50.0),
         WatchedLane(lane_id="b_0", x_m=150.0, y_m=0.0, length_m=50.0))


def rsu_config(**kw) -> RoadsideUnitConfig:
    return RoadsideUnitConfig(**{"name": "rsu1", "station_id": 101, "x_m": 120.0, "y_m": 10.0,
                                 "watched": LANES, **kw})


def test_rate_schedule_counts_exactly():
    sched = RateSchedule(2.0)
    assert sum(sched.count_due(k * DT) for k in range(200)) == 20  # 10 s at 2 Hz
    fast = RateSchedule(200.0)  # faster than the step: several per step
    assert [fast.count_due(k * DT) for k in range(4)] == [1, 10, 10, 10]
    late = RateSchedule(1.0)
    assert late.count_due(100.0) == 1  # no catch-up burst on the first call


def test_rsu_rate_noise_and_decodability():
    rsu = RoadsideUnit(rsu_config(mu_noise_sigma=0.05), seed=3)
    out = [o for k in range(200) for o in rsu.due(k * DT, {"a_0": 0.4, "b_0": 0.8}, SurfaceState.ICE)]
    assert len(out) == 2 * 20
    assert all(o.kind is MessageKind.DENM and o.tx_xy_m == (120.0, 10.0) for o in out)
    mus = np.array([o.payload.mu_estimate for o in out if o.payload.lane_id == "a_0"])
    assert abs(mus.mean() - 0.4) < 0.04 and 0.01 < mus.std() < 0.1
    w = out[0].payload
    assert w.cause is CauseCode.ADVERSE_WEATHER_ADHESION and w.subcause == 5  # iceOnRoad
    assert w.transmission_interval_ms == 500 and w.relevance_distance_m == 500.0 and w.event_length_m == 50.0
    assert all(decode(encode(o.payload), RoadConditionWarning) == o.payload for o in out)
    again = RoadsideUnit(rsu_config(mu_noise_sigma=0.05), seed=3)
    assert [o.payload for k in range(200) for o in again.due(k * DT, {"a_0": 0.4, "b_0": 0.8}, SurfaceState.ICE)] == [
        o.payload for o in out]


def test_rsu_warn_threshold_and_action_ids():
    rsu = RoadsideUnit(rsu_config(mu_noise_sigma=0.0, rate_hz=1.0, warn_below_mu=0.5), seed=0)
    seqs = []
    for t, mu in [(0.0, 0.3), (1.0, 0.3), (2.0, 0.8), (3.0, 0.3)]:
        out = rsu.due(t, {"a_0": mu})
        seqs.append([o.payload.action_id.sequence for o in out])
    assert seqs == [[0], [0], [], [1]]  # same event repeats its id; a new event gets a new one


def test_rsu_config_validation():
    with pytest.raises(ValidationError, match="beyond range_m"):
        rsu_config(range_m=10.0)
    with pytest.raises(ValidationError):
        rsu_config(name="bad/name")


def observations(n: int, t: float) -> list[VehicleObservation]:
    return [VehicleObservation(f"veh{i}", 10.0 * i + 15.0 * t, 0.0, "a_0", 0.5, 10.0 * i) for i in range(n)]


def test_equipped_share_is_deterministic_and_order_free():
    rep = VehicleReporter(VehicleReporterConfig(equipped_share=0.3), seed=11)
    ids = [f"flow.{i}" for i in range(5000)]
    share = np.mean([rep.is_equipped(v) for v in ids])
    assert abs(share - 0.3) < 0.02
    assert [rep.is_equipped(v) for v in ids] == [
        VehicleReporter(VehicleReporterConfig(equipped_share=0.3), seed=11).is_equipped(v) for v in ids]
    other = VehicleReporter(VehicleReporterConfig(equipped_share=0.3), seed=12)
    assert [rep.is_equipped(v) for v in ids] != [other.is_equipped(v) for v in ids]


def test_vehicle_reports_at_cam_rate():
    rep = VehicleReporter(VehicleReporterConfig(equipped_share=1.0, rate_hz=10.0), seed=1)
    out = [o for k in range(200) for o in rep.due(k * DT, observations(4, k * DT))]
    assert len(out) == pytest.approx(4 * 100, abs=4)  # 4 vehicles, 10 s, 10 Hz
    assert all(isinstance(o.payload, FrictionReport) and o.source == "vehicles" for o in out)
    assert {o.payload.station_id for o in out} == {rep.station_id(f"veh{i}") for i in range(4)}
    assert all(decode(encode(o.payload), FrictionReport) == o.payload for o in out)
    reversed_obs = [o for k in range(3) for o in VehicleReporter(rep.config, seed=1).due(
        k * DT, observations(4, k * DT)[::-1])]
    assert reversed_obs == [o for k in range(3) for o in VehicleReporter(rep.config, seed=1).due(
        k * DT, observations(4, k * DT))]


def test_vehicle_readings_are_clamped_and_nan_skipped():
    rep = VehicleReporter(VehicleReporterConfig(equipped_share=1.0, rate_hz=20.0), seed=1)
    obs = [VehicleObservation("a", 0.0, 0.0, "l", -0.2), VehicleObservation("b", 0.0, 0.0, "l", float("nan")),
           VehicleObservation("c", 0.0, 0.0, "l", 3.0)]
    out = [o for t in (0.0, 0.05) for o in rep.due(t, obs)]  # per-vehicle phase < one period
    assert sorted(o.payload.mu for o in out) == [0.0, 2.0]


def test_weather_periodic_and_on_change():
    svc = WeatherService(WeatherServiceConfig(rate_hz=0.5))
    dry, rain = WeatherState(), WeatherState(PrecipitationType.RAIN, 5.0, 2000.0, SurfaceState.WET, 0.4)
    sent = [(k, o.payload) for k in range(200) for o in svc.due(k * DT, dry if k < 50 else rain)]
    assert [k for k, _ in sent] == [0, 40, 50, 80, 120, 160]  # every 2 s, and at the change (k = 50)
    assert all(isinstance(p, WeatherBroadcast) for _, p in sent)
    assert sent[2][1].surface is SurfaceState.WET and sent[2][1].generation_time_s == 2.5
