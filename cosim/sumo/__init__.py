"""SUMO bridge: the single owner of libsumo in a process.

Modules: ``config`` (scenario section ``road: {kind: sumo}``), ``geometry``
(route polyline, κ(s)), ``bridge`` (``SumoBridge``), ``surface`` (weather →
lane friction), ``launch`` (input checks, command line), ``bench`` (step rates).
``SumoBridge`` and the sample types are imported lazily, so that reading a
scenario does not load libsumo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cosim.sumo.config import SumoRoadConfig, TrafficConfig

if TYPE_CHECKING:
    from cosim.sumo.bridge import SumoBridge
    from cosim.sumo.geometry import RouteGeometry
    from cosim.sumo.samples import EgoSample, VehicleSample

__all__ = ["EgoSample", "RouteGeometry", "SumoBridge", "SumoRoadConfig", "TrafficConfig", "VehicleSample"]

_LAZY = {
    "SumoBridge": "cosim.sumo.bridge",
    "EgoSample": "cosim.sumo.samples",
    "VehicleSample": "cosim.sumo.samples",
    "RouteGeometry": "cosim.sumo.geometry",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'cosim.sumo' has no attribute {name!r}")
