"""Scenario section ``road: {kind: sumo, ...}``: which net, where the ego starts, traffic and weather.

Relative paths (``net``, ``routes``, ``sumocfg``) resolve against the folder of
the scenario file, as SUMO's own configuration files do; a path that is not
there and starts with ``sumo_nets/`` names one of the nets bundled with the
package (:func:`cosim.sumo.paths.bundled_nets_dirs`). The scenario's folder is
carried as a private attribute (``base_dir``), set when a scenario file is
validated, so it never enters the scenario's hash.

Fields added after the first release are left out of the dumped scenario while
they hold their defaults (``_NEW_FIELD_DEFAULTS``): the hash of every scenario
written before them, and so its run folder, stays the same.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import (
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from controllers.params import Params
from cosim.errors import CosimError
from cosim.sumo.paths import resolve_input
from cosim.weather import WeatherTimeline


class TrafficConfig(Params):
    """Background traffic on the ego's route.

    Vehicles come from two sources: ``vehicles_ahead`` vehicles placed ahead of
    the ego when it starts (``ahead_spacing_m`` apart, the first one
    ``ahead_spacing_m`` ahead), and the net's flows (``<net>.flows.rou.xml``),
    which enter at the start of the route; ``warmup_s`` of simulation before
    the ego starts lets the flows fill the road. All background vehicles drive
    faster than the ego (≥ 16.7 m/s), so the ego (speed mode 0) never runs into one.
    """

    enabled: bool = True
    flows: bool = True
    vehicles_ahead: int = Field(3, ge=0, le=100)
    ahead_spacing_m: float = Field(50.0, gt=10.0)
    warmup_s: float = Field(0.0, ge=0.0, le=3600.0)
    context_radius_m: float = Field(300.0, gt=0.0, description="look-ahead of the ego's context subscription (m)")
    friction_device_share: float = Field(
        1.0, ge=0.0, le=1.0, description="share of background vehicles that report their friction reading"
    )
    friction_noise_std: float = Field(0.1, ge=0.0, description="std of SUMO's friction device reading")


class CurvatureConfig(Params):
    """How κ(s) is fitted to the route polyline (:mod:`cosim.sumo.curvature`).

    ``auto``: the windowed heading fit (±``half_window_m``) where the polyline is dense (every
    vertex at which it turns has chords ≤ ``dense_spacing_m``), else the smoothing spline whose
    RMS distance from the vertices is ``tolerance_m``. ``window`` / ``spline`` force one.
    """

    method: Literal["auto", "window", "spline"] = "auto"
    tolerance_m: float = Field(0.02, ge=0.0, le=1.0, description="RMS spline-to-vertex distance (m)")
    half_window_m: float = Field(3.0, gt=0.0, le=50.0)
    dense_spacing_m: float = Field(2.0, gt=0.0)


_OUTPUT_NAME = r"^[a-z][a-z0-9-]*$"
# fields added after the first release: left out of the dump while at their default (keeps old hashes)
_NEW_FIELD_DEFAULTS: dict[str, Any] = {
    "sumocfg": None, "ego_id": None, "ego_type": None, "start_lane": 0, "lane_change_length_m": 60.0,
    "curvature": CurvatureConfig(), "sumo_outputs": (),
}


class SumoRoadConfig(Params):
    """A road taken from a SUMO net; the ego drives ``route_id`` at the scenario's ``vehicle.vx_mps``.

    Either ``net`` (+ ``routes``) or ``sumocfg`` (a SUMO configuration: its net, route and
    additional files and begin time are used). The ego is added as vehicle ``ego`` on ``route_id``
    (type ``ego_type``, else the route file's vType ``ego``, else SUMO's default type, which must
    be allowed on the route's lanes), or it is the vehicle ``ego_id`` of the route files, taken
    over when it departs. ``sumo_outputs`` names SUMO outputs (``fcd``, ``tripinfo``, ``summary``,
    ...: the option ``--<name>-output``) written into the run folder as ``sumo_<name>.xml`` when
    ``cosim run`` binds one (:func:`bind_run_folder`); without a bound folder they are not written.
    With ``ego_id`` the ego's surroundings are the configuration's own traffic: ``traffic.vehicles_ahead``
    and ``traffic.warmup_s`` apply to an added ego only.
    """

    has_route: ClassVar[bool] = True  # a route geometry: V2X sources live along it, split mode can serve it
    kind: Literal["sumo"] = "sumo"
    net: Path | None = Field(None, description="*.net.xml, relative to the scenario file or absolute")
    routes: Path | None = Field(None, description="route file (vTypes + routes); None = <net stem>.rou.xml beside it")
    route_id: str = "ego_route"
    start_offset_m: float = Field(0.0, ge=0.0, description="ego start along its route (m)")
    gui: bool = False
    traffic: TrafficConfig = TrafficConfig()
    weather: WeatherTimeline = WeatherTimeline()
    sumocfg: Path | None = Field(None, description="a SUMO *.sumocfg instead of net/routes")
    ego_id: str | None = Field(None, min_length=1, description="a vehicle of the route files to take over as ego")
    ego_type: str | None = Field(None, min_length=1, description="vType of the added ego (default: 'ego' if defined)")
    start_lane: int = Field(0, ge=0, description="lane index of the ego on the first route edge")
    lane_change_length_m: float = Field(60.0, gt=1.0, description="length of one lane change on the path (m)")
    curvature: CurvatureConfig = CurvatureConfig()
    sumo_outputs: tuple[str, ...] = Field((), description="SUMO outputs into the run folder, e.g. [fcd, tripinfo]")

    _base_dir: Path | None = PrivateAttr(None)
    _output_dir: Path | None = PrivateAttr(None)

    @field_validator("sumo_outputs")
    @classmethod
    def _output_names(cls, names: tuple[str, ...]) -> tuple[str, ...]:
        import re

        for name in names:
            if not re.match(_OUTPUT_NAME, name) or name.endswith("-output"):
                raise ValueError(f"expected SUMO output names like fcd, tripinfo, summary, got {name!r}")
        if len(set(names)) != len(names):
            raise ValueError(f"each output once, got {list(names)}")
        return names

    @model_validator(mode="after")
    def _one_source(self, info: ValidationInfo) -> SumoRoadConfig:
        if (self.net is None) == (self.sumocfg is None):
            raise ValueError("give either net (a *.net.xml) or sumocfg (a *.sumocfg), not both or neither")
        if self.sumocfg is not None and self.routes is not None:
            raise ValueError("routes come from the sumocfg's route-files when sumocfg is given")
        if self.ego_id is not None and self.start_offset_m != 0.0:
            raise ValueError("start_offset_m applies to an added ego; ego_id starts where its vehicle departs")
        base = (info.context or {}).get("base_dir") if info is not None else None
        if base is not None:
            self._base_dir = Path(base).resolve()
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        data = handler(self)
        for name, default in _NEW_FIELD_DEFAULTS.items():
            if getattr(self, name) == default:
                data.pop(name, None)
        return data

    @property
    def base_dir(self) -> Path | None:
        """Folder of the scenario file relative paths resolve against (None: the working directory)."""
        return self._base_dir

    @property
    def output_dir(self) -> Path | None:
        """The run folder ``sumo_outputs`` are written into (None: not bound, nothing is written)."""
        return self._output_dir

    def with_base_dir(self, base_dir: Path | None) -> SumoRoadConfig:
        """A copy whose relative paths resolve against ``base_dir``."""
        copy = self.model_copy()
        copy._base_dir = None if base_dir is None else Path(base_dir)
        return copy

    def with_output_dir(self, output_dir: Path | None) -> SumoRoadConfig:
        """A copy that writes its ``sumo_outputs`` into ``output_dir`` (the run folder)."""
        copy = self.model_copy()
        copy._output_dir = None if output_dir is None else Path(output_dir).resolve()
        return copy

    def _base(self, root: Path | None) -> Path | None:
        return root if root is not None else self._base_dir

    def net_path(self, root: Path | None = None) -> Path:
        """Absolute path of the net file (``net``, or the sumocfg's net-file).

        Raises
        ------
        CosimError
            If it does not exist or is not a ``.net.xml`` file.
        """
        if self.net is None:
            from cosim.sumo.sumocfg import read_sumocfg

            return read_sumocfg(self.sumocfg_path(root)).net
        path = resolve_input(self.net, self._base(root), "road.net", "a SUMO *.net.xml")
        if not path.name.endswith(".net.xml"):
            raise CosimError(f"road.net: expected a SUMO *.net.xml file, got {path.name}")
        return path

    def sumocfg_path(self, root: Path | None = None) -> Path:
        """Absolute path of ``sumocfg``."""
        assert self.sumocfg is not None
        return resolve_input(self.sumocfg, self._base(root), "road.sumocfg", "a SUMO *.sumocfg")

    def _beside(self, suffix: str, root: Path | None) -> Path:
        net = self.net_path(root)
        return net.with_name(net.name.removesuffix(".net.xml") + suffix)

    def routes_path(self, root: Path | None = None) -> Path:
        """Absolute path of the route file (``routes`` or ``<net stem>.rou.xml``)."""
        if self.routes is None:
            path = self._beside(".rou.xml", root)
            if not path.is_file():
                raise CosimError(f"road.routes: route file {path} does not exist "
                                 f"(expected vTypes and route {self.route_id!r})")
            return path
        return resolve_input(self.routes, self._base(root), "road.routes",
                             f"a SUMO route file with route {self.route_id!r}")

    def flows_path(self, root: Path | None = None) -> Path | None:
        """Absolute path of ``<net stem>.flows.rou.xml`` if traffic flows are on and it exists (not with sumocfg)."""
        if not (self.traffic.enabled and self.traffic.flows) or self.sumocfg is not None:
            return None
        path = self._beside(".flows.rou.xml", root)
        return path if path.is_file() else None


def bind_run_folder(scenario, out_dir: Path):
    """``scenario`` with its SUMO road (if any) writing ``sumo_outputs`` into ``out_dir``; the hash is unchanged."""
    road = scenario.road
    if not isinstance(road, SumoRoadConfig) or not road.sumo_outputs:
        return scenario
    return scenario.model_copy(update={"road": road.with_output_dir(out_dir)})
