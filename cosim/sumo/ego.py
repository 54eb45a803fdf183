"""Placing the ego: its vehicle type, inserting it (and the vehicles ahead) on its route, or taking
over a vehicle of the user's route files.

Type of an added ego: ``road.ego_type`` if given, else the route file's vType
``ego``, else SUMO's ``DEFAULT_VEHTYPE``; it must be allowed on the route's
first edge. Only for the last one, when its class (passenger) is not allowed
there, a copy ``cosim_ego`` with an allowed class is made, so that a net of bus
or truck lanes still gets an ego.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from cosim.errors import CosimError
from cosim.sumo.geometry import LaneSpan, RouteGeometry

DEFAULT_TYPE = "DEFAULT_VEHTYPE"
FALLBACK_TYPE = "cosim_ego"
_PREFERRED_CLASSES = ("passenger", "private", "taxi", "evehicle", "delivery", "hov", "bus", "coach", "truck")
_DEPART_LIMIT_S = 3600.0
_INSERT_TIMEOUT_S = 60.0


def _allowed_on_edge(api: ModuleType, edge: str) -> set[str]:
    lanes = range(api.edge.getLaneNumber(edge))
    return {c for i in lanes for c in api.lane.getAllowed(f"{edge}_{i}")}


def choose_ego_type(api: ModuleType, cfg, edges: tuple[str, ...], routes: Path) -> str:
    """The vType of the added ego (see the module docstring).

    Raises
    ------
    CosimError
        If ``road.ego_type`` is not defined, or the chosen type is not allowed on the first route edge.
    """
    types = api.vehicletype.getIDList()
    if cfg.ego_type is not None and cfg.ego_type not in types:
        raise CosimError(f"road.ego_type: vType {cfg.ego_type!r} is not defined in {routes}; "
                         f"defined: {sorted(t for t in types if not t.startswith('DEFAULT_'))}")
    vtype = cfg.ego_type or ("ego" if "ego" in types else DEFAULT_TYPE)
    vclass = api.vehicletype.getVehicleClass(vtype)
    allowed = _allowed_on_edge(api, edges[0])
    if vclass in allowed:
        return vtype
    if vtype != DEFAULT_TYPE:
        raise CosimError(f"road.ego_type: vType {vtype!r} has vehicle class {vclass!r}, which no lane of route "
                         f"edge {edges[0]!r} allows (allowed: {sorted(allowed)})")
    cls = next((c for c in _PREFERRED_CLASSES if c in allowed), min(allowed) if allowed else None)
    if cls is None:
        raise CosimError(f"road.route_id: no lane of route edge {edges[0]!r} allows any vehicle class")
    if FALLBACK_TYPE not in types:
        api.vehicletype.copy(DEFAULT_TYPE, FALLBACK_TYPE)
    api.vehicletype.setVehicleClass(FALLBACK_TYPE, cls)
    return FALLBACK_TYPE


def take_over(api: ModuleType, cfg, dt_s: float, speed_mps: float, plan: Callable) -> tuple[tuple[str, ...], object]:
    """Run SUMO until vehicle ``cfg.ego_id`` has departed, then make it the ego.

    ``plan(api, edges, start_lane, vclass)`` builds the route geometry of its remaining route
    from the lane it is on. Speed mode 0, lane-change mode 0 and ``speed_mps`` as for an added ego.

    Raises
    ------
    CosimError
        If the vehicle has not departed after ``_DEPART_LIMIT_S`` of simulation or the simulation ran out.
    """
    vid = cfg.ego_id
    t_begin = api.simulation.getTime()
    for _ in range(int(round(_DEPART_LIMIT_S / dt_s))):
        if vid in api.vehicle.getIDList():
            break
        if api.simulation.getMinExpectedNumber() == 0:
            raise CosimError(f"road.ego_id: vehicle {vid!r} is not in the route files (the simulation ran out "
                             f"at t={api.simulation.getTime():.1f} s without it departing)")
        api.simulationStep()
    else:
        raise CosimError(f"road.ego_id: vehicle {vid!r} did not depart within {_DEPART_LIMIT_S:.0f} s "
                         f"after t={t_begin:.1f} s")
    v = api.vehicle
    route = v.getRoute(vid)
    edges = tuple(route[v.getRouteIndex(vid):])
    lane = v.getLaneIndex(vid)
    geometry = plan(api, edges, lane, api.vehicletype.getVehicleClass(v.getTypeID(vid)))
    v.setSpeedMode(vid, 0)
    v.setLaneChangeMode(vid, 0)
    v.setSpeed(vid, speed_mps)
    return edges, geometry


def index_normal_lanes(route: RouteGeometry) -> list[tuple[int, LaneSpan]]:
    """Every normal lane span with the index of its route edge (a route may pass an edge twice)."""
    out, k, prev = [], -1, None
    for span in route.lanes:
        if span.internal:
            prev = None
            continue
        if span.edge_id != prev:
            k += 1
        prev = span.edge_id
        out.append((k, span))
    return out


def _lane_index(lane_id: str) -> int:
    return int(lane_id.rsplit("_", 1)[1])


def edge_position(normal: list[tuple[int, LaneSpan]], s_m: float) -> tuple[int, int, float]:
    """(index of the route edge, lane index, SUMO lane position) of arc length ``s_m`` on a normal lane."""
    for i, span in normal:
        if s_m < span.s1_m:
            geo = span.s1_m - span.s0_m
            frac = 0.0 if geo <= 0.0 else max(s_m - span.s0_m, 0.0) / geo
            pos = span.pos0_m + frac * (span.pos_end_m - span.pos0_m)
            return i, _lane_index(span.lane_id), min(pos, max(span.sumo_length_m - 0.1, 0.0))
    i, span = normal[-1]
    return i, _lane_index(span.lane_id), span.pos_end_m


def add_on_route(api: ModuleType, route_id: str, normal: list[tuple[int, LaneSpan]], vid: str, s_m: float,
                 edges: tuple[str, ...], vtype: str, speed: str) -> None:
    """Add vehicle ``vid`` at arc length ``s_m`` of the ego's path (its lane there), on the rest of the route."""
    i, lane, pos = edge_position(normal, s_m)
    rid = f"{route_id}@{i}"
    if rid not in api.route.getIDList():
        api.route.add(rid, list(edges[i:]))
    api.vehicle.add(vid, rid, typeID=vtype, depart="now", departPos=f"{pos:.4f}", departSpeed=speed,
                    departLane=str(lane))


def insert_ego(api: ModuleType, cfg, route: RouteGeometry, normal: list[tuple[int, LaneSpan]],
               edges: tuple[str, ...], vtype: str, ego: str, dt_s: float, speed_mps: float, net_name: str) -> None:
    """Add the ego at ``cfg.start_offset_m`` (speed mode 0, no lane changes of its own) and the vehicles ahead.

    Raises
    ------
    CosimError
        If the start offset is beyond the route or the ego cannot be inserted within ``_INSERT_TIMEOUT_S``.
    """
    s0 = cfg.start_offset_m
    if s0 > route.length_m - 1.0:
        raise CosimError(f"road.start_offset_m: {s0} m is beyond route {cfg.route_id!r} of {net_name} "
                         f"({route.length_m:.1f} m long)")
    types = api.vehicletype.getIDList()
    add_on_route(api, cfg.route_id, normal, ego, s0, edges, vtype, repr(speed_mps))
    api.vehicle.setSpeedMode(ego, 0)
    api.vehicle.setLaneChangeMode(ego, 0)
    api.vehicle.setSpeed(ego, speed_mps)
    ahead = []
    if cfg.traffic.enabled:
        bg = "bg_car" if "bg_car" in types else next(
            (t for t in types if t not in ("ego", vtype) and not t.startswith("DEFAULT_")), "DEFAULT_VEHTYPE")
        for k in range(1, cfg.traffic.vehicles_ahead + 1):
            s = s0 + k * cfg.traffic.ahead_spacing_m
            if s < route.length_m - 10.0:
                ahead.append(f"ahead.{k}")
                add_on_route(api, cfg.route_id, normal, ahead[-1], s, edges, bg, "max")
    for _ in range(int(round(_INSERT_TIMEOUT_S / dt_s))):
        api.simulationStep()
        if ego in api.vehicle.getIDList():
            break
    else:
        raise CosimError(f"road.start_offset_m: the ego could not be inserted at s={s0} m within "
                         f"{_INSERT_TIMEOUT_S:.0f} s (the road there stays occupied)")
    pending = set(api.simulation.getPendingVehicles())
    for vid in ahead:  # one not inserted by now would appear later behind the ego: drop it
        if vid in pending:
            api.vehicle.remove(vid)
