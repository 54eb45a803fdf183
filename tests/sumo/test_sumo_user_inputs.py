"""A user's own SUMO inputs: a .sumocfg, paths relative to the scenario file, SUMO's outputs in the run folder."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.cli import main
from cosim.errors import CosimError
from cosim.runs import scenario_hash
from cosim.scenario import load_scenario
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import SumoRoadConfig, TrafficConfig
from tests.sumo.osm_nets import exit_ramp
from tests.sumo.sumo_helpers import NETS, REPO

SCENARIOS = REPO / "scenarios"


@pytest.fixture(scope="module")
def ramp(tmp_path_factory):
    return exit_ramp(tmp_path_factory.mktemp("ramp"))


def _sumocfg(folder: Path, built, begin: float = 1.0) -> Path:
    """A user's configuration beside copies of the net and routes (relative names, as SUMO users write them)."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in (built.net, built.routes):
        shutil.copy(f, folder / f.name)
    (folder / "extra.add.xml").write_text('<additional><vType id="slow_t" maxSpeed="10"/></additional>')
    cfg = folder / "user.sumocfg"
    cfg.write_text(f"""<configuration>
    <input>
        <net-file value="{built.net.name}"/>
        <route-files value="{built.routes.name}"/>
        <additional-files value="extra.add.xml"/>
    </input>
    <time><begin value="{begin}"/></time>
</configuration>
""")
    return cfg


def test_sumocfg_ego_is_a_vehicle_of_the_configuration(ramp, tmp_path):
    cfg = _sumocfg(tmp_path / "user", ramp)
    road = SumoRoadConfig(sumocfg=cfg, ego_id="car7", traffic=TrafficConfig(enabled=False))
    with SumoBridge(road, 0.05, 0) as bridge:
        import libsumo

        t_depart = libsumo.simulation.getTime()
        planned = [span.lane_id for span in bridge.route.lanes]
        assert bridge.ego_id == "car7" and bridge.last.t_s == 0.0
        assert "slow_t" in libsumo.vehicletype.getIDList()  # the additional file was loaded
        s = [bridge.last.s_m]
        for _ in range(40):
            s.append(bridge.step().s_m)
            bridge.set_lateral(0.0, 0.0)
    assert t_depart == pytest.approx(3.05, abs=0.051)  # its depart time (3 s) from begin = 1 s
    assert planned == ["main_a_1", "main_a_0", ":b1_0_0", "ramp_0"]  # from its own depart lane 1
    # the first step is SUMO's (lane position → s, shape vs. lane length); from then on the ego is placed
    assert s[1] - s[0] == pytest.approx(0.75, abs=1e-3)
    np.testing.assert_allclose(np.diff(s[1:]), 0.75, atol=1e-9)


def test_sumocfg_ego_added_on_a_named_route(ramp, tmp_path):
    cfg = _sumocfg(tmp_path / "user", ramp, begin=0.0)
    road = SumoRoadConfig(sumocfg=cfg, route_id="main_route", start_lane=1, start_offset_m=20.0,
                          traffic=TrafficConfig(enabled=False))
    with SumoBridge(road, 0.05, 0) as bridge:
        assert bridge.ego_id == "ego" and bridge.last.s_m == pytest.approx(20.0, abs=1e-3)
        assert bridge.last.lane_id == "main_a_1"


def test_sumocfg_errors(ramp, tmp_path):
    cfg = _sumocfg(tmp_path / "user", ramp)
    with pytest.raises(CosimError, match=r"road.ego_id: vehicle 'nobody' is not in the route files"):
        SumoBridge(SumoRoadConfig(sumocfg=cfg, ego_id="nobody", traffic=TrafficConfig(enabled=False)), 0.05, 0).start()
    bad = tmp_path / "bad.sumocfg"
    bad.write_text('<configuration><input><net-file value="missing.net.xml"/></input></configuration>')
    with pytest.raises(CosimError, match=r"road.sumocfg: .*bad.sumocfg names net-file 'missing.net.xml'"):
        SumoBridge(SumoRoadConfig(sumocfg=bad), 0.05, 0).start()
    with pytest.raises(ValueError, match="either net"):
        SumoRoadConfig(net=ramp.net, sumocfg=cfg)


def _user_folder(tmp_path: Path, built, extra_road: dict | None = None) -> Path:
    """A user's folder: scenario.yaml + nets/<net> + nets/<routes>, paths relative to the scenario."""
    folder = tmp_path / "my_study"
    (folder / "nets").mkdir(parents=True)
    for f in (built.net, built.routes):
        shutil.copy(f, folder / "nets" / f.name)
    road = {"kind": "sumo", "net": f"nets/{built.net.name}", "routes": f"nets/{built.routes.name}",
            "route_id": "ramp_route", "start_lane": 1, "traffic": {"enabled": False}, **(extra_road or {})}
    doc = {"name": "my_ramp", "duration_s": 20.0, "initial_state": {"e_y": 0.3, "e_psi": 0.0}, "road": road,
           "controller": {"kind": "mpc"}}
    (folder / "scenario.yaml").write_text(yaml.safe_dump(doc))
    return folder


def test_paths_resolve_relative_to_the_scenario_file_from_any_directory(ramp, tmp_path):
    folder = _user_folder(tmp_path, ramp)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(folder / "scenario.yaml"), "--out", "out"],
                          cwd=elsewhere, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    doc = json.loads((elsewhere / "out" / "metrics.json").read_text())
    assert not doc["episodes"][0]["diverged"] and doc["episodes"][0]["max_abs_ey"] == pytest.approx(0.3, abs=0.01)


def test_missing_relative_net_names_the_places_looked_at(tmp_path):
    (tmp_path / "s.yaml").write_text("road: {kind: sumo, net: nets/none.net.xml}\n")
    sc = load_scenario(tmp_path / "s.yaml")
    with pytest.raises(CosimError, match=rf"road.net: file nets/none.net.xml does not exist \(looked at {tmp_path}"):
        SumoBridge(sc.road, 0.05, 0).start()


def test_bundled_net_found_from_a_scenario_anywhere(tmp_path):
    (tmp_path / "s.yaml").write_text("road: {kind: sumo, net: sumo_nets/wet_curve_osm.net.xml}\n")
    sc = load_scenario(tmp_path / "s.yaml")
    assert sc.road.base_dir == tmp_path.resolve()
    assert sc.road.net_path() == (NETS / "wet_curve_osm.net.xml").resolve()


BUNDLED_SUMO = ["wet_curve", "icy_curve", "blackout", "spoofed", "rain_onset", "sumo/nominal_straight"]


@pytest.mark.parametrize("name", BUNDLED_SUMO)
def test_new_road_fields_stay_out_of_the_dump_at_their_defaults(name):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    dumped = sc.model_dump(mode="json")["road"]
    assert set(dumped) == {"kind", "net", "routes", "route_id", "start_offset_m", "gui", "traffic",
                           "weather"}
    moved = load_scenario(SCENARIOS / f"{name}.yaml", ["road.start_lane=0", "road.curvature.method=spline"])
    assert scenario_hash(moved) != scenario_hash(sc)  # a field set away from its default is in the hash


def test_fcd_and_tripinfo_in_the_run_folder_show_the_lateral_motion(tmp_path):
    out = tmp_path / "run"
    sets = ["controller.kind=mpc", "v2x.enabled=false", "duration_s=8", "road.sumo_outputs=[fcd, tripinfo]",
            "initial_state.e_y=0.4"]
    assert main(["run", str(SCENARIOS / "wet_curve.yaml"), "--out", str(out), *[a for s in sets for a in
                                                                              ("--set", s)]]) == 0
    assert (out / "sumo_tripinfo.xml").is_file()
    header, *rows = (out / "trace.csv").read_text().splitlines()
    cols = header.split(",")
    trace = {round(float(r.split(",")[cols.index("t")]), 2): float(r.split(",")[cols.index("e_y")]) for r in rows}
    sc = load_scenario(SCENARIOS / "wet_curve.yaml", sets)
    with SumoBridge(sc.road.model_copy(update={"traffic": TrafficConfig(enabled=False)}), 0.05, 0) as bridge:
        route, t0 = bridge.route, None
    root = ET.parse(out / "sumo_fcd.xml").getroot()
    got = []
    for step in root.iter("timestep"):
        ego = next((v for v in step.iter("vehicle") if v.get("id") == "ego"), None)
        if ego is None:
            continue
        t0 = float(step.get("time")) if t0 is None else t0
        t = round(float(step.get("time")) - t0, 2)
        _, e_y = route.project(float(ego.get("x")), float(ego.get("y")))
        if t in trace and t > 0.0:
            got.append((e_y, trace[t]))
    got = np.array(got)
    assert len(got) > 100 and np.abs(got[:, 1]).max() > 0.1
    # SUMO's own record of the ego is the plant's lateral offset (to the 1e-4 m FCD precision and chord sagitta)
    assert np.abs(got[:, 0] - got[:, 1]).max() < 0.01
    assert math.isclose(got[0, 1], 0.4, abs_tol=0.05)
