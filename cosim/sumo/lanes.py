"""Which lanes the ego drives along its route, and the shape of that path, lane changes included.

On a real multi-lane road lane 0 of one edge often does not connect to the next
edge (lane drops, exits). ``plan_route`` searches the lane links: a dynamic
programme over (route edge, entry lane) that minimises the number of lane
changes, with lanes that do not allow the ego's vehicle class left out,

    C_k(a) = min_{b ∈ lanes(k), c ∈ links(k, b)} |a − b| + C_{k+1}(c),   C_{K−1}(a) = 0,

ties broken towards staying in lane (changes are made as late as the route
allows). The ego enters the first edge on ``start_lane``. A lane change from
lane a to the neighbouring lane b takes ``lane_change_length_m`` and ends
``_END_MARGIN_M`` before the end of the edge; the path blends the two lane
centre lines with the quintic smoothstep w(t) = 10t³ − 15t⁴ + 6t⁵ (C², zero
curvature added at both ends), p = (1 − w) p_a + w p_b, so the lane change is
in the route's geometry and its curvature. Half-way the path is attributed to
the new lane.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cosim.errors import CosimError

_END_MARGIN_M = 20.0
_BLEND_STEP_M = 1.0


@dataclass(frozen=True)
class EdgePlan:
    """The ego's lanes on one route edge: lane indices in order and the lane-change zones between them.

    ``zones[j]`` = (f0, f1): fractions of the edge's length over which the ego changes from
    ``lanes[j]`` to ``lanes[j + 1]``. ``via`` are the internal junction lanes to the next edge.
    """

    edge_id: str
    lanes: tuple[int, ...]
    zones: tuple[tuple[float, float], ...]
    via: tuple[str, ...]


def lane_counts(lane_api) -> dict[str, int]:
    """Number of lanes of every edge of the net (from the lane ids ``<edge>_<index>``)."""
    counts: dict[str, int] = {}
    for lane in lane_api.getIDList():
        edge, _, idx = lane.rpartition("_")
        counts[edge] = max(counts.get(edge, 0), int(idx) + 1)
    return counts


def _allows(lane_api, lane: str, vclass: str | None) -> bool:
    return vclass is None or vclass in lane_api.getAllowed(lane)


def _via_chain(lane_api, via: str, target: str) -> list[str]:
    """Internal lanes from ``via`` until ``target`` (SUMO splits some junction lanes in two)."""
    chain = []
    while via and via.startswith(":"):
        chain.append(via)
        follow = [lk for lk in lane_api.getLinks(via) if lk[0] == target or lk[0].startswith(":")]
        if not follow:
            break
        via = follow[0][0] if follow[0][0].startswith(":") else ""
    return chain


def plan_route(lane_api, edges: Sequence[str], start_lane: int = 0, *, vclass: str | None = None,
               lane_change_length_m: float = 60.0) -> list[EdgePlan]:
    """Lanes of the ego along ``edges`` with the fewest lane changes (see the module docstring).

    Raises
    ------
    CosimError
        If ``start_lane`` is not a lane of the first edge that allows ``vclass``, a route edge is
        not in the net, or two consecutive route edges are not connected by any lane usable by ``vclass``.
    """
    counts = lane_counts(lane_api)
    for e in edges:
        if e not in counts:
            raise CosimError(f"road.route_id: route edge {e!r} is not in the net")
    usable = [[i for i in range(counts[e]) if _allows(lane_api, f"{e}_{i}", vclass)] for e in edges]
    first = f"{edges[0]}_{start_lane}"
    if start_lane not in usable[0]:
        raise CosimError(f"road.start_lane: lane {first!r} is not a lane of edge {edges[0]!r} usable by vehicle "
                         f"class {vclass or 'any'} (usable lane indices: {usable[0]})")
    # links[k][b] = [(entry lane c on edge k+1, via lane)] in SUMO's link order
    links: list[dict[int, list[tuple[int, str]]]] = []
    for k in range(len(edges) - 1):
        nxt = edges[k + 1]
        by_lane = {}
        for b in usable[k]:
            hits = []
            for lk in lane_api.getLinks(f"{edges[k]}_{b}"):
                if lk[0].rpartition("_")[0] == nxt and int(lk[0].rpartition("_")[2]) in usable[k + 1]:
                    hits.append((int(lk[0].rpartition("_")[2]), lk[4]))
            by_lane[b] = hits
        if not any(by_lane.values()):
            raise CosimError(f"road.route_id: route edge {edges[k]!r} has no connection to {nxt!r}"
                             + (f" usable by vehicle class {vclass}" if vclass else ""))
        links.append(by_lane)
    inf = math.inf
    cost = [dict.fromkeys(usable[-1], 0.0)]  # built backwards
    choice: list[dict[int, tuple[int, int, str]]] = []
    for k in range(len(edges) - 2, -1, -1):
        nxt_cost, here, pick = cost[0], {}, {}
        for a in usable[k]:
            best = (inf, 0, 0, "")
            for b in sorted(usable[k], key=lambda b, a=a: (abs(a - b), b)):
                for c, via in links[k][b]:
                    total = abs(a - b) + nxt_cost.get(c, inf)
                    if total < best[0]:
                        best = (total, b, c, via)
            here[a] = best[0]
            pick[a] = best[1:]
        cost.insert(0, here)
        choice.insert(0, pick)
    if not math.isfinite(cost[0][start_lane]):
        raise CosimError(f"road.route_id: the route cannot be driven from lane {first!r} "
                         f"(no sequence of connected lanes reaches its last edge)")
    plans, a = [], start_lane
    for k, edge in enumerate(edges):
        if k == len(edges) - 1:
            b, via, c = a, (), a
        else:
            b, c, v = choice[k][a]
            via = tuple(_via_chain(lane_api, v, f"{edges[k + 1]}_{c}"))
        step = 1 if b >= a else -1
        seq = tuple(range(a, b + step, step))
        length = lane_api.getLength(f"{edge}_{a}")
        plans.append(EdgePlan(edge, seq, _zones(len(seq) - 1, length, lane_change_length_m), via))
        a = c
    return plans


def _zones(n: int, length_m: float, change_m: float) -> tuple[tuple[float, float], ...]:
    """``n`` consecutive lane-change zones ending ``_END_MARGIN_M`` before the edge end (fractions of the edge)."""
    if n == 0 or length_m <= 0.0:
        return ()
    margin = min(_END_MARGIN_M, 0.1 * length_m)
    room = length_m - 2.0 * margin
    each = min(change_m, room / n)
    end = length_m - margin
    return tuple(((end - (n - j) * each) / length_m, (end - (n - j - 1) * each) / length_m) for j in range(n))


def _cut(shape: np.ndarray, f0: float, f1: float) -> np.ndarray:
    """The part of polyline ``shape`` between fractions f0 and f1 of its length (vertices kept)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(shape, axis=0).T))])
    a, b = f0 * s[-1], f1 * s[-1]
    inner = shape[(s > a) & (s < b)]
    at = np.column_stack([np.interp([a, b], s, shape[:, 0]), np.interp([a, b], s, shape[:, 1])])
    return np.vstack([at[:1], inner, at[1:]])


def _blend(shape_a: np.ndarray, shape_b: np.ndarray, zone: tuple[float, float], f0: float, f1: float) -> np.ndarray:
    """Points of the lane change a → b over ``zone`` for fractions [f0, f1] ⊆ zone, ≈ 1 m apart."""
    len_a = float(np.hypot(*np.diff(shape_a, axis=0).T).sum())
    n = max(int(math.ceil((f1 - f0) * len_a / _BLEND_STEP_M)), 1)
    f = np.linspace(f0, f1, n + 1)
    t = (f - zone[0]) / (zone[1] - zone[0])
    w = (10.0 - 15.0 * t + 6.0 * t * t) * t**3
    pa = np.array([_cut(shape_a, 0.0, fi)[-1] for fi in f])
    pb = np.array([_cut(shape_b, 0.0, fi)[-1] for fi in f])
    return (1.0 - w)[:, None] * pa + w[:, None] * pb


def piece_shapes(lane_api, plans: Sequence[EdgePlan]) -> list[tuple]:
    """Shapes for :func:`cosim.sumo.geometry.build_route_geometry`, in driving order.

    A lane driven whole gives ``(lane, edge, shape, length)``; a lane left or joined in a lane
    change gives ``(lane, edge, shape, length, pos0, pos1)`` with the lane positions it covers.
    """
    out: list[tuple] = []
    for plan in plans:
        ids = [f"{plan.edge_id}_{i}" for i in plan.lanes]
        shapes = [np.asarray(lane_api.getShape(lane), dtype=float) for lane in ids]
        for j, lane in enumerate(ids):
            length = float(lane_api.getLength(lane))
            if len(ids) == 1:
                out.append((lane, plan.edge_id, lane_api.getShape(lane), length))
                continue
            parts = []
            f_start = f_end = None
            if j > 0:
                z = plan.zones[j - 1]
                f_start = 0.5 * (z[0] + z[1])
                parts.append(_blend(shapes[j - 1], shapes[j], z, f_start, z[1]))
            lo = plan.zones[j - 1][1] if j > 0 else 0.0
            hi = plan.zones[j][0] if j < len(ids) - 1 else 1.0
            parts.append(_cut(shapes[j], lo, hi))
            if j < len(ids) - 1:
                z = plan.zones[j]
                f_end = 0.5 * (z[0] + z[1])
                parts.append(_blend(shapes[j], shapes[j + 1], z, z[0], f_end))
            pts = [tuple(p) for p in np.vstack(parts)]
            pos0 = 0.0 if f_start is None else f_start * length
            pos1 = length if f_end is None else f_end * length
            out.append((lane, plan.edge_id, pts, length, pos0, pos1))
        for via in plan.via:
            out.append((via, lane_api.getEdgeID(via), lane_api.getShape(via), lane_api.getLength(via)))
    return out
