"""Every user-caused or SUMO failure surfaces as CosimError with a message naming what is wrong."""

from __future__ import annotations

import shutil

import libsumo
import pytest
from pydantic import ValidationError

from cosim.errors import CosimError
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.config import SumoRoadConfig
from cosim.weather import SurfaceEvent, WeatherTimeline
from tests.sumo.sumo_helpers import NETS, road


def _net_in(tmp_path, text: str):
    (tmp_path / "broken.net.xml").write_text(text)
    shutil.copy(NETS / "wet_curve.rou.xml", tmp_path / "broken.rou.xml")
    return SumoRoadConfig(net=tmp_path / "broken.net.xml", traffic={"enabled": False})


def test_missing_net():
    with pytest.raises(CosimError, match=r"road\.net: file .*nope\.net\.xml does not exist"):
        SumoBridge(road("nope"), 0.05, 0).start()


@pytest.mark.parametrize(("text", "match"), [
    ('<net version="1.20"><edge id="x"', "not well-formed XML"),  # would segfault libsumo
    ("<routes/>", "has <routes> at its root"),
    ('<net version="1.20"><edge id="e"><lane id="e_0" index="0" speed="1" length="10"/></edge></net>',
     "SUMO could not load"),
])
def test_invalid_net(tmp_path, text, match):
    with pytest.raises(CosimError, match=match):
        SumoBridge(_net_in(tmp_path, text), 0.05, 0).start()
    assert not libsumo.simulation.isLoaded()


def test_unknown_route_id():
    with pytest.raises(CosimError, match=r"road\.route_id: route 'nope' is not defined .*\['ego_route'\]"):
        SumoBridge(road("wet_curve", route_id="nope"), 0.05, 0).start()
    assert not libsumo.simulation.isLoaded()


def test_start_offset_beyond_route():
    with pytest.raises(CosimError, match=r"road\.start_offset_m: 5000.0 m is beyond route"):
        SumoBridge(road("wet_curve", start_offset_m=5000.0), 0.05, 0).start()


def test_unknown_weather_edge():
    weather = WeatherTimeline(events=(SurfaceEvent(t_s=0.0, state="ice", edges=("bridge",)),))
    with pytest.raises(CosimError, match=r"road\.weather\.events: edges \['bridge'\] are not in the net"):
        SumoBridge(road("wet_curve", weather=weather), 0.05, 0).start()


def test_ego_leaves_the_network():
    with SumoBridge(road("wet_curve", start_offset_m=1720.0), 0.05, 0) as bridge:
        with pytest.raises(CosimError, match=r"ego left the network at t=.* route 'ego_route' .* 1734\.2 m long"):
            for _ in range(100):
                bridge.step()
                bridge.set_lateral(0.1, 0.0)


def test_ego_driven_off_the_lane_past_the_route_end():
    with SumoBridge(road("wet_curve", start_offset_m=1725.0), 0.05, 0) as bridge:
        with pytest.raises(CosimError, match="ego left the network"):
            for _ in range(100):
                bridge.step()
                bridge.set_lateral(4.0, 0.0)  # off the 3.5 m lane: SUMO would no longer move it


def test_sumo_failing_mid_run():
    with SumoBridge(road("wet_curve"), 0.05, 0) as bridge:
        bridge.step()
        libsumo.close()  # someone closes the simulation underneath the bridge
        with pytest.raises(CosimError, match="SUMO failed at t=0.10 s"):
            bridge.step()
        assert not bridge.running
        with pytest.raises(CosimError, match="not running"):
            bridge.step()


def test_second_bridge_in_one_process():
    with SumoBridge(road("straight"), 0.05, 0):
        with pytest.raises(CosimError, match="only one SumoBridge may be open per process"):
            SumoBridge(road("wet_curve"), 0.05, 0).start()


def test_restart_after_close_with_pending_move_is_clean():
    for _ in range(2):  # a pending moveToXY must not leak into the next simulation
        with SumoBridge(road("wet_curve", start_offset_m=250.0), 0.05, 0) as bridge:
            bridge.step()
            bridge.set_lateral(0.2, 0.0)
            assert bridge.last.s_m == pytest.approx(250.75)


def test_bad_arguments_and_config():
    with pytest.raises(CosimError, match="dt_s"):
        SumoBridge(road("straight"), 0.0, 0)
    with pytest.raises(CosimError, match="seed"):
        SumoBridge(road("straight"), 0.05, -1)
    with pytest.raises(ValidationError):
        SumoRoadConfig(net="sumo_nets/straight.net.xml", speed=3)
    with SumoBridge(road("straight"), 0.05, 0) as bridge:
        with pytest.raises(CosimError, match="finite"):
            bridge.set_lateral(float("nan"), 0.0)
    with pytest.raises(CosimError, match="start"):
        SumoBridge(road("straight"), 0.05, 0).step()
