"""The SUMO bridge: the one object in a process that owns libsumo (or a TraCI connection to sumo-gui).

libsumo is process-global: one simulation per process, and ``start`` without
``close`` silently replaces it. Only one ``SumoBridge`` may therefore be open
per process; ``start`` raises ``CosimError`` when a simulation is already
loaded. Run parallel episodes in separate processes.

Per step (``step``): weather μ for the new time is written into the lanes that
change, one ``simulationStep()``, then one context subscription on the ego
returns the ego and every vehicle up to ``context_radius_m`` downstream.
``set_lateral`` writes the ego's lateral offset back with ``moveToXY`` so that
sumo-gui and SUMO outputs show the real lateral motion.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType, ModuleType, TracebackType
from typing import Self

import libsumo
import numpy as np
import traci
from traci import constants as tc

from controllers.vehicle import VehicleParams
from cosim.errors import CosimError
from cosim.sumo.config import SumoRoadConfig
from cosim.sumo.ego import choose_ego_type, index_normal_lanes, insert_ego, take_over
from cosim.sumo.geometry import LaneSpan, RouteGeometry, geometry_from_sumo
from cosim.sumo.launch import SumoInputs, checked_inputs, output_files, sumo_command
from cosim.sumo.samples import BEHIND_M, EgoSample, FrictionSharing, VehicleSample
from cosim.sumo.surface import LaneWeather

EGO_ID = "ego"
# moveToXY keepRoute bits: 2 = exact position (keeps the lateral offset), 1 = stay on the route's
# edges. keepRoute=2 alone lets SUMO map an offset ego onto a side road's internal lane and
# rewrite its route (seen at the s_curve side-road junction with e_y = +3 m); 3 never does.
KEEP_ROUTE = 3
FRICTION_PARAM = "device.friction.frictionCoefficient"
_SUMO_ERRORS = (libsumo.TraCIException, libsumo.FatalTraCIError, traci.TraCIException, traci.FatalTraCIError)
_CONTEXT_VARS = (tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION, tc.VAR_TYPE)
__all__ = ["EGO_ID", "KEEP_ROUTE", "EgoSample", "SumoBridge", "VehicleSample"]


class SumoBridge:
    """Owner of the SUMO simulation for one episode.

    Parameters
    ----------
    config : SumoRoadConfig
        The scenario's road section.
    dt_s : float
        Step length (s); SUMO runs with ``--step-length dt_s``.
    seed : int
        SUMO's ``--seed`` and the seed of the draw that decides which vehicles share their friction readings.
    speed_mps : float
        The ego's speed (m/s): the scenario's ``vehicle.vx_mps``, the one source the plant and the
        controllers' models are built for too.
    root : Path, optional
        Base for relative paths in ``config`` (default: ``config.base_dir``, the scenario's folder).
    output_dir : Path, optional
        Folder for the SUMO outputs ``config.sumo_outputs`` names (default: ``config.output_dir``;
        None and no default: they are not written).
    episode : int
        Episode index (names the output files of episodes after the first).

    Use as a context manager (``with SumoBridge(...) as bridge``: starts, then closes), or call ``start`` / ``close``.
    """

    def __init__(self, config: SumoRoadConfig, dt_s: float, seed: int, *, speed_mps: float = VehicleParams.vx_mps,
                 root: Path | None = None, output_dir: Path | None = None, episode: int = 0) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise CosimError(f"dt_s: expected a positive step length in seconds, got {dt_s}")
        if int(seed) != seed or seed < 0:
            raise CosimError(f"seed: expected a non-negative integer, got {seed}")
        self._config = config
        self._speed_mps = float(speed_mps)
        self._dt_s = float(dt_s)
        self._seed = int(seed)
        self._root = root
        self._output_dir = output_dir if output_dir is not None else config.output_dir
        self._episode = int(episode)
        self._ego = config.ego_id or EGO_ID
        self._normal: list[tuple[int, LaneSpan]] = []  # normal route lanes with the index of their route edge
        self._edges: tuple[str, ...] = ()
        self._api: ModuleType | None = None
        self._inputs: SumoInputs | None = None
        self._route: RouteGeometry | None = None
        self._weather: LaneWeather | None = None
        self._span_lanes: list[str] | None = None  # the lane under each route span's midpoint (span_frictions)
        self._t0_s = 0.0
        self._last: EgoSample | None = None
        self._move_pending = False
        self._s_target_m: float | None = None
        self._beyond_end = False
        self._sharing = FrictionSharing(self._seed, config.traffic.friction_device_share)

    # -- lifecycle -------------------------------------------------------------------------------
    def __enter__(self) -> Self:
        if self._api is None:
            self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None):
        self.close()

    @property
    def running(self) -> bool:
        """Whether the simulation is open."""
        return self._api is not None

    @property
    def ego_id(self) -> str:
        """SUMO id of the ego vehicle (``config.ego_id`` or ``"ego"``)."""
        return self._ego

    @property
    def outputs(self) -> dict[str, Path]:
        """SUMO output name → the file SUMO writes it to (empty without an output folder)."""
        if self._output_dir is None:
            return {}
        return output_files(self._config, Path(self._output_dir), self._episode)

    @property
    def route(self) -> RouteGeometry:
        """Geometry of the ego's route (after ``start``)."""
        if self._route is None:
            raise CosimError("SumoBridge.route: call start() first")
        return self._route

    @property
    def last(self) -> EgoSample:
        """The latest sample (from ``start`` or ``step``)."""
        if self._last is None:
            raise CosimError("SumoBridge.last: call start() first")
        return self._last

    def start(self) -> EgoSample:
        """Start SUMO, insert the ego on ``route_id`` and return the sample at t = 0.

        Raises
        ------
        CosimError
            Missing or invalid net/route files, unknown route id or weather edges,
            a start offset beyond the route, or a simulation already open in this process.
        """
        if self._api is not None:
            raise CosimError("SumoBridge.start: this bridge is already started")
        inputs = checked_inputs(self._config, self._root)
        if libsumo.simulation.isLoaded() or traci.isLoaded():
            raise CosimError(
                "SumoBridge.start: a SUMO simulation is already open in this process; libsumo is "
                "process-global, so only one SumoBridge may be open per process (close it, or use another process)"
            )
        api = traci if self._config.gui else libsumo
        try:
            api.start(sumo_command(self._config, inputs, self._dt_s, self._seed, self.outputs))
        except _SUMO_ERRORS as exc:
            _close_quietly(api)
            raise CosimError(f"road.net: SUMO could not load {inputs.net} with {inputs.routes}: {exc}") from None
        self._api, self._inputs = api, inputs
        try:
            self._setup(api, inputs)
        except _SUMO_ERRORS as exc:
            self.close()
            raise CosimError(f"road: SUMO failed while setting up {inputs.net}: {exc}") from None
        except BaseException:
            self.close()
            raise
        return self.last

    def close(self) -> None:
        """Close the simulation (idempotent; errors of a simulation already gone are ignored).

        A ``moveToXY`` not yet executed by a step survives ``libsumo.close()`` in
        SUMO 1.28 and corrupts the next simulation of the process (its ego is
        never inserted), so a pending one is flushed with a last step first.
        """
        api, self._api = self._api, None
        if api is None:
            return
        if self._move_pending:
            self._move_pending = False
            try:
                api.simulationStep()
            except _SUMO_ERRORS:
                pass
        _close_quietly(api)

    # -- stepping --------------------------------------------------------------------------------
    def step(self) -> EgoSample:
        """Advance one step of ``dt_s`` and return the ego's sample.

        Raises
        ------
        CosimError
            If the ego left the network, or SUMO failed (the simulation is then closed).
        """
        api = self._require("step")
        t_next = self.last.t_s + self._dt_s
        if self._beyond_end:
            raise self._left_network(t_next)
        try:
            assert self._weather is not None
            self._weather.apply(api.lane, t_next)
            api.simulationStep()
            placed_s = self._s_target_m if self._move_pending else None
            self._move_pending, self._s_target_m = False, None
            sample = self._sample(api, round(api.simulation.getTime() - self._t0_s, 9), placed_s)
        except _SUMO_ERRORS as exc:
            self.close()
            raise CosimError(f"SUMO failed at t={t_next:.2f} s on {self._net_name()}: {exc}") from None
        self._last = sample
        return sample

    def set_lateral(self, e_y_m: float, e_psi_rad: float) -> None:
        """Place the ego for the next step at lateral offset ``e_y_m`` (> 0 left) and heading error ``e_psi_rad``.

        The pose is computed at s + v·Δt (where the next ``simulationStep`` puts the
        ego) and written with ``moveToXY(..., keepRoute=3)``; without a call the ego
        keeps its last lateral offset. If s + v·Δt is past the route's end nothing
        is moved and the next ``step`` reports the ego leaving the network.
        """
        api = self._require("set_lateral")
        if not (math.isfinite(e_y_m) and math.isfinite(e_psi_rad)):
            raise CosimError(f"set_lateral: expected finite e_y_m, e_psi_rad, got {e_y_m}, {e_psi_rad}")
        route = self.route
        s = self.last.s_m + self._speed_mps * self._dt_s
        if s >= route.length_m:  # the next step would take the ego past the end of its route
            self._beyond_end = True
            return
        x, y = route.offset_point(s, e_y_m)
        angle_deg = 90.0 - math.degrees(route.heading_at(s) + e_psi_rad)
        span = route.lane_at(s)
        lane_index = _lane_index(span.lane_id)
        try:
            api.vehicle.moveToXY(self._ego, span.edge_id, lane_index, x, y, angle_deg, keepRoute=KEEP_ROUTE)
            self._move_pending, self._s_target_m = True, s
        except _SUMO_ERRORS as exc:
            self.close()
            msg = f"SUMO failed in moveToXY at t={self.last.t_s:.2f} s on {self._net_name()}: {exc}"
            raise CosimError(msg) from None

    def lane_frictions(self) -> Mapping[str, float]:
        """True μ of every lane the weather drives, as last written to SUMO: a live read-only view."""
        assert self._weather is not None
        return MappingProxyType(self._weather.applied)

    def surface_friction(self, s_m: float | np.ndarray) -> float | np.ndarray:
        """True μ of the route lane at arc length(s) ``s_m``, as last written to SUMO (no SUMO call)."""
        assert self._weather is not None
        mus = np.array([self._weather.current(lane) for lane in self.lanes_under(s_m)])
        return float(mus[0]) if np.ndim(s_m) == 0 else mus.reshape(np.shape(s_m))

    def span_frictions(self) -> list[float]:
        """``surface_friction`` at the midpoint of each lane span of the route (what a video colours), the
        look-up of those lanes done once."""
        assert self._weather is not None
        if self._span_lanes is None:
            self._span_lanes = self.lanes_under([0.5 * (sp.s0_m + sp.s1_m) for sp in self.route.lanes])
        return [self._weather.current(lane) for lane in self._span_lanes]

    def lanes_under(self, s_m: float | np.ndarray) -> list[str]:
        """The route lane whose span holds each arc length of ``s_m`` (flattened): the later lane where
        spans share a start, the first or last one beyond the route's ends."""
        spans = self.route.lanes
        s0 = np.array([span.s0_m for span in spans])
        idx = np.clip(np.searchsorted(s0, s_m, side="right") - 1, 0, len(spans) - 1)
        return [spans[i].lane_id for i in np.ravel(idx)]

    # -- internals -------------------------------------------------------------------------------
    def _require(self, what: str) -> ModuleType:
        if self._api is None:
            raise CosimError(f"SumoBridge.{what}: the simulation is not running (start() it; a failed one stays shut)")
        return self._api

    def _net_name(self) -> str:
        return str(self._inputs.net) if self._inputs else str(self._config.net)

    def _setup(self, api: ModuleType, inputs: SumoInputs) -> None:
        cfg = self._config
        if cfg.ego_id is not None:
            self._edges, self._route = take_over(api, cfg, self._dt_s, self._speed_mps, self._plan_geometry)
            self._index_lanes()
            self._weather = LaneWeather.build(cfg.weather, self._route, api)
            self._weather.apply(api.lane, 0.0)
        else:
            routes = api.route.getIDList()
            if cfg.route_id not in routes:
                raise CosimError(f"road.route_id: route {cfg.route_id!r} is not defined in {inputs.routes}; "
                                 f"defined: {sorted(routes)}")
            edges = tuple(api.route.getEdges(cfg.route_id))
            vtype = choose_ego_type(api, cfg, edges, inputs.routes)
            self._edges = edges
            self._route = self._plan_geometry(api, edges, cfg.start_lane, api.vehicletype.getVehicleClass(vtype))
            self._index_lanes()
            self._weather = LaneWeather.build(cfg.weather, self._route, api)
            self._weather.apply(api.lane, 0.0)
            if cfg.traffic.enabled and cfg.traffic.warmup_s > 0.0:
                for _ in range(int(round(cfg.traffic.warmup_s / self._dt_s))):
                    api.simulationStep()
            self._insert(api, edges, vtype)
        ego = self._ego
        api.vehicle.subscribeContext(ego, tc.CMD_GET_VEHICLE_VARIABLE, cfg.traffic.context_radius_m, _CONTEXT_VARS)
        api.vehicle.addSubscriptionFilterDownstreamDistance(cfg.traffic.context_radius_m)
        api.vehicle.addSubscriptionFilterUpstreamDistance(BEHIND_M)
        widest = max(api.edge.getLaneNumber(e) for e in self._edges)
        if widest > 1:  # the filters above see the ego's lane only: on a multi-lane road, every lane around
            api.vehicle.addSubscriptionFilterLanes(list(range(1 - widest, widest)), noOpposite=True,
                                                   downstreamDist=cfg.traffic.context_radius_m, upstreamDist=BEHIND_M)
        self._t0_s = api.simulation.getTime()
        self._last = self._sample(api, 0.0)

    def _plan_geometry(self, api: ModuleType, edges: tuple[str, ...], start_lane: int, vclass: str) -> RouteGeometry:
        c = self._config.curvature
        return geometry_from_sumo(api.lane, edges, start_lane, vclass=vclass,
                                  lane_change_length_m=self._config.lane_change_length_m, method=c.method,
                                  tolerance_m=c.tolerance_m, half_window_m=c.half_window_m,
                                  dense_spacing_m=c.dense_spacing_m)

    def _index_lanes(self) -> None:
        self._normal = index_normal_lanes(self.route)

    def _insert(self, api: ModuleType, edges: tuple[str, ...], vtype: str) -> None:
        insert_ego(api, self._config, self.route, self._normal, edges, vtype, self._ego, self._dt_s, self._speed_mps,
                   self._net_name())

    def _s_of(self, lane_id: str, lane_pos_m: float, x_m: float, y_m: float) -> float:
        s = self.route.s_of(lane_id, lane_pos_m)
        if s is None:  # off the lanes (|e_y| beyond the lane) or on another edge: project near the last s
            hint = self._last.s_m + self._speed_mps * self._dt_s if self._last else None
            s, _ = self.route.project(x_m, y_m, s_hint_m=hint)
        return s

    def _left_network(self, t_s: float) -> CosimError:
        last_s = self._last.s_m if self._last else self._config.start_offset_m
        return CosimError(
            f"ego left the network at t={t_s:.2f} s after s={last_s:.1f} m: route {self._config.route_id!r} "
            f"of {self._net_name()} is {self.route.length_m:.1f} m long (start_offset_m + "
            f"vehicle.vx_mps × duration must stay within it)"
        )

    def _sample(self, api: ModuleType, t_s: float, placed_s: float | None = None) -> EgoSample:
        """Read the ego and its context; ``placed_s`` is the arc length ``set_lateral`` placed it at."""
        me = self._ego
        res = api.vehicle.getContextSubscriptionResults(me)
        ego = res.get(me)
        if ego is None:
            if me not in api.vehicle.getIDList():
                raise self._left_network(t_s)
            v = api.vehicle
            ego = {tc.VAR_POSITION: v.getPosition(me), tc.VAR_SPEED: v.getSpeed(me),
                   tc.VAR_LANE_ID: v.getLaneID(me), tc.VAR_LANEPOSITION: v.getLanePosition(me)}
        x, y = ego[tc.VAR_POSITION]
        # where set_lateral placed the ego, s is exact; SUMO's lane position of an offset point
        # on a chord polyline would add ±1 % ripple and drift (s_{k+1} = s_k + v·Δt exactly)
        s = placed_s if placed_s is not None else self._s_of(ego[tc.VAR_LANE_ID], ego[tc.VAR_LANEPOSITION], x, y)
        route = self.route
        span = route.lane_at(s)
        # the filters act from the first step after subscribing; the results at t = 0 are unfiltered
        radius = self._config.traffic.context_radius_m
        ahead, behind = [], []
        for vid, vals in res.items():
            if vid == me:
                continue
            v_s = self._vehicle_s(vals)
            if 0.0 <= v_s - s <= radius:
                ahead.append(self._vehicle(api, vid, vals, v_s, s))
            elif -BEHIND_M <= v_s - s < 0.0:  # drawn in the video only: no friction reading
                x_v, y_v = vals[tc.VAR_POSITION]
                behind.append(VehicleSample(vid, v_s, v_s - s, x_v, y_v, vals[tc.VAR_SPEED], vals[tc.VAR_LANE_ID],
                                            None))
        ahead.sort(key=lambda vs: vs.distance_ahead_m)
        behind.sort(key=lambda vs: -vs.distance_ahead_m)
        return EgoSample(
            t_s=t_s, s_m=s, x_m=x, y_m=y, speed_mps=ego[tc.VAR_SPEED],
            road_heading_rad=route.heading_at(s), road_kappa_per_m=route.kappa_at(s),
            edge_id=span.edge_id, lane_id=span.lane_id, friction=api.lane.getFriction(span.lane_id),
            traffic=tuple(ahead), behind=tuple(behind),
        )

    def _vehicle_s(self, vals: dict) -> float:
        """A context vehicle's arc length along the ego route."""
        s = self.route.s_of(vals[tc.VAR_LANE_ID], vals[tc.VAR_LANEPOSITION])
        if s is None:  # on a parallel lane of a route edge, else anywhere: project onto the route
            s = self.route.s_on_edge(vals[tc.VAR_LANE_ID], vals[tc.VAR_LANEPOSITION])
        if s is None:
            s, _ = self.route.project(*vals[tc.VAR_POSITION])
        return s

    def _vehicle(self, api: ModuleType, vid: str, vals: dict, s: float, ego_s: float) -> VehicleSample:
        x, y = vals[tc.VAR_POSITION]
        reading = None
        if self._sharing.shares(api.vehicletype, vid, vals[tc.VAR_TYPE]):
            try:
                reading = float(api.vehicle.getParameter(vid, FRICTION_PARAM))
            except (*_SUMO_ERRORS, ValueError):
                reading = None
        return VehicleSample(vid, s, s - ego_s, x, y, vals[tc.VAR_SPEED], vals[tc.VAR_LANE_ID], reading)


def _lane_index(lane_id: str) -> int:
    return int(lane_id.rsplit("_", 1)[1])


def _close_quietly(api: ModuleType) -> None:
    try:
        api.close()
    except _SUMO_ERRORS:
        pass
