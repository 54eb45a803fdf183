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


def check_xml(path: Path, root_tag: str | tuple[str, ...], field: str) -> None:
    """Check that ``path`` is well-formed XML with root element ``root_tag``.

    SUMO 1.28 loaded through libsumo crashes the whole process (segfault) on a
    net file that is not well-formed XML, so every input file is parsed here first.

    Raises
    ------
    CosimError
        Naming ``field`` and the file, if it cannot be read, is not well-formed, or has another root.
    """
    tags = (root_tag,) if isinstance(root_tag, str) else root_tag
    root_tag = "> or <".join(tags)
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
    if len(roots) != 1 or roots[0] not in tags:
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
    """Checked absolute input files of one simulation.

    ``routes`` is the route file that defines the ego's route or vehicle (the first route file);
    ``more_routes`` the others of a sumocfg, ``additional`` its additional files, ``begin_s`` its begin time.
    """

    net: Path
    routes: Path
    flows: Path | None
    more_routes: tuple[Path, ...] = ()
    additional: tuple[Path, ...] = ()
    begin_s: float = 0.0


def checked_inputs(config: SumoRoadConfig, root: Path | None = None) -> SumoInputs:
    """Resolve and check the net, route and flow files of ``config`` (or of its sumocfg)."""
    if config.sumocfg is not None:
        from cosim.sumo.sumocfg import read_sumocfg

        cfg = read_sumocfg(config.sumocfg_path(root))
        check_xml(cfg.net, "net", "road.sumocfg net-file")
        if not cfg.routes:
            raise CosimError(f"road.sumocfg: {cfg.path} names no route-files (the ego needs a route or vehicle)")
        for r in cfg.routes:
            check_xml(r, "routes", "road.sumocfg route-files")
        for a in cfg.additional:
            check_xml(a, ("additional", "add", "routes"), "road.sumocfg additional-files")
        return SumoInputs(cfg.net, cfg.routes[0], None, cfg.routes[1:], cfg.additional, cfg.begin_s)
    net = config.net_path(root)
    check_xml(net, "net", "road.net")
    routes = config.routes_path(root)
    check_xml(routes, "routes", "road.routes")
    flows = config.flows_path(root)
    if flows is not None:
        check_xml(flows, "routes", "road.traffic.flows")
    return SumoInputs(net, routes, flows)


def output_files(config: SumoRoadConfig, output_dir: Path, episode: int = 0) -> dict[str, Path]:
    """SUMO output name → file in the run folder (``sumo_<name>.xml``; ``sumo_<name>.ep<k>.xml`` for episode k > 0)."""
    suffix = "" if episode == 0 else f".ep{episode}"
    return {name: output_dir / f"sumo_{name}{suffix}.xml" for name in config.sumo_outputs}


def sumo_command(config: SumoRoadConfig, inputs: SumoInputs, dt_s: float, seed: int,
                 outputs: dict[str, Path] | None = None) -> list[str]:
    """The SUMO command line (headless for libsumo, sumo-gui for TraCI).

    Teleports are off (``--time-to-teleport -1``) and collisions only warn, so
    SUMO never removes the ego on its own; the ego's movement is ours.
    ``outputs`` adds ``--<name>-output <file>`` per entry.
    """
    files = [inputs.routes, *([inputs.flows] if inputs.flows is not None else []), *inputs.more_routes]
    route_files = ",".join(str(f) for f in files)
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
    if inputs.additional:
        cmd += ["--additional-files", ",".join(str(a) for a in inputs.additional)]
    if inputs.begin_s != 0.0:
        cmd += ["--begin", repr(float(inputs.begin_s))]
    for name, path in (outputs or {}).items():
        path.parent.mkdir(parents=True, exist_ok=True)
        cmd += [f"--{name}-output", str(path)]
    if config.gui:
        cmd += ["--start", "true", "--quit-on-end", "true"]
    return cmd
