"""The bridge with real SUMO: ego kinematics, weather → lane friction, traffic ahead, lateral write-back."""

from __future__ import annotations

import math

import libsumo
import numpy as np
import pytest

from benchmarks.sumo_rates import bare_step_rate, bridge_step_rate
from cosim.render_log import MU_EVERY, RenderLog
from cosim.sumo.bridge import EGO_ID, SumoBridge
from cosim.sumo.config import TrafficConfig
from cosim.weather import RainEvent, SurfaceEvent, WeatherTimeline
from tests.sumo.sumo_helpers import road

DT = 0.05


@pytest.mark.parametrize("write_back", [False, True])
def test_ego_holds_speed_and_advances_0p75_m_per_step(write_back):
    with SumoBridge(road("straight", start_offset_m=10.0), DT, 0) as bridge:
        first = bridge.last
        assert first.t_s == 0.0 and first.s_m == pytest.approx(10.0)
        samples = []
        for _ in range(400):
            samples.append(bridge.step())
            if write_back:
                bridge.set_lateral(0.0, 0.0)
    s = np.array([first.s_m] + [x.s_m for x in samples])
    t = np.array([x.t_s for x in samples])
    np.testing.assert_allclose(np.diff(s), 0.75, atol=1e-6)
    np.testing.assert_allclose(t, DT * np.arange(1, 401), atol=1e-9)
    assert all(x.speed_mps == pytest.approx(15.0) for x in samples)
    assert all(x.road_kappa_per_m == 0.0 for x in samples)


def test_ego_on_the_curve_with_write_back_advances_exactly():
    with SumoBridge(road("wet_curve", start_offset_m=300.0), DT, 0) as bridge:
        s = [bridge.last.s_m]
        for k in range(200):
            s.append(bridge.step().s_m)
            bridge.set_lateral(0.3 * math.sin(0.05 * k), 0.0)
        kappa = bridge.last.road_kappa_per_m
    np.testing.assert_allclose(np.diff(s), 0.75, atol=1e-9)
    assert kappa == pytest.approx(1.0 / 60.0, rel=0.02)  # s = 450 m: on the R = 60 m arc


def test_friction_under_ego_follows_the_weather_timeline():
    weather = WeatherTimeline(events=(
        RainEvent(t_s=1.0, intensity_mm_h=5.0, edges=("approach",), transition_s=2.0),
        SurfaceEvent(t_s=0.0, state="ice", edges=("exit",), transition_s=0.0),
    ))
    with SumoBridge(road("wet_curve", start_offset_m=100.0, weather=weather), DT, 0) as bridge:
        span = next(x for x in bridge.route.lanes if x.edge_id == "approach")
        got, want = [bridge.last.friction], [1.0]
        for _ in range(100):
            sample = bridge.step()
            assert sample.edge_id == "approach"
            got.append(sample.friction)
            want.append(weather.friction_at(sample.t_s, "approach", (span.s0_m, span.s1_m)))
        assert bridge.surface_friction(1000.0) == pytest.approx(0.10)  # exit: ice from t = 0
        mid = next(x for x in bridge.route.lanes if x.lane_id.startswith(":n2"))
        assert libsumo.lane.getFriction(mid.lane_id) == pytest.approx(0.5 * (1.0 + 0.10))  # curve | exit
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert got[0] == 1.0 and got[-1] == pytest.approx(weather.friction_at(10.0, "approach"))
    assert 0.5 < got[-1] < 0.7


def test_render_log_snapshots_are_the_surface_friction_at_each_span_midpoint():
    weather = WeatherTimeline(events=(RainEvent(t_s=0.0, intensity_mm_h=8.0, edges=("curve",), transition_s=2.0),))
    with SumoBridge(road("wet_curve", start_offset_m=100.0, weather=weather), DT, 0) as bridge:
        spans = bridge.route.lanes
        mids = np.array([0.5 * (sp.s0_m + sp.s1_m) for sp in spans])
        # a zero-length junction lane shares its start with the next lane: the later one is under it
        later = [next(n.lane_id for n in spans[i:] if n.s1_m > n.s0_m) for i in range(len(spans))]
        assert bridge.lanes_under(mids) == later and any(sp.s1_m == sp.s0_m for sp in spans)
        assert bridge.lanes_under(-5.0) == [spans[0].lane_id] and bridge.lanes_under(1e9) == [spans[-1].lane_id]
        log, want = RenderLog(), []
        for k in range(60):  # rain wets the curve over the first 2 s: the snapshots change
            log.record(k, bridge.step(), bridge)
            if k % MU_EVERY == 0:
                want.append(bridge.surface_friction(mids).tolist())
                assert bridge.span_frictions() == want[-1]
    assert log.mu == want and len(want) == 12 and want[0] != want[-1]


def test_context_subscription_reports_vehicles_ahead_with_friction_readings():
    weather = WeatherTimeline(events=(SurfaceEvent(t_s=0.0, state="wet", edges=("curve",), transition_s=0.0),))
    traffic = TrafficConfig(vehicles_ahead=4, ahead_spacing_m=60.0, friction_noise_std=0.0)
    cfg = road("wet_curve", start_offset_m=150.0, traffic=traffic, weather=weather)
    with SumoBridge(cfg, DT, 3) as bridge:
        assert all(v.distance_ahead_m >= 0.0 for v in bridge.last.traffic)
        for _ in range(20):
            sample = bridge.step()
    ahead = sample.traffic
    ids = [v.vehicle_id for v in ahead]
    assert {"ahead.1", "ahead.2", "ahead.3", "ahead.4"} <= set(ids)
    assert all(0.0 < v.distance_ahead_m <= 300.0 for v in ahead)
    assert [v.distance_ahead_m for v in ahead] == sorted(v.distance_ahead_m for v in ahead)
    for v in ahead:  # noise 0: the device reads the lane's μ (previous step's lane under the vehicle)
        assert v.friction_reading is not None
        assert v.friction_reading in (pytest.approx(1.0), pytest.approx(0.6))
        assert v.speed_mps > 15.0
    on_curve = [v for v in ahead if v.lane_id == "curve_0" and v.s_m > 300.0]
    assert on_curve and all(v.friction_reading == pytest.approx(0.6) for v in on_curve)


def test_flows_after_warmup_fill_the_road_ahead():
    traffic = TrafficConfig(vehicles_ahead=0, warmup_s=40.0, context_radius_m=250.0)
    with SumoBridge(road("wet_curve", start_offset_m=150.0, traffic=traffic), DT, 0) as bridge:
        sample = bridge.step()
    assert len(sample.traffic) >= 2
    assert all(v.vehicle_id.startswith("bg_") and 0.0 <= v.distance_ahead_m <= 250.0 for v in sample.traffic)
    assert all(v.friction_reading is not None and abs(v.friction_reading - 1.0) < 0.6 for v in sample.traffic)


def test_friction_share_zero_hides_readings_and_traffic_off_gives_none():
    traffic = TrafficConfig(vehicles_ahead=3, friction_device_share=0.0)
    with SumoBridge(road("straight", traffic=traffic), DT, 0) as bridge:
        sample = bridge.step()
    assert len(sample.traffic) == 3 and all(v.friction_reading is None for v in sample.traffic)
    with SumoBridge(road("straight"), DT, 0) as bridge:
        assert bridge.step().traffic == ()


def test_same_seed_same_readings():
    traffic = TrafficConfig(vehicles_ahead=3, warmup_s=10.0, friction_device_share=0.5)

    def run(seed):
        with SumoBridge(road("wet_curve", traffic=traffic), DT, seed) as bridge:
            return [tuple((v.vehicle_id, v.friction_reading) for v in bridge.step().traffic) for _ in range(40)]

    assert run(7) == run(7)
    assert run(7) != run(8)


@pytest.mark.parametrize(("start_m", "e_y_m", "e_psi_rad"), [(380.0, 0.5, 0.02), (380.0, -0.8, 0.0), (20.0, 0.3, 0.0),
                                                          (735.0, -1.2, -0.01)])
def test_move_to_xy_puts_the_ego_at_the_lateral_offset(start_m, e_y_m, e_psi_rad):
    net = "s_curve" if start_m == 735.0 else "wet_curve"  # s_curve 735 m: the side-road junction lane
    with SumoBridge(road(net, start_offset_m=start_m), DT, 0) as bridge:
        for _ in range(3):
            bridge.step()
            bridge.set_lateral(e_y_m, e_psi_rad)
        sample = bridge.step()
        x, y = libsumo.vehicle.getPosition(EGO_ID)
        angle_deg = libsumo.vehicle.getAngle(EGO_ID)
        route_ids = libsumo.vehicle.getRoute(EGO_ID)
        route = bridge.route
    s, e_y = route.project(x, y)
    assert (x, y) == pytest.approx((sample.x_m, sample.y_m))
    assert s == pytest.approx(sample.s_m, abs=0.01)
    assert e_y == pytest.approx(e_y_m, abs=1e-3)
    psi = math.radians(90.0 - angle_deg)
    assert math.remainder(psi - route.heading_at(sample.s_m) - e_psi_rad, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)
    assert "side_road" not in route_ids


def test_step_rate_helpers_run_on_the_same_setup():
    cfg = road("wet_curve", traffic=TrafficConfig(warmup_s=20.0))
    bare, full = bare_step_rate(cfg, steps=200), bridge_step_rate(cfg, steps=200)
    assert bare.steps == full.steps == 200 and bare.vehicles_end == full.vehicles_end > 1
    assert bare.steps_per_s > 0 and full.steps_per_s > 0
