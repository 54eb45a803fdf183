"""``cosim netcheck NET [--route ID | --edges E ...]``: what a route of a SUMO net asks of the ego.

The tool to run before writing a scenario for a new net: it plans the ego's
lanes along the route (:mod:`cosim.sumo.lanes`), fits κ(s) as the co-simulation
does (:mod:`cosim.sumo.curvature`) and reports the route length, the lanes and
lane changes, the tightest curves and, per curve, the speed above which holding
it needs more lateral acceleration than the road gives,

    a_y = v² |κ| ≤ μ g   ⇔   v ≤ v_max = sqrt(μ g / |κ|_max),

plus a plot of κ(s) (PNG). A curve is a stretch where |κ| exceeds
``curve_kappa_per_m`` (default 1/2000 m⁻¹, R < 2 km).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.errors import CosimError

if TYPE_CHECKING:
    from cosim.sumo.geometry import RouteGeometry

G_MPS2 = 9.81


@dataclass(frozen=True)
class Curve:
    """One curve of the route: where it is, how tight, and the speed limit μ g sets."""

    s0_m: float
    s1_m: float
    s_peak_m: float
    kappa_peak_per_m: float  # signed: > 0 turns left
    radius_min_m: float
    v_max_mps: float  # sqrt(μ g / |κ|_peak)
    edge_id: str


def find_curves(route: RouteGeometry, mu: float, curve_kappa_per_m: float = 5e-4) -> list[Curve]:
    """Curves (|κ| > ``curve_kappa_per_m``) sorted tightest first, with v_max = sqrt(μ g / |κ|_peak)."""
    s, k = route.grid_s_m, route.kappa_grid_per_m
    on = np.abs(k) > curve_kappa_per_m
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    curves = []
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        j = a + int(np.argmax(np.abs(k[a:b])))
        kp = float(k[j])
        curves.append(Curve(float(s[a]), float(s[b - 1]), float(s[j]), kp, 1.0 / abs(kp),
                            math.sqrt(mu * G_MPS2 / abs(kp)), route.lane_at(float(s[j])).edge_id))
    return sorted(curves, key=lambda c: -abs(c.kappa_peak_per_m))


def lane_report(route: RouteGeometry) -> tuple[list[str], int]:
    """Normal lanes in driving order and the number of lane changes (a lane change starts a new lane of one edge)."""
    lanes = [span.lane_id for span in route.lanes if not span.internal]
    changes = sum(1 for a, b in zip(route.lanes, route.lanes[1:], strict=False)
                  if not a.internal and not b.internal and a.edge_id == b.edge_id)
    return lanes, changes


def plot_kappa(route: RouteGeometry, curves: list[Curve], path: Path, title: str) -> None:
    """κ(s) of the route with the curves' peaks marked (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(route.grid_s_m, route.kappa_grid_per_m, lw=1.0, label=f"κ(s) ({route.method} fit)")
    for c in curves[:5]:
        ax.annotate(f"R={c.radius_min_m:.0f} m\n{c.v_max_mps:.1f} m/s", (c.s_peak_m, c.kappa_peak_per_m),
                    fontsize=7, ha="center", va="bottom" if c.kappa_peak_per_m > 0 else "top")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("s along the route (m)")
    ax.set_ylabel("κ (1/m), > 0 left")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def route_geometry_of(net: Path, routes: Path | None, route_id: str | None, edges: list[str] | None,
                      start_lane: int, vclass: str | None, **geometry_kw) -> tuple[RouteGeometry, tuple[str, ...]]:
    """Start libsumo on ``net`` (+ ``routes``), read the route's edges and build the ego's geometry."""
    with contextlib.redirect_stdout(sys.stderr):  # libsumo may print import warnings: keep stdout the report
        import libsumo

    from cosim.sumo.geometry import geometry_from_sumo
    from cosim.sumo.launch import check_xml

    check_xml(net, "net", "netcheck NET")
    cmd = ["sumo", "--net-file", str(net), "--no-step-log", "true", "--no-warnings", "true"]
    if routes is not None:
        check_xml(routes, "routes", "netcheck --routes")
        cmd += ["--route-files", str(routes)]
    if libsumo.simulation.isLoaded():
        raise CosimError("netcheck: a SUMO simulation is already open in this process")
    try:
        libsumo.start(cmd)
    except libsumo.TraCIException as exc:
        raise CosimError(f"netcheck: SUMO could not load {net}: {exc}") from None
    try:
        if edges is None:
            known = libsumo.route.getIDList()
            if route_id not in known:
                raise CosimError(f"netcheck --route: route {route_id!r} is not defined in {routes}; "
                                 f"defined: {sorted(known)}")
            edges = list(libsumo.route.getEdges(route_id))
        route = geometry_from_sumo(libsumo.lane, list(edges), start_lane, vclass=vclass, **geometry_kw)
    finally:
        libsumo.close()
    return route, tuple(edges)


def netcheck(net: Path, *, route_id: str | None = None, edges: list[str] | None = None, routes: Path | None = None,
             mu: float = 1.0, start_lane: int = 0, vclass: str | None = "passenger", top: int = 5,
             plot: Path | None = None, method: str = "auto") -> dict:
    """The report as a dict (see the module docstring); writes the κ(s) plot to ``plot`` if given."""
    if not math.isfinite(mu) or mu <= 0.0:
        raise CosimError(f"netcheck --mu: expected a positive friction coefficient, got {mu}")
    if edges is None and routes is None:
        routes = net.with_name(net.name.removesuffix(".net.xml") + ".rou.xml")
        if not routes.is_file():
            raise CosimError(f"netcheck: give --edges, or --routes (no {routes.name} beside the net)")
    if edges is None:
        route_id = route_id or "ego_route"
    route, used_edges = route_geometry_of(net, routes, route_id, edges, start_lane, vclass, method=method)
    curves = find_curves(route, mu)
    lanes, changes = lane_report(route)
    title = f"{net.name}: {route_id or ' '.join(used_edges)[:60]}"
    if plot is not None:
        plot_kappa(route, curves, plot, title)
    return {
        "net": str(net), "route": route_id, "edges": list(used_edges), "length_m": route.length_m,
        "curvature_fit": route.method, "lanes": lanes, "lane_changes": changes, "mu": mu,
        "max_abs_kappa_per_m": float(np.abs(route.kappa_grid_per_m).max()),
        "v_max_route_mps": min((c.v_max_mps for c in curves), default=math.inf),
        "curves": [asdict(c) for c in curves[:top]], "plot": str(plot) if plot else None,
    }


def format_report(doc: dict) -> str:
    """The report as text for the terminal."""
    lines = [f"net {doc['net']}", f"route {doc['route'] or '-'}: {len(doc['edges'])} edges, "
             f"{doc['length_m']:.1f} m, curvature by {doc['curvature_fit']} fit",
             f"lanes ({doc['lane_changes']} lane changes): {' '.join(doc['lanes'])}",
             f"tightest curves (mu = {doc['mu']}: above v_max the curve needs more than mu g):",
             f"  {'s from-to (m)':>17} {'peak s':>8} {'R min (m)':>10} {'side':>5} {'v_max (m/s)':>11} "
             f"{'(km/h)':>7}  edge"]
    for c in doc["curves"]:
        side = "left" if c["kappa_peak_per_m"] > 0 else "right"
        lines.append(f"  {c['s0_m']:8.1f}-{c['s1_m']:8.1f} {c['s_peak_m']:8.1f} {c['radius_min_m']:10.1f} "
                     f"{side:>5} {c['v_max_mps']:11.2f} {3.6 * c['v_max_mps']:7.1f}  {c['edge_id']}")
    if not doc["curves"]:
        lines.append("  none (|kappa| <= 5e-4 1/m everywhere)")
    if doc["plot"]:
        lines.append(f"kappa(s) plot: {doc['plot']}")
    return "\n".join(lines)


def add_parser(sub) -> None:
    """The ``netcheck`` subcommand of the ``cosim`` CLI."""
    p = sub.add_parser("netcheck", help="route length, lanes, curvature and curve speeds of a SUMO net's route")
    p.add_argument("net", help="*.net.xml")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--route", default=None, help="route id in --routes (default ego_route)")
    which.add_argument("--edges", nargs="+", default=None, help="the route as edge ids")
    p.add_argument("--routes", default=None, help="route file (default <net stem>.rou.xml beside the net)")
    p.add_argument("--mu", type=float, default=1.0, help="friction coefficient for the curve speeds")
    p.add_argument("--start-lane", type=int, default=0, help="lane index on the first edge")
    p.add_argument("--vclass", default="passenger", help="vehicle class that must be allowed on the lanes")
    p.add_argument("--method", default="auto", choices=("auto", "window", "spline"), help="curvature fit")
    p.add_argument("--top", type=int, default=5, help="how many curves to list")
    p.add_argument("--plot", default=None, help="PNG of kappa(s) (default <net stem>.kappa.png here)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run_cli)


def run_cli(args) -> int:
    net = Path(args.net)
    if not net.is_file():
        raise CosimError(f"netcheck NET: {net} does not exist (expected a SUMO *.net.xml)")
    plot = Path(args.plot) if args.plot else Path(net.name.removesuffix(".net.xml") + ".kappa.png")
    doc = netcheck(net, route_id=args.route, edges=args.edges, routes=Path(args.routes) if args.routes else None,
                   mu=args.mu, start_lane=args.start_lane, vclass=args.vclass or None, top=args.top, plot=plot,
                   method=args.method)
    print(json.dumps(doc, indent=2) if args.json else format_report(doc))
    return 0
