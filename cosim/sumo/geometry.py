"""One polyline for the whole ego route, with arc length, heading and smoothed curvature.

The route polyline concatenates the shapes of the ego's lanes (planned in
:mod:`cosim.sumo.lanes`, lane changes blended in) *and* the internal junction
lanes between them, so the arc length s is continuous along everything the
vehicle drives over. κ comes from the windowed heading fit below on dense
polylines, or from a smoothing spline (:mod:`cosim.sumo.curvature`) on sparse
ones; with the spline the route's points are resampled on it.

Windowed heading fit: curvature is the derivative of the heading:
the headings of the polyline segments, sampled at segment midpoints (segments
longer than the window are subdivided so that a window is never empty; shorter
ones are not, since a chord's heading is exact only at its midpoint), are
fitted by a least-squares line over a window of ±``half_window_m``; its slope
is κ, its value the smoothed heading. On a chord polyline of a circle the chord
headings lie exactly on θ = θ0 + κ s at the chord midpoints, so the fit is
unbiased on arcs and exact on clothoids (θ quadratic in s, symmetric window).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from cosim.errors import CosimError
from cosim.sumo.curvature import is_dense, smoothing_spline

_DUPLICATE_TOL_M = 1e-6


class LaneApi(Protocol):
    """The part of the libsumo/traci ``lane`` domain the builder reads."""

    def getShape(self, laneID: str) -> Sequence[tuple[float, float]]: ...
    def getLength(self, laneID: str) -> float: ...
    def getLinks(self, laneID: str) -> Sequence[tuple]: ...
    def getEdgeID(self, laneID: str) -> str: ...


@dataclass(frozen=True)
class LaneSpan:
    """A lane of the route and the arc-length interval [s0_m, s1_m] it covers."""

    lane_id: str
    edge_id: str
    s0_m: float
    s1_m: float
    sumo_length_m: float  # SUMO's lane length (lane positions are measured in it)
    # the lane positions [pos0_m, pos1_m] that [s0_m, s1_m] covers (None: the whole lane, 0 to sumo_length_m);
    # a lane the ego leaves or joins in a lane change is covered only in part
    pos0_m: float = 0.0
    pos1_m: float | None = None

    @property
    def pos_end_m(self) -> float:
        """Lane position at ``s1_m`` (m)."""
        return self.sumo_length_m if self.pos1_m is None else self.pos1_m

    @property
    def internal(self) -> bool:
        """Whether this is an internal junction lane."""
        return self.lane_id.startswith(":")


@dataclass(frozen=True, eq=False)
class RouteGeometry:
    """Route polyline with s, smoothed heading ψ(s) and curvature κ(s).

    Attributes
    ----------
    points_m : ndarray, shape (n, 2)
        Polyline vertices x, y (m), consecutive duplicates removed.
    s_m : ndarray, shape (n,)
        Arc length at the vertices (m), s_m[0] = 0.
    lanes : tuple of LaneSpan
        Lanes in driving order with their s intervals.
    grid_step_m : float
        Spacing of the uniform grid on which κ and ψ are tabulated.
    kappa_grid_per_m, heading_grid_rad : ndarray
        κ (1/m, > 0 turning left) and ψ (rad, from +x counter-clockwise) at s = k·grid_step_m.
    """

    points_m: np.ndarray
    s_m: np.ndarray
    lanes: tuple[LaneSpan, ...]
    grid_step_m: float
    kappa_grid_per_m: np.ndarray
    heading_grid_rad: np.ndarray
    method: str = field(default="window", kw_only=True)  # how κ was fitted: "window" or "spline"
    _lane_index: dict[str, int] = field(repr=False)
    _lane_s0: np.ndarray = field(repr=False)
    _grid_s: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        # plain-float copies for the scalar look-ups of every step (bisect and list indexing
        # cost a fraction of numpy's per-call overhead)
        for name, value in (("_points_list", [tuple(p) for p in self.points_m.tolist()]),
                            ("_s_list", self.s_m.tolist()), ("_lane_s0_list", self._lane_s0.tolist()),
                            ("_kappa_list", self.kappa_grid_per_m.tolist()),
                            ("_heading_list", self.heading_grid_rad.tolist())):
            object.__setattr__(self, name, value)
        # per segment, for the projections: direction, squared length, and that length where a division needs it
        d = self.points_m[1:] - self.points_m[:-1]
        len2 = np.einsum("ij,ij->i", d, d)
        for name, value in (("_seg_d", d), ("_seg_len2", len2), ("_seg_len2_safe", np.where(len2 > 0, len2, 1.0))):
            object.__setattr__(self, name, value)

    @property
    def length_m(self) -> float:
        """Total route length (m)."""
        return float(self.s_m[-1])

    @property
    def grid_s_m(self) -> np.ndarray:
        """Arc length of the κ/ψ grid points (m)."""
        return self._grid_s

    def _grid_value(self, table: np.ndarray, values: list[float], s_m: float | np.ndarray) -> float | np.ndarray:
        if isinstance(s_m, float | int):  # scalar fast path (the per-step calls): O(1) index
            u = min(max(s_m / self.grid_step_m, 0.0), len(values) - 1.0)
            i = min(int(u), len(values) - 2)
            return values[i] + (u - i) * (values[i + 1] - values[i])
        return np.interp(s_m, self._grid_s, table)

    def kappa_at(self, s_m: float | np.ndarray) -> float | np.ndarray:
        """Smoothed curvature κ(s) (1/m), linear between grid points, held beyond the ends."""
        return self._grid_value(self.kappa_grid_per_m, self._kappa_list, s_m)

    def preview(self, s0_m: float, n: int, ds_m: float) -> np.ndarray:
        """κ at s0, s0+ds, ..., s0+(n-1)·ds (1/m), e.g. ``ds_m = v_x·Δt`` for an MPC horizon."""
        return np.interp(s0_m + ds_m * np.arange(n), self._grid_s, self.kappa_grid_per_m)

    def heading_at(self, s_m: float | np.ndarray) -> float | np.ndarray:
        """Smoothed road heading ψ(s) (rad, from +x counter-clockwise, unwrapped)."""
        return self._grid_value(self.heading_grid_rad, self._heading_list, s_m)

    def point_at(self, s_m: float) -> tuple[float, float]:
        """Point on the polyline at arc length s (clamped to the route): (x, y) in m."""
        s_list, pts = self._s_list, self._points_list
        j = min(max(bisect.bisect_right(s_list, s_m) - 1, 0), len(s_list) - 2)
        seg = s_list[j + 1] - s_list[j]
        w = 0.0 if seg <= 0.0 else min(max((s_m - s_list[j]) / seg, 0.0), 1.0)
        (ax, ay), (bx, by) = pts[j], pts[j + 1]
        return ax + w * (bx - ax), ay + w * (by - ay)

    def position_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Point on the polyline at arc length s: shape (2,) or (m, 2) (m)."""
        if isinstance(s_m, float | int):
            return np.array(self.point_at(s_m))
        x = np.interp(s_m, self.s_m, self.points_m[:, 0])
        y = np.interp(s_m, self.s_m, self.points_m[:, 1])
        return np.stack([x, y], axis=-1)

    def offset_point(self, s_m: float, e_y_m: float) -> tuple[float, float]:
        """The point ``e_y_m`` to the left of the road (along the normal of ψ(s)) at s: (x, y) in m."""
        psi = self.heading_at(float(s_m))
        x, y = self.point_at(float(s_m))
        return x - e_y_m * math.sin(psi), y + e_y_m * math.cos(psi)

    def lane_at(self, s_m: float) -> LaneSpan:
        """The lane covering s (the later one at a shared boundary; clamped to the route)."""
        i = bisect.bisect_right(self._lane_s0_list, s_m) - 1
        i = min(max(i, 0), len(self.lanes) - 1)
        # skip zero-length internal lanes: a vehicle is never placed on them
        while i > 0 and self.lanes[i].s1_m - self.lanes[i].s0_m <= 0.0:
            i -= 1
        return self.lanes[i]

    def s_of(self, lane_id: str, lane_pos_m: float) -> float | None:
        """Arc length of a SUMO lane position, or None if the lane is not on the route."""
        i = self._lane_index.get(lane_id)
        if i is None:
            return None
        span = self.lanes[i]
        if span.pos1_m is None and span.pos0_m == 0.0:
            if span.sumo_length_m <= 0.0:
                return span.s0_m
            return span.s0_m + lane_pos_m * (span.s1_m - span.s0_m) / span.sumo_length_m
        width = span.pos_end_m - span.pos0_m
        if width <= 0.0:
            return span.s0_m
        return span.s0_m + (lane_pos_m - span.pos0_m) * (span.s1_m - span.s0_m) / width

    def s_on_edge(self, lane_id: str, lane_pos_m: float) -> float | None:
        """Arc length of a position on *another* lane of a route edge (a parallel lane the ego does not drive).

        The position is mapped by its fraction of the ego's lane length on that edge onto the ego's
        span of the edge; None if the lane's edge is not on the route or the lane is internal.
        """
        edge = lane_id.rpartition("_")[0]
        spans = [span for span in self.lanes if span.edge_id == edge and not span.internal]
        if not spans or spans[0].sumo_length_m <= 0.0:
            return None
        frac = min(max(lane_pos_m / spans[0].sumo_length_m, 0.0), 1.0)
        return spans[0].s0_m + frac * (spans[-1].s1_m - spans[0].s0_m)

    def project(self, x_m: float, y_m: float, s_hint_m: float | None = None, window_m: float = 30.0):
        """Nearest point of the polyline: (s, signed lateral offset, > 0 left of the road) in m.

        With ``s_hint_m`` only the vertices within ``window_m`` of it are searched (fast path).
        """
        lo, hi = 0, self.s_m.size
        if s_hint_m is not None:
            lo = max(int(np.searchsorted(self.s_m, s_hint_m - window_m)) - 1, 0)
            hi = min(int(np.searchsorted(self.s_m, s_hint_m + window_m)) + 1, self.s_m.size)
            hi = max(hi, lo + 2)
        return self.project_on(slice(lo, hi - 1), x_m, y_m)

    def project_on(self, segments: slice | Sequence[int], x_m: float, y_m: float) -> tuple[float, float]:
        """:meth:`project` over the given segments only (segment j runs from vertex j to j + 1).

        A handful of segments is done in plain floats (numpy's per-call cost would be most of it).
        """
        idx = range(self.s_m.size - 1)[segments] if isinstance(segments, slice) else segments
        if len(idx) > 8:
            return self._project_many(np.asarray(idx), x_m, y_m)
        pts, s_m = self._points_list, self._s_list
        best = None
        for j in idx:
            (ax, ay), (bx, by) = pts[j], pts[j + 1]
            dx, dy, rx, ry = bx - ax, by - ay, x_m - ax, y_m - ay
            len2 = dx * dx + dy * dy
            t = min(max((rx * dx + ry * dy) / len2, 0.0), 1.0) if len2 > 0.0 else 0.0
            ox, oy = rx - t * dx, ry - t * dy
            dist2 = ox * ox + oy * oy
            if best is None or dist2 < best[0]:
                best = (dist2, s_m[j] + t * math.sqrt(len2), dx * ry - dy * rx)
        dist2, s, cross = best
        return s, math.copysign(math.sqrt(dist2), cross)

    def _project_many(self, idx: np.ndarray, x_m: float, y_m: float) -> tuple[float, float]:
        """:meth:`project_on` in numpy, the segments' own terms precomputed (elementwise: the same floats)."""
        p0, d = self.points_m[idx], self._seg_d[idx]
        q = np.array([x_m, y_m])
        rel = q - p0
        t = np.clip(np.einsum("ij,ij->i", rel, d) / self._seg_len2_safe[idx], 0.0, 1.0)
        off = q - (p0 + t[:, None] * d)
        dist2 = np.einsum("ij,ij->i", off, off)
        j = int(np.argmin(dist2))
        k = int(idx[j])
        (dx, dy), (rx, ry) = d[j].tolist(), rel[j].tolist()
        s = self._s_list[k] + float(t[j]) * math.sqrt(float(self._seg_len2[k]))
        return s, math.copysign(math.sqrt(float(dist2[j])), dx * ry - dy * rx)


def _fit_heading(points: np.ndarray, s: np.ndarray, grid: np.ndarray, half_window_m: float):
    """Windowed least-squares line through segment headings → (κ, ψ) on ``grid``."""
    d = np.diff(points, axis=0)
    seg_len = np.hypot(d[:, 0], d[:, 1])
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    # long (straight) segments: one sample per half_window/2, so that every window has samples
    n_sub = np.maximum(np.floor(seg_len / (0.5 * half_window_m)).astype(int), 1)
    rep = np.repeat(np.arange(seg_len.size), n_sub)
    k = np.arange(rep.size) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    u = s[:-1][rep] + (k + 0.5) * (seg_len / n_sub)[rep]
    th = theta[rep]
    c = np.concatenate([[0.0], np.cumsum(np.ones_like(u))])
    su = np.concatenate([[0.0], np.cumsum(u)])
    suu = np.concatenate([[0.0], np.cumsum(u * u)])
    st = np.concatenate([[0.0], np.cumsum(th)])
    sut = np.concatenate([[0.0], np.cumsum(u * th)])
    lo = np.searchsorted(u, grid - half_window_m, side="left")
    hi = np.searchsorted(u, grid + half_window_m, side="right")
    # at the ends keep at least three samples so that the slope is defined
    lo = np.minimum(lo, np.maximum(u.size - 3, 0))
    hi = np.maximum(hi, np.minimum(lo + 3, u.size))
    n = c[hi] - c[lo]
    mu = (su[hi] - su[lo]) / n
    mt = (st[hi] - st[lo]) / n
    var = (suu[hi] - suu[lo]) / n - mu * mu
    cov = (sut[hi] - sut[lo]) / n - mu * mt
    kappa = np.where(var > 1e-12, cov / np.where(var > 1e-12, var, 1.0), 0.0)
    heading = mt + kappa * (grid - mu)
    return kappa, heading


def build_route_geometry(
    shapes: Sequence[tuple],
    *,
    grid_step_m: float = 0.25,
    half_window_m: float = 3.0,
    method: str = "auto",
    tolerance_m: float = 0.02,
    dense_spacing_m: float = 2.0,
) -> RouteGeometry:
    """Build the route geometry from lanes in driving order.

    Parameters
    ----------
    shapes : sequence of (lane_id, edge_id, shape, sumo_length_m[, pos0_m, pos1_m])
        Lane shapes as SUMO reports them (x, y in m); consecutive shapes share end points.
        ``pos0_m``/``pos1_m``: the lane positions the piece covers (a lane left or joined in a lane change).
    grid_step_m : float
        Tabulation step of κ(s) and ψ(s) (m).
    half_window_m : float
        Half width of the heading-fit window (m); transitions are smeared by about this much.
    method : {"auto", "window", "spline"}
        κ from the windowed heading fit, the smoothing spline (:mod:`cosim.sumo.curvature`), or the
        window fit where the polyline is dense (every turning vertex's chords ≤ ``dense_spacing_m``)
        and the spline elsewhere.
    tolerance_m : float
        RMS distance of the smoothing spline from the vertices (m).
    """
    pts: list[tuple[float, float]] = []
    bounds: list[tuple[int, int]] = []
    for piece in shapes:
        start = max(len(pts) - 1, 0)
        for p in piece[2]:
            if not pts or np.hypot(p[0] - pts[-1][0], p[1] - pts[-1][1]) > _DUPLICATE_TOL_M:
                pts.append((float(p[0]), float(p[1])))
        bounds.append((start, len(pts) - 1))
    points = np.asarray(pts, dtype=float)
    if points.shape[0] < 2:
        raise CosimError("route geometry: the route's lanes have fewer than two distinct shape points")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    if method not in ("auto", "window", "spline"):
        raise CosimError(f"road.curvature.method: expected auto, window or spline, got {method!r}")
    spline = method == "spline" or (method == "auto" and not is_dense(points, dense_spacing_m))
    if spline:
        path = smoothing_spline(points, tolerance_m)
        s_vertex = np.interp(s, path.u_m, path.s_m)  # the input vertices' arc length along the spline
        points, s = path.points_m, path.s_m
    else:
        s_vertex = s
    spans = tuple(
        LaneSpan(piece[0], piece[1], float(s_vertex[a]), float(s_vertex[b]), float(piece[3]),
                 *(float(v) if v is not None else None for v in piece[4:6]))
        for piece, (a, b) in zip(shapes, bounds, strict=True)
    )
    grid = np.arange(int(np.floor(s[-1] / grid_step_m)) + 1) * grid_step_m
    if spline:
        kappa, heading = path.kappa_heading(grid)
    else:
        kappa, heading = _fit_heading(points, s, grid, half_window_m)
    return RouteGeometry(
        points_m=points,
        s_m=s,
        lanes=spans,
        grid_step_m=grid_step_m,
        kappa_grid_per_m=kappa,
        heading_grid_rad=heading,
        method="spline" if spline else "window",
        _lane_index={span.lane_id: i for i, span in enumerate(spans)},
        _lane_s0=np.array([span.s0_m for span in spans]),
        _grid_s=grid,
    )


def geometry_from_lanes(lane_api: LaneApi, lanes: Sequence, **kwargs) -> RouteGeometry:
    """Read the shapes of planned lane pieces (:func:`cosim.sumo.lanes.plan_route`) and build the geometry."""
    from cosim.sumo.lanes import piece_shapes

    return build_route_geometry(piece_shapes(lane_api, lanes), **kwargs)


def geometry_from_sumo(lane_api: LaneApi, edges: Sequence[str], lane_index: int = 0, **kwargs) -> RouteGeometry:
    """Plan the ego's lanes along ``edges`` from lane ``lane_index`` and build their geometry.

    ``kwargs`` go to :func:`build_route_geometry`, except ``vclass`` and ``lane_change_length_m``
    (to :func:`cosim.sumo.lanes.plan_route`).
    """
    from cosim.sumo.lanes import plan_route

    plan_kw = {k: kwargs.pop(k) for k in ("vclass", "lane_change_length_m") if k in kwargs}
    return geometry_from_lanes(lane_api, plan_route(lane_api, edges, lane_index, **plan_kw), **kwargs)
