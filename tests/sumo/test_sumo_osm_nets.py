"""Multi-lane OSM-style nets built here with netconvert: lane plans, lane changes, curvature, driving them."""

from __future__ import annotations

import math

import libsumo
import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.errors import CosimError
from cosim.scenario import validate_scenario
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import SumoRoadConfig, TrafficConfig
from cosim.sumo.lanes import plan_route
from tests.sumo.osm_nets import LANE_WIDTH_M, exit_ramp, lane_drop

CHANGE_M = 60.0


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("osm_nets")
    return {"lane_drop": lane_drop(folder), "exit_ramp": exit_ramp(folder)}


def cfg(built, route_id, **kw) -> SumoRoadConfig:
    kw.setdefault("traffic", TrafficConfig(enabled=False))
    return SumoRoadConfig(net=built.net, routes=built.routes, route_id=route_id, **kw)


def drive(bridge: SumoBridge) -> list[str]:
    """Drive the ego on the centre of its path to the end; SUMO's lanes of the ego, in order."""
    seen: list[str] = []
    while True:
        try:
            bridge.step()
            bridge.set_lateral(0.0, 0.0)
        except CosimError as exc:
            assert "left the network" in str(exc)
            return seen
        lane = bridge._api.vehicle.getLaneID(bridge.ego_id)
        if not seen or seen[-1] != lane:
            seen.append(lane)


def test_lane_drop_route_changes_out_of_the_ending_lane(nets):
    with SumoBridge(cfg(nets["lane_drop"], "drop_route", start_lane=0), 0.05, 0) as bridge:
        lanes = [span.lane_id for span in bridge.route.lanes]
        in0, in1 = bridge.route.lanes[0], bridge.route.lanes[1]
        driven = drive(bridge)
    assert lanes == ["in3_0", "in3_1", ":a1_0_0", "bend2_0", ":a2_0_0", "out2_0"]
    # the change ends 20 m before the edge end and is attributed to the new lane half-way
    assert in0.pos_end_m == pytest.approx(in1.pos0_m, abs=0.2)
    assert in1.pos_end_m - in1.pos0_m == pytest.approx(CHANGE_M / 2 + 20.0, abs=0.5)
    assert [lane for lane in driven if not lane.startswith(":")] == ["in3_0", "in3_1", "bend2_0", "out2_0"]


def test_lane_change_is_in_the_geometry(nets):
    with SumoBridge(cfg(nets["lane_drop"], "drop_route"), 0.05, 0) as bridge:
        route = bridge.route
        lane0, lane1 = (np.asarray(libsumo.lane.getShape(f"in3_{i}")) for i in (0, 1))
    s_end = route.lanes[1].s1_m - 20.0  # where the change ends
    s_start = s_end - CHANGE_M
    for s_m, on, off in ((s_start - 10.0, lane0, lane1), (s_end + 10.0, lane1, lane0)):
        p = np.asarray(route.point_at(s_m))
        assert _distance(p, on) < 0.1 and _distance(p, off) > LANE_WIDTH_M - 0.1
    # quintic blend: peak |κ| = w · max|q''| / L² with max q'' = 10/√3 at t = (3 ∓ √3)/6
    peak = LANE_WIDTH_M * 10.0 / math.sqrt(3.0) / CHANGE_M**2
    s = np.linspace(s_start, s_end, 241)
    k = route.kappa_at(s)
    assert k.max() == pytest.approx(peak, rel=0.15) and -k.min() == pytest.approx(peak, rel=0.15)
    assert s[np.argmax(k)] < s[np.argmin(k)]  # left first (towards lane 1), then back straight
    assert np.abs(route.kappa_at(np.linspace(10.0, s_start - 10.0, 200))).max() < 0.1 * peak


def _distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance of point p from polyline ``poly`` (m)."""
    a, b = poly[:-1], poly[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * d - p).T)))


@pytest.mark.parametrize(("net", "route_id", "lane", "radius_m"), [
    ("lane_drop", "drop_route", 0, 120.0 + 1.5 * LANE_WIDTH_M),  # lane 0 of bend2: 1.5 widths right of the shape
    ("exit_ramp", "ramp_route", 1, 80.0 - 0.5 * LANE_WIDTH_M),  # ramp's lane: inside of a right turn
])
def test_curvature_on_the_sparse_curve_within_10_percent_rms(nets, net, route_id, lane, radius_m):
    built = nets[net]
    with SumoBridge(cfg(built, route_id, start_lane=lane), 0.05, 0) as bridge:
        route = bridge.route
        pts = np.asarray(libsumo.lane.getShape(f"{built.curve_edge}_0"))
    assert route.method == "spline"
    # the arc: where the lane is at radius_m from the arc centre (± 5 cm), 15 m in from its ends (junction smoothing)
    d = np.hypot(pts[:, 0] - built.arc_center_m[0], pts[:, 1] - built.arc_center_m[1])
    on_arc = pts[np.abs(d - radius_m) < 0.05]
    s_arc = sorted(route.project(x, y)[0] for x, y in on_arc)
    s = np.linspace(s_arc[0] + 15.0, s_arc[-1] - 15.0, 300)
    exact = math.copysign(1.0 / radius_m, built.arc_radius_m)
    rms = float(np.sqrt(np.mean((route.kappa_at(s) - exact) ** 2)))
    assert len(on_arc) >= 4 and rms < 0.10 * abs(exact)


def test_lane_drop_curvature_has_no_spikes(nets):
    with SumoBridge(cfg(nets["lane_drop"], "drop_route"), 0.05, 0) as bridge:
        k = bridge.route.kappa_grid_per_m
    # the tightest real feature is the arc (1/124.8 m); chord headings of the sparse shape jump by ~0.1 rad
    assert np.abs(k).max() < 1.15 / 124.8
    assert np.abs(np.diff(k)).max() < 2e-4  # per 0.25 m grid step: no jump


def test_exit_ramp_needs_a_lane_change_and_is_driven(nets):
    with SumoBridge(cfg(nets["exit_ramp"], "ramp_route", start_lane=1), 0.05, 0) as bridge:
        planned = [span.lane_id for span in bridge.route.lanes]
        driven = drive(bridge)
    assert planned == ["main_a_1", "main_a_0", ":b1_0_0", "ramp_0"]
    assert driven == planned


def test_unconnected_route_is_one_clear_error(nets, tmp_path):
    built = nets["exit_ramp"]
    routes = tmp_path / "bad.rou.xml"
    routes.write_text('<routes><route id="bad" edges="main_b main_a"/></routes>')
    with pytest.raises(CosimError, match=r"road.route_id: route edge 'main_b' has no connection to 'main_a'"):
        SumoBridge(SumoRoadConfig(net=built.net, routes=routes, route_id="bad",
                                  traffic=TrafficConfig(enabled=False)), 0.05, 0).start()


def test_lanes_follow_the_vehicle_class(nets):
    built = nets["lane_drop"]
    with pytest.raises(CosimError, match=r"road.start_lane: lane 'in3_2' .* vehicle class passenger"):
        SumoBridge(cfg(built, "drop_route", start_lane=2), 0.05, 0).start()
    with SumoBridge(cfg(built, "drop_route", start_lane=2, ego_type="bus_t"), 0.05, 0) as bridge:
        lanes = [span.lane_id for span in bridge.route.lanes if not span.internal]
    assert lanes == ["in3_2", "bend2_1", "out2_1"]  # the bus lane connects: no lane change
    with pytest.raises(CosimError, match=r"road.ego_type: vType 'nope' is not defined"):
        SumoBridge(cfg(built, "drop_route", ego_type="nope"), 0.05, 0).start()


def test_plan_prefers_fewest_lane_changes(nets):
    built = nets["exit_ramp"]
    libsumo.start(["sumo", "-n", str(built.net), "--no-step-log", "true"])
    try:
        stay = plan_route(libsumo.lane, ["main_a", "main_b"], 1)
        ramp = plan_route(libsumo.lane, ["main_a", "ramp"], 1)
    finally:
        libsumo.close()
    assert [p.lanes for p in stay] == [(1,), (1,)]
    assert [p.lanes for p in ramp] == [(1, 0), (0,)] and len(ramp[0].zones) == 1


@pytest.mark.slow
@pytest.mark.parametrize(("net", "route_id", "lane"), [("lane_drop", "drop_route", 0), ("exit_ramp", "ramp_route", 1)])
def test_mpc_tracks_through_lane_change_drop_and_curve(nets, net, route_id, lane):
    built = nets[net]
    road = {"kind": "sumo", "net": str(built.net), "routes": str(built.routes), "route_id": route_id,
            "start_lane": lane, "traffic": {"enabled": False}}
    sc = validate_scenario({"name": net, "duration_s": 30.0, "road": road, "initial_state": {"e_y": 0.0, "e_psi": 0.0},
                            "controller": {"kind": "mpc"}})
    res = run_episode(sc, sc.episodes()[0])
    assert res.error is None
    assert not res.metrics["diverged"] and res.metrics["max_abs_ey"] < 0.3
    assert np.nanmax(np.abs(res.trace["kappa"])) > 0.005  # it did drive the lane change and the curve


def test_weather_on_a_multilane_edge_wets_every_lane(nets):
    from cosim.weather import SurfaceEvent, WeatherTimeline

    weather = WeatherTimeline(events=(SurfaceEvent(t_s=0.0, state="ice", edges=("bend2",), transition_s=0.0),))
    with SumoBridge(cfg(nets["lane_drop"], "drop_route", weather=weather), 0.05, 0) as bridge:
        bridge.step()
        mu = {lane: libsumo.lane.getFriction(lane) for lane in ("bend2_0", "bend2_1", "in3_1")}
    assert mu["bend2_0"] == pytest.approx(0.10) and mu["bend2_1"] == pytest.approx(0.10) and mu["in3_1"] == 1.0


def test_default_ego_type_takes_a_class_the_lanes_allow(tmp_path):
    from tests.sumo.osm_nets import _netconvert

    nodes = '    <node id="p" x="0" y="0"/>\n    <node id="q" x="300" y="0"/>\n'
    edges = '    <edge id="busway" from="p" to="q" numLanes="2" allow="bus"/>\n'
    net = _netconvert(tmp_path, "busway", nodes, edges, "")
    routes = tmp_path / "busway.rou.xml"
    routes.write_text('<routes><route id="r" edges="busway"/></routes>')
    road = SumoRoadConfig(net=net, routes=routes, route_id="r", start_lane=1, traffic=TrafficConfig(enabled=False))
    with SumoBridge(road, 0.05, 0) as bridge:
        assert libsumo.vehicle.getTypeID(bridge.ego_id) == "cosim_ego"
        assert libsumo.vehicletype.getVehicleClass("cosim_ego") == "bus"
        assert bridge.step().lane_id == "busway_1"


def test_vehicles_ahead_on_the_other_lanes_are_seen(nets):
    with SumoBridge(cfg(nets["exit_ramp"], "main_route", start_lane=1), 0.05, 0) as bridge:
        libsumo.vehicle.add("other", "main_route", typeID="ego", depart="now", departPos="60", departLane="0",
                            departSpeed="15")
        for _ in range(10):
            sample = bridge.step()
            bridge.set_lateral(0.0, 0.0)
        pos = libsumo.vehicle.getLanePosition("other")
    (other,) = sample.traffic
    assert other.vehicle_id == "other" and other.lane_id == "main_a_0"
    assert other.s_m == pytest.approx(pos, abs=0.1)  # parallel lanes: lane position ≈ arc length of the path
