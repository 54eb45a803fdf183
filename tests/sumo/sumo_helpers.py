"""Helpers for the SUMO tests: configs for the committed nets and their analytic profiles."""

from __future__ import annotations

import json
from pathlib import Path

from cosim.sumo.config import SumoRoadConfig, TrafficConfig

REPO = Path(__file__).resolve().parents[2]
NETS = REPO / "sumo_nets"


def road(net: str, **kwargs) -> SumoRoadConfig:
    """A road config for one of the committed nets; traffic off unless given."""
    kwargs.setdefault("traffic", TrafficConfig(enabled=False))
    return SumoRoadConfig(net=Path("sumo_nets") / f"{net}.net.xml", **kwargs)


def profile(net: str) -> dict:
    """The analytic curvature profile written beside a net."""
    return json.loads((NETS / f"{net}.profile.json").read_text())
