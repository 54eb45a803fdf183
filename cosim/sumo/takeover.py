"""The ego's vehicle type, and taking over a vehicle of the user's route files as the ego.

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

DEFAULT_TYPE = "DEFAULT_VEHTYPE"
FALLBACK_TYPE = "cosim_ego"
_PREFERRED_CLASSES = ("passenger", "private", "taxi", "evehicle", "delivery", "hov", "bus", "coach", "truck")
_DEPART_LIMIT_S = 3600.0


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


def take_over(api: ModuleType, cfg, dt_s: float, plan: Callable) -> tuple[tuple[str, ...], object]:
    """Run SUMO until vehicle ``cfg.ego_id`` has departed, then make it the ego.

    ``plan(api, edges, start_lane, vclass)`` builds the route geometry of its remaining route
    from the lane it is on. Speed mode 0, lane-change mode 0 and ``cfg.ego_speed_mps`` as for an added ego.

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
    v.setSpeed(vid, cfg.ego_speed_mps)
    return edges, geometry
