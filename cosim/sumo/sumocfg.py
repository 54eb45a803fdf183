"""A user's SUMO configuration (``*.sumocfg``): its net, route and additional files and its begin time.

SUMO resolves the file names in a configuration relative to the configuration
file; so does this reader. Only the input and time sections are read; the
simulation is started with those files and cosim's own options (step length,
seed, teleports off, ...), so the rest of the user's configuration does not
change the co-simulation.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import CosimError

_ALIASES = {
    "net-file": ("net-file", "n"),
    "route-files": ("route-files", "r"),
    "additional-files": ("additional-files", "a"),
    "begin": ("begin", "b"),
}


@dataclass(frozen=True)
class SumoCfg:
    """The parts of a SUMO configuration cosim uses (absolute paths)."""

    path: Path
    net: Path
    routes: tuple[Path, ...]
    additional: tuple[Path, ...]
    begin_s: float


def _value(root: ET.Element, key: str) -> str | None:
    for name in _ALIASES[key]:
        for section in root:
            for el in section:
                if el.tag == name and "value" in el.attrib:
                    return el.attrib["value"]
        el = root.find(name)
        if el is not None and "value" in el.attrib:
            return el.attrib["value"]
    return None


def _files(cfg: Path, text: str | None, what: str) -> tuple[Path, ...]:
    if not text:
        return ()
    out = []
    for name in (n.strip() for n in text.replace(" ", ",").split(",")):
        if not name:
            continue
        p = Path(name)
        p = p if p.is_absolute() else cfg.parent / p
        if not p.is_file():
            raise CosimError(f"road.sumocfg: {cfg} names {what} {name!r}, but {p} does not exist")
        out.append(p.resolve())
    return tuple(out)


def read_sumocfg(path: Path) -> SumoCfg:
    """Read ``path``.

    Raises
    ------
    CosimError
        If it is not a well-formed ``<configuration>``, has no net file, or names files that do not exist.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise CosimError(f"road.sumocfg: cannot read {path} as a SUMO configuration: {exc}") from None
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise CosimError(f"road.sumocfg: {path} has <{root.tag}> at its root; expected a SUMO <configuration>")
    nets = _files(path, _value(root, "net-file"), "net-file")
    if len(nets) != 1:
        raise CosimError(f"road.sumocfg: {path} must name exactly one net-file, got {len(nets)}")
    begin = _value(root, "begin")
    try:
        begin_s = float(begin) if begin is not None else 0.0
    except ValueError:
        raise CosimError(f"road.sumocfg: {path} has begin={begin!r}; expected seconds") from None
    return SumoCfg(path.resolve(), nets[0], _files(path, _value(root, "route-files"), "route-files"),
                   _files(path, _value(root, "additional-files"), "additional-files"), begin_s)
