"""Input checks and the SUMO command line, shared by the bridge and the benchmark helpers."""

from __future__ import annotations

import os
import shutil
import sys
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import CosimError
from cosim.sumo.config import SumoRoadConfig


def check_xml(path: Path, root_tag: str, field: str) -> None:
    """Check that ``path`` is well-formed XML with root element ``root_tag``.

    SUMO 1.28 loaded through libsumo crashes the whole process (segfault) on a
    net file that is not well-formed XML, so every input file is parsed here first.

    Raises
    ------
    CosimError
        Naming ``field`` and the file, if it cannot be read, is not well-formed, or has another root.
    """
    roots: list[str] = []
    parser = xml.parsers.expat.ParserCreate()

    def start(name: str, attrs: dict) -> None:
        if not roots:
            roots.append(name)

    parser.StartElementHandler = start
    try:
        with path.open("rb") as fh:
            parser.ParseFile(fh)
    except OSError as exc:
        raise CosimError(f"{field}: cannot read {path}: {exc.strerror}") from None
    except xml.parsers.expat.ExpatError as exc:
        raise CosimError(f"{field}: {path} is not well-formed XML ({exc}); expected a SUMO <{root_tag}> file") from None
    if roots != [root_tag]:
        found = f"<{roots[0]}>" if roots else "no element"
        raise CosimError(f"{field}: {path} has {found} at its root; expected a SUMO <{root_tag}> file")


def sumo_binary(gui: bool) -> str:
    """Path of ``sumo`` / ``sumo-gui`` (the venv's eclipse-sumo wheel first, then $SUMO_HOME, then PATH)."""
    name = "sumo-gui" if gui else "sumo"
    candidates = [Path(sys.executable).parent / name]
    if "SUMO_HOME" in os.environ:
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / name)
    for c in candidates:
        if c.exists():
            return str(c)
    found = shutil.which(name)
    if found is None:
        raise CosimError(f"road.gui: {name} not found (install eclipse-sumo or set SUMO_HOME)")
    return found


@dataclass(frozen=True)
class SumoInputs:
    """Checked absolute input files of one simulation."""

    net: Path
    routes: Path
    flows: Path | None


def checked_inputs(config: SumoRoadConfig, root: Path | None = None) -> SumoInputs:
    """Resolve and check the net, route and flow files of ``config``."""
    net = config.net_path(root)
    check_xml(net, "net", "road.net")
    routes = config.routes_path(root)
    check_xml(routes, "routes", "road.routes")
    flows = config.flows_path(root)
    if flows is not None:
        check_xml(flows, "routes", "road.traffic.flows")
    return SumoInputs(net, routes, flows)


def sumo_command(config: SumoRoadConfig, inputs: SumoInputs, dt_s: float, seed: int) -> list[str]:
    """The SUMO command line (headless for libsumo, sumo-gui for TraCI).

    Teleports are off (``--time-to-teleport -1``) and collisions only warn, so
    SUMO never removes the ego on its own; the ego's movement is ours.
    """
    route_files = str(inputs.routes) if inputs.flows is None else f"{inputs.routes},{inputs.flows}"
    cmd = [
        sumo_binary(config.gui) if config.gui else "sumo",
        "--net-file", str(inputs.net),
        "--route-files", route_files,
        "--step-length", repr(float(dt_s)),
        "--seed", str(int(seed)),
        "--precision", "4",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--xml-validation", "never",
        "--time-to-teleport", "-1",
        "--collision.action", "warn",
        "--device.friction.stdDev", repr(float(config.traffic.friction_noise_std)),
    ]
    if config.gui:
        cmd += ["--start", "true", "--quit-on-end", "true"]
    return cmd
