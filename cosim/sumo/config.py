"""Scenario section ``road: {kind: sumo, ...}``: which net, where the ego starts, traffic and weather."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field

from controllers.params import Params
from cosim.errors import CosimError
from cosim.weather import WeatherTimeline

REPO_ROOT = Path(__file__).resolve().parents[2]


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


class SumoRoadConfig(Params):
    """A road taken from a SUMO net; the ego drives ``route_id`` at the scenario's ``vehicle.vx_mps``."""

    has_route: ClassVar[bool] = True  # a route geometry: V2X sources live along it, split mode can serve it
    kind: Literal["sumo"] = "sumo"
    net: Path = Field(description="*.net.xml, relative to the repository root or absolute")
    routes: Path | None = Field(None, description="route file (vTypes + routes); None = <net stem>.rou.xml beside it")
    route_id: str = "ego_route"
    start_offset_m: float = Field(0.0, ge=0.0, description="ego start along its route (m)")
    gui: bool = False
    traffic: TrafficConfig = TrafficConfig()
    weather: WeatherTimeline = WeatherTimeline()

    def net_path(self, root: Path | None = None) -> Path:
        """Absolute path of the net file.

        Raises
        ------
        CosimError
            If it does not exist or is not a ``.net.xml`` file.
        """
        path = self.net if self.net.is_absolute() else (root or REPO_ROOT) / self.net
        if not path.is_file():
            raise CosimError(f"road.net: file {path} does not exist (expected a SUMO *.net.xml)")
        if not path.name.endswith(".net.xml"):
            raise CosimError(f"road.net: expected a SUMO *.net.xml file, got {path.name}")
        return path

    def _beside(self, suffix: str, root: Path | None) -> Path:
        net = self.net_path(root)
        return net.with_name(net.name.removesuffix(".net.xml") + suffix)

    def routes_path(self, root: Path | None = None) -> Path:
        """Absolute path of the route file (``routes`` or ``<net stem>.rou.xml``)."""
        if self.routes is None:
            path = self._beside(".rou.xml", root)
        else:
            path = self.routes if self.routes.is_absolute() else (root or REPO_ROOT) / self.routes
        if not path.is_file():
            raise CosimError(
                f"road.routes: route file {path} does not exist (expected vTypes and route {self.route_id!r})"
            )
        return path

    def flows_path(self, root: Path | None = None) -> Path | None:
        """Absolute path of ``<net stem>.flows.rou.xml`` if traffic flows are on and it exists."""
        if not (self.traffic.enabled and self.traffic.flows):
            return None
        path = self._beside(".flows.rou.xml", root)
        return path if path.is_file() else None
