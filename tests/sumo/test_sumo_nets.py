"""The committed nets rebuild byte-identically, load in SUMO, and have the documented layout."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cosim.sumo.bridge import SumoBridge
from tests.sumo.sumo_helpers import NETS, REPO, profile, road

NAMES = ("straight", "wet_curve", "s_curve")
OSM_NAMES = ("wet_curve_osm", "s_curve_osm")  # sparse, noisy copies (a vertex every 10-30 m, 1 cm)
STRESS_NAMES = ("curve_r40", "curve_r60", "curve_r90", "curve_r120", "curve_r200")  # the stress maps' bends


def test_build_reproduces_committed_files(tmp_path):
    subprocess.run([sys.executable, str(NETS / "build.py"), "--out", str(tmp_path)], check=True, cwd=REPO,
                   capture_output=True)
    for name in NAMES + OSM_NAMES + STRESS_NAMES:
        for suffix in (".nod.xml", ".edg.xml", ".rou.xml", ".flows.rou.xml", ".profile.json", ".net.xml"):
            built, committed = tmp_path / f"{name}{suffix}", NETS / f"{name}{suffix}"
            assert built.read_bytes() == committed.read_bytes(), f"{committed.name} is stale: run sumo_nets/build.py"


@pytest.mark.parametrize("name", NAMES)
def test_net_built_with_precision_4_and_dense_shapes(name):
    root = ET.parse(NETS / f"{name}.net.xml").getroot()
    text = (NETS / f"{name}.net.xml").read_text()
    assert '<precision value="4"/>' in text and "max-segment-length" not in text
    for lane in root.iter("lane"):
        pts = np.array([[float(c) for c in p.split(",")] for p in lane.get("shape").split()])
        seg = np.hypot(*np.diff(pts, axis=0).T)
        if len(seg) > 2 and not lane.get("id").startswith(":"):  # curved edges: sampled about every metre
            assert np.median(seg) <= 1.0 + 1e-3


@pytest.mark.parametrize(("name", "min_length_m"), [("straight", 6500.0), ("wet_curve", 1500.0), ("s_curve", 1500.0)])
def test_net_loads_and_route_spans_junction_lanes(name, min_length_m):
    with SumoBridge(road(name), 0.05, 0) as bridge:
        route = bridge.route
    prof = profile(name)
    assert route.length_m >= min_length_m
    assert route.length_m == pytest.approx(prof["length_m"], abs=0.01)
    internal = [span for span in route.lanes if span.internal]
    normal = [span.edge_id for span in route.lanes if not span.internal]
    assert normal == [e["edge_id"] for e in prof["edges"]]
    assert len(internal) == len(normal) - 1  # one junction lane between consecutive edges
    assert all(a.s1_m == pytest.approx(b.s0_m) for a, b in zip(route.lanes, route.lanes[1:], strict=False))


def test_s_curve_side_road_junction_has_a_real_internal_lane():
    with SumoBridge(road("s_curve"), 0.05, 0) as bridge:
        lengths = [span.s1_m - span.s0_m for span in bridge.route.lanes if span.internal]
    assert max(lengths) > 5.0


@pytest.mark.parametrize("name", STRESS_NAMES)
def test_stress_curve_loads_with_its_bend_on_the_curve_edge(name):
    with SumoBridge(road(name), 0.05, 0) as bridge:
        route = bridge.route
    prof = profile(name)
    assert route.length_m == pytest.approx(prof["length_m"], abs=0.01)
    assert [span.edge_id for span in route.lanes if not span.internal] == ["approach", "curve", "exit"]
    arc = next(p for p in prof["pieces"] if p["kind"] == "arc")
    curve = next(span for span in route.lanes if span.edge_id == "curve")
    assert curve.s0_m < arc["s0_m"] < arc["s1_m"] < curve.s1_m
