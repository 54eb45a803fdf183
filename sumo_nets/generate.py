"""Plain-XML SUMO sources for the project's nets, generated from road segments.

Plain SUMO XML has no clothoid, so the road is described here as a sequence of
segments (straight, clothoid κ0→κ1, circular arc) and sampled into dense shape
points (≈1 m apart) by integrating the heading θ(s) = θ0 + ∫κ ds and the
position (x, y) = ∫(cos θ, sin θ) ds. netconvert (``build.py``) then turns the
sources into ``*.net.xml`` with ``--precision 4``.

Edges are split only on straight pieces, so the junctions (priority,
straight-through) and their internal lanes stay on straights and do not
disturb the curvature of the arcs and clothoids. Every edge has one lane with
``spreadType="center"``: the lane centre line *is* the generated centre line, so
the analytic curvature profile written beside each net applies to the lane.

Run ``python sumo_nets/build.py`` rather than this module.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SAMPLE_SPACING_M = 1.0
_FINE_STEP_M = 0.01  # position integration step inside curved segments


@dataclass(frozen=True)
class Straight:
    """A straight piece of ``length_m``."""

    length_m: float

    def curvature_bounds(self) -> tuple[float, float]:
        """Curvature at start and end (1/m)."""
        return 0.0, 0.0

    @property
    def curved(self) -> bool:
        """Whether the piece needs dense shape points."""
        return False


@dataclass(frozen=True)
class Clothoid:
    """A clothoid (Euler spiral) of ``length_m``, curvature linear from ``kappa0_per_m`` to ``kappa1_per_m``."""

    length_m: float
    kappa0_per_m: float
    kappa1_per_m: float

    def curvature_bounds(self) -> tuple[float, float]:
        """Curvature at start and end (1/m)."""
        return self.kappa0_per_m, self.kappa1_per_m

    @property
    def curved(self) -> bool:
        """Whether the piece needs dense shape points."""
        return True


@dataclass(frozen=True)
class Arc:
    """A circular arc of signed ``radius_m`` (> 0 turns left) through ``angle_deg`` (> 0)."""

    radius_m: float
    angle_deg: float

    @property
    def length_m(self) -> float:
        """Arc length (m)."""
        return abs(self.radius_m) * math.radians(self.angle_deg)

    def curvature_bounds(self) -> tuple[float, float]:
        """Curvature at start and end (1/m)."""
        return 1.0 / self.radius_m, 1.0 / self.radius_m

    @property
    def curved(self) -> bool:
        """Whether the piece needs dense shape points."""
        return True


Segment = Straight | Clothoid | Arc


@dataclass(frozen=True)
class EdgeSpec:
    """One SUMO edge: an id and its segments; it must start and end on a straight piece."""

    edge_id: str
    segments: tuple[Segment, ...]


@dataclass(frozen=True)
class FlowSpec:
    """A background-vehicle flow on ``ego_route``."""

    flow_id: str
    vtype: str
    vehs_per_hour: float


@dataclass(frozen=True)
class SideRoad:
    """A straight minor road of ``length_m`` joining the main road at boundary node ``node_index``.

    ``angle_deg`` is the direction of travel on the side road relative to the main
    road's heading at that node (-90: it drives rightwards, i.e. joins from the
    left). It gives the junction a real
    shape, so the main road's internal lane there has a length.
    """

    edge_id: str
    node_index: int
    length_m: float = 100.0
    angle_deg: float = -90.0


@dataclass(frozen=True)
class Sparse:
    """OSM-like shapes: a vertex every ``spacing_m`` (uniform draw), N(0, ``noise_m``) on every shape point
    between the nodes, coordinates rounded to ``precision`` decimals (netconvert's default 1 cm)."""

    spacing_m: tuple[float, float] = (10.0, 30.0)
    noise_m: float = 0.01
    seed: int = 0
    precision: int = 2


@dataclass(frozen=True)
class NetSpec:
    """A one-way, one-lane road made of edges, with its background flows and minor side roads."""

    name: str
    edges: tuple[EdgeSpec, ...]
    flows: tuple[FlowSpec, ...]
    side_roads: tuple[SideRoad, ...] = ()
    speed_limit_mps: float = 22.22
    lane_width_m: float = 3.5
    sparse: Sparse | None = None  # None: dense shapes (a point every ~1 m, 0.1 mm)


@dataclass(frozen=True)
class SampledEdge:
    """Shape points of one edge and the analytic curvature pieces along it."""

    edge_id: str
    points: np.ndarray  # (n, 2) x, y in m
    pieces: tuple[dict, ...]  # {kind, s0_m, s1_m, kappa0_per_m, kappa1_per_m}, s from the route start


def _heading(seg: Segment, theta0: float, s: np.ndarray) -> np.ndarray:
    """θ(s) inside ``seg`` for local arc length ``s`` (rad)."""
    k0, k1 = seg.curvature_bounds()
    return theta0 + k0 * s + (k1 - k0) * s**2 / (2.0 * seg.length_m)


def _integrate(seg: Segment, x0: float, y0: float, theta0: float) -> tuple[np.ndarray, float]:
    """Sample ``seg`` every ≈``SAMPLE_SPACING_M``; returns points after the start point and the end heading."""
    length = seg.length_m
    if not seg.curved:
        end = np.array([[x0 + length * math.cos(theta0), y0 + length * math.sin(theta0)]])
        return end, theta0
    n_fine = max(int(math.ceil(length / _FINE_STEP_M)), 2)
    s_fine = np.linspace(0.0, length, n_fine + 1)
    th = _heading(seg, theta0, s_fine)
    h = s_fine[1] - s_fine[0]
    # cumulative trapezoid of (cos θ, sin θ): error O(h² κ²) ≪ the 0.1 mm output precision
    dx = np.concatenate([[0.0], np.cumsum(0.5 * h * (np.cos(th[1:]) + np.cos(th[:-1])))])
    dy = np.concatenate([[0.0], np.cumsum(0.5 * h * (np.sin(th[1:]) + np.sin(th[:-1])))])
    n_out = max(int(math.ceil(length / SAMPLE_SPACING_M)), 1)
    idx = np.round(np.linspace(0, n_fine, n_out + 1)).astype(int)[1:]
    pts = np.column_stack([x0 + dx[idx], y0 + dy[idx]])
    return pts, float(th[-1])


def sample_net(spec: NetSpec) -> tuple[SampledEdge, ...]:
    """Integrate all edges of ``spec`` from (0, 0) heading east.

    Returns
    -------
    tuple of SampledEdge
        Dense shape points per edge (first point = start node) and the analytic
        curvature pieces with arc length measured from the route start.
    """
    x, y, theta, s = 0.0, 0.0, 0.0, 0.0
    out = []
    rng = np.random.default_rng(spec.sparse.seed) if spec.sparse else None
    for edge in spec.edges:
        if not isinstance(edge.segments[0], Straight) or not isinstance(edge.segments[-1], Straight):
            raise ValueError(f"edge {edge.edge_id}: must start and end with a Straight (junctions on straights)")
        pts = [np.array([[x, y]])]
        pieces = []
        for seg in edge.segments:
            seg_pts, theta = _integrate(seg, x, y, theta)
            pts.append(seg_pts)
            x, y = float(seg_pts[-1, 0]), float(seg_pts[-1, 1])
            k0, k1 = seg.curvature_bounds()
            kind = type(seg).__name__.lower()
            pieces.append({"kind": kind, "s0_m": s, "s1_m": s + seg.length_m, "kappa0_per_m": k0, "kappa1_per_m": k1})
            s += seg.length_m
        points = np.vstack(pts)
        if spec.sparse is not None:
            points = _sparsify(points, spec.sparse, rng)
        out.append(SampledEdge(edge.edge_id, points, tuple(pieces)))
    return tuple(out)


def sample_segments(segments, x0_m: float = 0.0, y0_m: float = 0.0, theta0_rad: float = 0.0,
                    sparse: Sparse | None = None, rng: np.random.Generator | None = None):
    """Shape points of a chain of segments from (x0, y0) heading θ0: dense (≈1 m), or OSM-like if ``sparse``.

    Returns (points (n, 2) including the start point, end heading in rad).
    """
    x, y, theta = x0_m, y0_m, theta0_rad
    pts = [np.array([[x, y]])]
    for seg in segments:
        seg_pts, theta = _integrate(seg, x, y, theta)
        pts.append(seg_pts)
        x, y = float(seg_pts[-1, 0]), float(seg_pts[-1, 1])
    points = np.vstack(pts)
    if sparse is not None:
        points = _sparsify(points, sparse, rng if rng is not None else np.random.default_rng(sparse.seed))
    return points, theta


def _sparsify(points: np.ndarray, sparse: Sparse, rng: np.random.Generator) -> np.ndarray:
    """Resample an edge's dense shape at random spacing and add noise to the points between its nodes.

    Points are interpolated on the 1 m chords (off the true curve by ≤ 1/(8R) m, 2 mm at R = 60 m).
    """
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    lo, hi = sparse.spacing_m
    targets = [0.0]
    while True:
        nxt = targets[-1] + rng.uniform(lo, hi)
        if nxt > s[-1] - 0.5 * lo:
            break
        targets.append(nxt)
    targets.append(float(s[-1]))
    u = np.asarray(targets)
    out = np.column_stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])])
    out[1:-1] += rng.normal(0.0, sparse.noise_m, size=(len(u) - 2, 2))
    return out


def _fmt(v: float, precision: int = 4) -> str:
    return f"{v:.{precision}f}"


def _side_start(side: SideRoad, edges: tuple[SampledEdge, ...]) -> np.ndarray:
    """Far end of a side road: from its junction node, against the side road's direction."""
    node = edges[side.node_index - 1].points[-1]
    before = edges[side.node_index - 1].points[-2]
    heading = math.atan2(node[1] - before[1], node[0] - before[0])
    into = heading + math.radians(side.angle_deg)  # direction of travel into the junction
    return node - side.length_m * np.array([math.cos(into), math.sin(into)])


def nodes_xml(spec: NetSpec, edges: tuple[SampledEdge, ...]) -> str:
    """The ``*.nod.xml`` text: one priority node at each edge boundary, one per side-road end."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<nodes>"]
    ends = [edges[0].points[0]] + [e.points[-1] for e in edges]
    for i, p in enumerate(ends):
        lines.append(f'    <node id="n{i}" x="{_fmt(p[0])}" y="{_fmt(p[1])}" type="priority"/>')
    for side in spec.side_roads:
        p = _side_start(side, edges)
        lines.append(f'    <node id="{side.edge_id}_end" x="{_fmt(p[0])}" y="{_fmt(p[1])}" type="priority"/>')
    lines.append("</nodes>")
    return "\n".join(lines) + "\n"


def edges_xml(spec: NetSpec, edges: tuple[SampledEdge, ...]) -> str:
    """The ``*.edg.xml`` text with dense shapes (one lane, centre spread); the main road has priority."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<edges>"]
    common = f'numLanes="1" speed="{spec.speed_limit_mps}" width="{spec.lane_width_m}" spreadType="center"'
    digits = spec.sparse.precision if spec.sparse else 4
    for i, e in enumerate(edges):
        shape = " ".join(f"{_fmt(p[0], digits)},{_fmt(p[1], digits)}" for p in e.points)
        lines.append(f'    <edge id="{e.edge_id}" from="n{i}" to="n{i + 1}" priority="2" {common} shape="{shape}"/>')
    for side in spec.side_roads:
        lines.append(
            f'    <edge id="{side.edge_id}" from="{side.edge_id}_end" to="n{side.node_index}" priority="1" {common}/>'
        )
    lines.append("</edges>")
    return "\n".join(lines) + "\n"


# Background vehicles are always faster than the ego (15 m/s, speed mode 0, which
# would otherwise run into them): speedFactor ≥ 0.75 of the 22.22 m/s limit.
_VTYPES = """    <vType id="ego" vClass="passenger" length="4.5" width="1.8" maxSpeed="50" accel="5" decel="9"
           sigma="0"/>
    <vType id="bg_car" vClass="passenger" length="4.5" width="1.8" maxSpeed="40" speedFactor="normc(0.9,0.05,0.75,1.0)">
        <param key="has.friction.device" value="true"/>
    </vType>
    <vType id="bg_truck" vClass="truck" length="12" width="2.5" maxSpeed="20" speedFactor="normc(0.85,0.05,0.75,1.0)">
        <param key="has.friction.device" value="true"/>
    </vType>
"""


def routes_xml(spec: NetSpec) -> str:
    """The ``*.rou.xml`` text: vTypes and the route ``ego_route`` over all edges."""
    route_edges = " ".join(e.edge_id for e in spec.edges)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<routes>\n'
        + _VTYPES
        + f'    <route id="ego_route" edges="{route_edges}"/>\n</routes>\n'
    )


def flows_xml(spec: NetSpec) -> str:
    """The ``*.flows.rou.xml`` text: background flows on ``ego_route`` (loaded only when traffic flows are on)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    for f in spec.flows:
        lines.append(
            f'    <flow id="{f.flow_id}" type="{f.vtype}" route="ego_route" begin="0" end="86400" '
            f'vehsPerHour="{f.vehs_per_hour}" departLane="best" departSpeed="max"/>'
        )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def profile_json(spec: NetSpec, edges: tuple[SampledEdge, ...]) -> str:
    """Analytic curvature profile: pieces (s0, s1, κ0, κ1; linear in s) and edge spans, for tests."""
    pieces = [p for e in edges for p in e.pieces]
    spans = []
    for e in edges:
        spans.append({"edge_id": e.edge_id, "s0_m": e.pieces[0]["s0_m"], "s1_m": e.pieces[-1]["s1_m"]})
    doc = {
        "net": spec.name,
        "note": "kappa linear in s within each piece; s along the generated centre line from the route start",
        "length_m": pieces[-1]["s1_m"],
        "pieces": pieces,
        "edges": spans,
    }
    return json.dumps(doc, indent=1) + "\n"


def _flows(scale: float = 1.0) -> tuple[FlowSpec, ...]:
    return (FlowSpec("bg_cars", "bg_car", 600 * scale), FlowSpec("bg_trucks", "bg_truck", 120 * scale))


def net_specs() -> tuple[NetSpec, ...]:
    """The project's nets: ``straight``, ``wet_curve``, ``s_curve`` and the sparse ``*_osm`` copies of the curves."""
    straight = NetSpec(
        "straight",
        (EdgeSpec("road_a", (Straight(3250.0),)), EdgeSpec("road_b", (Straight(3250.0),))),
        _flows(),
    )
    k60 = 1.0 / 60.0
    wet_curve = NetSpec(
        "wet_curve",
        (
            EdgeSpec("approach", (Straight(280.0),)),
            EdgeSpec(
                "curve",
                (Straight(20.0), Clothoid(60.0, 0.0, k60), Arc(60.0, 90.0), Clothoid(60.0, k60, 0.0), Straight(20.0)),
            ),
            EdgeSpec("exit", (Straight(1200.0),)),
        ),
        _flows(),
    )
    k150, k80, k200 = 1.0 / 150.0, -1.0 / 80.0, 1.0 / 200.0
    s_curve = NetSpec(
        "s_curve",
        (
            EdgeSpec("approach", (Straight(200.0),)),
            EdgeSpec(
                "bend_s",  # S-bend: left R=150, reversing clothoid, right R=80
                (
                    Straight(20.0),
                    Clothoid(50.0, 0.0, k150),
                    Arc(150.0, 40.0),
                    Clothoid(70.0, k150, k80),
                    Arc(-80.0, 60.0),
                    Clothoid(40.0, k80, 0.0),
                    Straight(20.0),
                ),
            ),
            EdgeSpec("middle", (Straight(150.0),)),
            EdgeSpec("bend_wide", (Straight(20.0), Clothoid(50.0, 0.0, k200), Arc(200.0, 35.0),
                                   Clothoid(50.0, k200, 0.0), Straight(20.0))),
            EdgeSpec("exit", (Straight(800.0),)),
        ),
        _flows(),
        side_roads=(SideRoad("side_road", node_index=3),),
    )
    # the same roads as OpenStreetMap has them: a vertex every 10-30 m, 1 cm noise, 1 cm precision
    wet_curve_osm = NetSpec("wet_curve_osm", wet_curve.edges, _flows(), sparse=Sparse(seed=15))
    s_curve_osm = NetSpec("s_curve_osm", s_curve.edges, _flows(), side_roads=s_curve.side_roads,
                          sparse=Sparse(seed=16))
    return straight, wet_curve, s_curve, wet_curve_osm, s_curve_osm


@dataclass(frozen=True)
class CurveSpec:
    """A parametric test curve: a straight approach, one left bend of radius ``radius_m``, a straight exit.

    The bend is its own edge ``curve`` (so a scenario's weather ``surface`` event with
    ``edges: [curve]`` sets its friction, SUMO keeping friction per lane): ``lead_m`` of
    straight, a clothoid 0 → 1/R over ``clothoid_m``, an arc of length ``arc_m`` (its angle
    follows from R), the clothoid back to 0 and ``lead_m`` of straight. ``approach`` and
    ``exit`` are straight edges of ``approach_m`` and ``exit_m``. No background flows (the
    stress maps run without traffic); the net is named ``curve_r<R>`` (R in whole metres).
    """

    radius_m: float
    arc_m: float = 60.0
    clothoid_m: float = 30.0
    lead_m: float = 10.0
    approach_m: float = 100.0
    exit_m: float = 300.0

    def __post_init__(self) -> None:
        if not 10.0 <= self.radius_m <= 5000.0 or self.radius_m != round(self.radius_m):
            raise ValueError(f"radius_m: expected a whole number of metres in [10, 5000], got {self.radius_m}")
        for name in ("arc_m", "clothoid_m", "lead_m", "approach_m", "exit_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: expected > 0, got {getattr(self, name)}")
        if math.degrees(self.arc_m / self.radius_m) + math.degrees(self.clothoid_m / self.radius_m) >= 180.0:
            raise ValueError(f"arc_m: a bend of {self.arc_m} m at R = {self.radius_m} m turns 180° or more")

    @property
    def name(self) -> str:
        """The net's file stem."""
        return f"curve_r{int(self.radius_m)}"

    @property
    def curve_s_m(self) -> tuple[float, float]:
        """Route positions (s0, s1) of the ``curve`` edge."""
        return self.approach_m, self.approach_m + 2.0 * (self.lead_m + self.clothoid_m) + self.arc_m

    def net(self) -> NetSpec:
        """The NetSpec of this curve."""
        k = 1.0 / self.radius_m
        bend = (Straight(self.lead_m), Clothoid(self.clothoid_m, 0.0, k),
                Arc(self.radius_m, math.degrees(self.arc_m / self.radius_m)),
                Clothoid(self.clothoid_m, k, 0.0), Straight(self.lead_m))
        return NetSpec(self.name, (EdgeSpec("approach", (Straight(self.approach_m),)), EdgeSpec("curve", bend),
                                   EdgeSpec("exit", (Straight(self.exit_m),))), ())


# the stress maps' curves (scenarios/stress/): at 15 m/s they need 5.6 to 1.1 m/s² (μ 0.57 to 0.11)
STRESS_RADII_M = (40, 60, 90, 120, 200)


def stress_specs() -> tuple[NetSpec, ...]:
    """The ``curve_r<R>`` nets of ``STRESS_RADII_M``."""
    return tuple(CurveSpec(float(r)).net() for r in STRESS_RADII_M)


def all_specs() -> tuple[NetSpec, ...]:
    """Every net built into this folder: the project's nets and the stress curves."""
    return net_specs() + stress_specs()


def write_sources(out_dir: Path, specs: tuple[NetSpec, ...] | None = None) -> list[Path]:
    """Write every net's XML sources and curvature profile into ``out_dir``; returns the ``*.edg.xml`` paths."""
    written = []
    for spec in all_specs() if specs is None else specs:
        edges = sample_net(spec)
        files = {
            f"{spec.name}.nod.xml": nodes_xml(spec, edges),
            f"{spec.name}.edg.xml": edges_xml(spec, edges),
            f"{spec.name}.rou.xml": routes_xml(spec),
            f"{spec.name}.flows.rou.xml": flows_xml(spec),
            f"{spec.name}.profile.json": profile_json(spec, edges),
        }
        for name, text in files.items():
            (out_dir / name).write_text(text, encoding="utf-8")
        written.append(out_dir / f"{spec.name}.edg.xml")
    return written


if __name__ == "__main__":
    for p in write_sources(Path(__file__).resolve().parent):
        print(p)
