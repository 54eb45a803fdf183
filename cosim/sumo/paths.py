"""Where a scenario's SUMO files are: relative to the scenario file, or one of the bundled nets.

The nets in ``sumo_nets/`` are package data of the distribution (the
``sumo_nets`` package directory, see pyproject.toml), so that a scenario that
names ``sumo_nets/wet_curve.net.xml`` runs from any directory after a plain
``pip install``, not only from a checkout.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from cosim.errors import CosimError

BUNDLED_PREFIX = "sumo_nets"
_CHECKOUT_NETS = Path(__file__).resolve().parents[2] / BUNDLED_PREFIX


def bundled_nets_dirs() -> list[Path]:
    """Folders holding the bundled nets: the installed ``sumo_nets`` package data, then a checkout's."""
    dirs: list[Path] = []
    spec = importlib.util.find_spec(BUNDLED_PREFIX)
    if spec is not None and spec.submodule_search_locations:
        dirs += [Path(p) for p in spec.submodule_search_locations]
    if _CHECKOUT_NETS not in dirs:
        dirs.append(_CHECKOUT_NETS)
    return [d for d in dirs if d.is_dir()]


def candidates(path: Path, base_dir: Path | None) -> list[Path]:
    """Where a scenario path may be: itself if absolute; else under ``base_dir`` (or the working
    directory), then, for ``sumo_nets/<file>``, in the bundled nets."""
    if path.is_absolute():
        return [path]
    out = [(base_dir if base_dir is not None else Path.cwd()) / path]
    parts = path.parts
    if len(parts) >= 2 and parts[0] == BUNDLED_PREFIX:
        out += [d.joinpath(*parts[1:]) for d in bundled_nets_dirs()]
    return out


def resolve_input(path: Path, base_dir: Path | None, field: str, expected: str) -> Path:
    """The first existing candidate of ``path`` (absolute).

    Raises
    ------
    CosimError
        Naming ``field``, the places looked at and what was expected, if none exists.
    """
    tried = candidates(Path(path), base_dir)
    for c in tried:
        try:
            if c.is_file():
                return c.resolve()
        except OSError as exc:  # a name the file system refuses (too long, say): is_file raises on it
            raise CosimError(f"{field}: {str(path)[:80]}{'...' if len(str(path)) > 80 else ''} is not a usable "
                             f"file name ({exc.strerror})") from None
    where = ", ".join(str(c) for c in tried)
    raise CosimError(f"{field}: file {path} does not exist (looked at {where}; expected {expected})")
