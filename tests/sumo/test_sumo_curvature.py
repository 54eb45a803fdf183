"""κ(s) from sparse, noisy OSM-like polylines (the generator's ``*_osm`` nets) against the analytic road."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import CurvatureConfig
from cosim.sumo.curvature import is_dense, smoothing_spline
from cosim.sumo.geometry import build_route_geometry
from tests.sumo.sumo_helpers import REPO, profile, road

MARGIN_M = 5.0


def analytic_kappa(name: str, s: np.ndarray) -> np.ndarray:
    """κ of the generator's profile (linear in s within each piece)."""
    k = np.zeros_like(s)
    for p in profile(name)["pieces"]:
        m = (s >= p["s0_m"]) & (s < p["s1_m"])
        frac = (s[m] - p["s0_m"]) / (p["s1_m"] - p["s0_m"])
        k[m] = p["kappa0_per_m"] + frac * (p["kappa1_per_m"] - p["kappa0_per_m"])
    return k


def _route(net: str, method: str = "auto"):
    with SumoBridge(road(net, curvature=CurvatureConfig(method=method)), 0.05, 0) as bridge:
        return bridge.route


@pytest.mark.parametrize("name", ["wet_curve", "s_curve"])
def test_sparse_noisy_polyline_within_10_percent_rms_and_no_spikes(name):
    route = _route(f"{name}_osm")
    spacing = np.diff(np.array([[float(c) for c in p.split(",")] for p in
                                _edge_shape(f"{name}_osm", "curve" if name == "wet_curve" else "bend_s").split()]),
                      axis=0)
    seg = np.hypot(*spacing.T)
    assert 9.0 < np.median(seg) < 31.0  # really a vertex every 10-30 m
    assert route.method == "spline"
    s = np.arange(0.0, route.length_m, 0.25)
    exact = analytic_kappa(name, s)
    err = route.kappa_at(s) - exact
    rms_rel = np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(exact[exact != 0.0] ** 2))
    assert rms_rel < 0.10
    assert np.abs(err).max() < 0.15 * np.abs(exact).max()  # no spikes
    assert route.length_m == pytest.approx(profile(name)["length_m"], rel=2e-4)


def test_the_window_fit_on_the_sparse_net_is_the_spiky_one():
    route = _route("wet_curve_osm", "window")
    s = np.arange(0.0, route.length_m, 0.25)
    assert np.abs(route.kappa_at(s)).max() > 3.0 / 60.0  # what the issue saw: spikes at the vertices


@pytest.mark.parametrize("name", ["wet_curve", "s_curve"])
def test_spline_on_the_dense_nets_within_2_percent_on_arcs(name):
    # a tolerance for their 0.1 mm vertices (the 2 cm default smooths the R = 150 m arc of s_curve 2.2 % flat)
    with SumoBridge(road(name, curvature=CurvatureConfig(method="spline", tolerance_m=0.005)), 0.05, 0) as bridge:
        route = bridge.route
    for p in profile(name)["pieces"]:
        if p["kind"] == "arc":
            s = np.linspace(p["s0_m"] + 2 * MARGIN_M, p["s1_m"] - 2 * MARGIN_M, 300)
            assert np.abs(route.kappa_at(s) / p["kappa0_per_m"] - 1.0).max() < 0.02, p


def test_auto_keeps_the_window_fit_on_dense_nets_and_the_spline_independent_of_spacing():
    assert _route("wet_curve").method == "window"
    r, rng = 60.0, np.random.default_rng(3)
    for step_m in (2.0, 12.0, 25.0):  # the same road (50 m straight, R = 60 m over 90°, 50 m straight) three ways
        lead = np.column_stack([np.arange(-50.0, 0.0, step_m), np.zeros(int(np.ceil(50.0 / step_m)))])
        phi = np.arange(0.0, np.pi / 2, step_m / r)
        arc = np.column_stack([r * np.sin(phi), r * (1 - np.cos(phi))])
        out = np.column_stack([np.full(lead.shape[0], r), r + np.arange(0.0, 50.0, step_m)])
        pts = np.vstack([lead, arc, out, [[r, r + 50.0]]])
        pts += rng.normal(0.0, 0.01, pts.shape)
        assert not is_dense(pts, 1.0)
        geo = build_route_geometry([("c_0", "c", [tuple(p) for p in pts], 0.0)], method="spline")
        s = np.linspace(50.0 + 15.0, 50.0 + r * np.pi / 2 - 15.0, 100)  # the arc, 15 m in from its ends
        # (a curvature step without clothoid, 4 vertices on the arc at 25 m: 6.6 % measured)
        assert np.sqrt(np.mean((geo.kappa_at(s) * r - 1.0) ** 2)) < 0.10, step_m


def test_spline_residual_is_the_tolerance():
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 200.0, 21)
    pts = np.column_stack([x, 0.03 * rng.standard_normal(x.size)])
    path = smoothing_spline(pts, tolerance_m=0.02)
    assert path.rms_residual_m == pytest.approx(0.02, rel=0.02)
    kappa, _ = path.kappa_heading(np.linspace(5.0, 195.0, 50))
    assert np.abs(kappa).max() < 2e-4  # a noisy straight stays straight


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wet_curve", "s_curve"])
def test_mpc_on_the_sparse_net_tracks_like_on_the_dense_one(name):
    sets = ["controller.kind=mpc", "v2x.enabled=false", "road.weather.events=[]", "initial_state.e_y=0.0",
            "road.start_offset_m=150", "road.traffic.enabled=false"]
    max_ey = {}
    for net in (name, f"{name}_osm"):
        sc = load_scenario(REPO / "scenarios" / "wet_curve.yaml", [*sets, f"road.net=sumo_nets/{net}.net.xml"])
        res = run_episode(sc, sc.episodes()[0])
        assert res.error is None and np.nanmax(np.abs(res.trace["kappa"])) > 0.005
        max_ey[net] = res.metrics["max_abs_ey"]
    assert max_ey[f"{name}_osm"] == pytest.approx(max_ey[name], rel=0.20)


def _edge_shape(net: str, edge: str) -> str:
    import xml.etree.ElementTree as ET

    from tests.sumo.sumo_helpers import NETS

    root = ET.parse(NETS / f"{net}.edg.xml").getroot()
    return next(e.get("shape") for e in root.iter("edge") if e.get("id") == edge)
