"""`cosim netcheck`: length, lanes, κ(s) plot, tightest curves and the speed μ g allows on each."""

from __future__ import annotations

import json
import math

import pytest

from cosim.cli import main
from tests.sumo.osm_nets import exit_ramp, lane_drop
from tests.sumo.sumo_helpers import NETS, profile


def test_netcheck_on_the_sparse_wet_curve(tmp_path, capsys):
    plot = tmp_path / "k.png"
    assert main(["netcheck", str(NETS / "wet_curve_osm.net.xml"), "--mu", "0.5", "--plot", str(plot), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["route"] == "ego_route" and doc["edges"] == ["approach", "curve", "exit"]
    assert doc["length_m"] == pytest.approx(profile("wet_curve")["length_m"], rel=2e-4)
    assert doc["lanes"] == ["approach_0", "curve_0", "exit_0"] and doc["lane_changes"] == 0
    (curve, *rest) = doc["curves"]
    assert curve["edge_id"] == "curve" and curve["radius_min_m"] == pytest.approx(60.0, rel=0.05)
    assert curve["v_max_mps"] == pytest.approx(math.sqrt(0.5 * 9.81 / abs(curve["kappa_peak_per_m"])), rel=1e-12)
    assert curve["v_max_mps"] == pytest.approx(math.sqrt(0.5 * 9.81 * 60.0), rel=0.03)
    assert 300.0 - 10.0 < curve["s0_m"] < 300.0 + 10.0 and 514.2 - 10.0 < curve["s1_m"] < 514.2 + 10.0
    assert all(abs(c["kappa_peak_per_m"]) < 0.1 * abs(curve["kappa_peak_per_m"]) for c in rest)  # no phantom curves
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_netcheck_lists_lane_changes_and_curves_of_a_multilane_route(tmp_path, capsys):
    built = lane_drop(tmp_path)
    assert main(["netcheck", str(built.net), "--routes", str(built.routes), "--route", "drop_route",
                 "--plot", str(tmp_path / "p.png")]) == 0
    text = capsys.readouterr().out
    assert "lanes (1 lane changes): in3_0 in3_1 bend2_0 out2_0" in text
    assert "route drop_route: 3 edges" in text and " left " in text


def test_netcheck_with_edges_and_text_report(tmp_path, capsys):
    built = exit_ramp(tmp_path)
    assert main(["netcheck", str(built.net), "--edges", "main_a", "ramp", "--start-lane", "1", "--json",
                 "--plot", str(tmp_path / "p.png")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["lane_changes"] == 1 and doc["lanes"] == ["main_a_1", "main_a_0", "ramp_0"]
    assert any(c["edge_id"] == "ramp" and c["kappa_peak_per_m"] < 0 for c in doc["curves"])


def test_netcheck_errors_exit_2(tmp_path, capsys):
    assert main(["netcheck", str(tmp_path / "none.net.xml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    built = exit_ramp(tmp_path)
    assert main(["netcheck", str(built.net), "--edges", "main_b", "main_a", "--plot", str(tmp_path / "p.png")]) == 2
    assert "has no connection to 'main_a'" in capsys.readouterr().err
