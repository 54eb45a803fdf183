"""Multi-lane, OSM-style test nets, built by the tests with netconvert from sparse node/edge XML.

Shapes have a vertex every 10–30 m with 1 cm noise and 1 cm precision (as
netconvert writes an OpenStreetMap import); lanes spread from the edge shape
(SUMO's default ``spreadType="right"``: the edge shape is the left border
of its lanes), 3.2 m wide.

``lane_drop``: ``in3`` (3 lanes, 250 m; lane 2, the leftmost, is a bus lane) → ``bend2``
(2 lanes: lane 0 of ``in3``, the rightmost, ends there; 30 m straight, left arc R = 120 m
over 60°, 30 m straight) → ``out2`` (2 lanes, 300 m). Route ``drop_route`` = in3 bend2 out2.

``exit_ramp``: ``main_a`` (2 lanes, 300 m) → ``main_b`` (2 lanes, 300 m) or → ``ramp`` (1 lane:
20 m straight, right arc R = 80 m over 90°, 60 m straight), reached only from lane 0 of
``main_a``. Routes ``ramp_route`` = main_a ramp, ``main_route`` = main_a main_b; vehicle
``car7`` departs at t = 3 s on ``ramp_route`` from lane 1.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sumo_nets.generate import Arc, Sparse, Straight, sample_segments

LANE_WIDTH_M = 3.2
_SPARSE = Sparse(spacing_m=(10.0, 30.0), noise_m=0.01, precision=2)


@dataclass(frozen=True)
class BuiltNet:
    """A test net on disk: the net, its route file, and the analytic arc of its curve."""

    net: Path
    routes: Path
    arc_center_m: tuple[float, float]  # centre of the curve's arc (of the edge shape)
    arc_radius_m: float  # signed, > 0 left, of the edge shape
    curve_edge: str


def _shape(points: np.ndarray) -> str:
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in points)


def _netconvert(folder: Path, name: str, nodes: str, edges: str, connections: str) -> Path:
    (folder / f"{name}.nod.xml").write_text(f'<?xml version="1.0"?>\n<nodes>\n{nodes}</nodes>\n')
    (folder / f"{name}.edg.xml").write_text(f'<?xml version="1.0"?>\n<edges>\n{edges}</edges>\n')
    (folder / f"{name}.con.xml").write_text(f'<?xml version="1.0"?>\n<connections>\n{connections}</connections>\n')
    net = folder / f"{name}.net.xml"
    netconvert = Path(sys.executable).parent / "netconvert"
    cmd = [str(netconvert) if netconvert.exists() else "netconvert", "--node-files", f"{name}.nod.xml",
           "--edge-files", f"{name}.edg.xml", "--connection-files", f"{name}.con.xml", "--output-file", net.name,
           "--no-turnarounds", "true", "--offset.disable-normalization", "true"]
    subprocess.run(cmd, cwd=folder, check=True, capture_output=True)
    return net


_VTYPES = '''    <vType id="ego" vClass="passenger" length="4.5" width="1.8" maxSpeed="50" sigma="0"/>
    <vType id="bus_t" vClass="bus" length="12" width="2.5" maxSpeed="20"/>
'''


def _arc_center(start: np.ndarray, heading: float, radius: float) -> tuple[float, float]:
    return (float(start[0] - radius * math.sin(heading)), float(start[1] + radius * math.cos(heading)))


def lane_drop(folder: Path, seed: int = 7) -> BuiltNet:
    """Build ``lane_drop`` (see the module docstring) in ``folder``."""
    rng = np.random.default_rng(seed)
    p_in, _ = sample_segments([Straight(250.0)], sparse=_SPARSE, rng=rng)
    bend = [Straight(30.0), Arc(120.0, 60.0), Straight(30.0)]
    p_bend, th = sample_segments(bend, 250.0, 0.0, 0.0, sparse=_SPARSE, rng=rng)
    end = p_bend[-1]
    p_out, _ = sample_segments([Straight(300.0)], float(end[0]), float(end[1]), th, sparse=_SPARSE, rng=rng)
    nodes = "".join(f'    <node id="{n}" x="{p[0]:.2f}" y="{p[1]:.2f}" type="priority"/>\n'
                    for n, p in (("a0", p_in[0]), ("a1", p_in[-1]), ("a2", p_bend[-1]), ("a3", p_out[-1])))
    w = f'width="{LANE_WIDTH_M}" speed="27.78"'
    edges = (f'    <edge id="in3" from="a0" to="a1" numLanes="3" {w} shape="{_shape(p_in)}">\n'
             '        <lane index="2" allow="bus"/>\n    </edge>\n'
             f'    <edge id="bend2" from="a1" to="a2" numLanes="2" {w} shape="{_shape(p_bend)}"/>\n'
             f'    <edge id="out2" from="a2" to="a3" numLanes="2" {w} shape="{_shape(p_out)}"/>\n')
    cons = ('    <connection from="in3" to="bend2" fromLane="1" toLane="0"/>\n'
            '    <connection from="in3" to="bend2" fromLane="2" toLane="1"/>\n')
    net = _netconvert(folder, "lane_drop", nodes, edges, cons)
    routes = folder / "lane_drop.rou.xml"
    routes.write_text('<?xml version="1.0"?>\n<routes>\n' + _VTYPES
                      + '    <route id="drop_route" edges="in3 bend2 out2"/>\n</routes>\n')
    return BuiltNet(net, routes, _arc_center(np.array([280.0, 0.0]), 0.0, 120.0), 120.0, "bend2")


def exit_ramp(folder: Path, seed: int = 8) -> BuiltNet:
    """Build ``exit_ramp`` (see the module docstring) in ``folder``."""
    rng = np.random.default_rng(seed)
    p_a, _ = sample_segments([Straight(300.0)], sparse=_SPARSE, rng=rng)
    p_b, _ = sample_segments([Straight(300.0)], 300.0, 0.0, 0.0, sparse=_SPARSE, rng=rng)
    ramp = [Straight(20.0), Arc(-80.0, 90.0), Straight(60.0)]
    p_r, _ = sample_segments(ramp, 300.0, 0.0, 0.0, sparse=_SPARSE, rng=rng)
    nodes = "".join(f'    <node id="{n}" x="{p[0]:.2f}" y="{p[1]:.2f}" type="priority"/>\n'
                    for n, p in (("b0", p_a[0]), ("b1", p_a[-1]), ("b2", p_b[-1]), ("r1", p_r[-1])))
    w = f'width="{LANE_WIDTH_M}" speed="27.78"'
    edges = (f'    <edge id="main_a" from="b0" to="b1" numLanes="2" {w} shape="{_shape(p_a)}"/>\n'
             f'    <edge id="main_b" from="b1" to="b2" numLanes="2" {w} shape="{_shape(p_b)}"/>\n'
             f'    <edge id="ramp" from="b1" to="r1" numLanes="1" {w} shape="{_shape(p_r)}"/>\n')
    cons = ('    <connection from="main_a" to="ramp" fromLane="0" toLane="0"/>\n'
            '    <connection from="main_a" to="main_b" fromLane="0" toLane="0"/>\n'
            '    <connection from="main_a" to="main_b" fromLane="1" toLane="1"/>\n')
    net = _netconvert(folder, "exit_ramp", nodes, edges, cons)
    routes = folder / "exit_ramp.rou.xml"
    routes.write_text('<?xml version="1.0"?>\n<routes>\n' + _VTYPES
                      + '    <route id="ramp_route" edges="main_a ramp"/>\n'
                      + '    <route id="main_route" edges="main_a main_b"/>\n'
                      + '    <vehicle id="car7" type="ego" route="ramp_route" depart="3" departLane="1"'
                      + ' departSpeed="15"/>\n</routes>\n')
    return BuiltNet(net, routes, _arc_center(np.array([320.0, 0.0]), 0.0, -80.0), -80.0, "ramp")
