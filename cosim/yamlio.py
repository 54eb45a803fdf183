"""YAML a user hands us, read safely: bounded size, UTF-8, no alias bombs, one clear error line.

`yaml.safe_load` builds whatever the text asks for: a few lines of nested aliases (an
"alias bomb") expand to billions of nodes. Here the text is first composed into its node
graph, whose size with every alias expanded is counted without building it; only a
document below `MAX_NODES` is then constructed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from cosim.errors import CosimError

MAX_FILE_BYTES = 2_000_000
MAX_NODES = 200_000  # a scenario has a few hundred; a study's grid a few thousand


def read_yaml(path: Path) -> Any:
    """The document of the YAML file ``path``; CosimError naming the file for anything wrong with it."""
    if not path.is_file():
        raise CosimError(f"{path}: file not found")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise CosimError(f"{path}: {size} bytes; expected a YAML file of at most {MAX_FILE_BYTES} bytes")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CosimError(f"{path}: not UTF-8 text (byte {exc.start} is {raw[exc.start]:#04x})") from None
    return parse_yaml(text, str(path))


def parse_yaml(text: str, source: str) -> Any:
    """The document of ``text``; ``source`` names it in errors."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if node is None:
            return None
        _expanded_size(node, {}, set(), source)
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CosimError(f"{source}: malformed YAML{where}: {problem}") from None


def _expanded_size(node: yaml.Node, memo: dict[int, int], active: set[int], source: str) -> int:
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise CosimError(f"{source}: a YAML alias refers to itself")
    active.add(key)
    size = 1
    if isinstance(node, yaml.MappingNode):
        children = [n for pair in node.value for n in pair]
    elif isinstance(node, yaml.SequenceNode):
        children = node.value
    else:
        children = []
    for child in children:
        size += _expanded_size(child, memo, active, source)
        if size > MAX_NODES:
            raise CosimError(f"{source}: the YAML expands to more than {MAX_NODES} values (aliases counted "
                             "each time they are used); expected a scenario-sized document")
    active.discard(key)
    memo[key] = size
    return size
