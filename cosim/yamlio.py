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
MAX_DEPTH = 64  # a scenario nests about 6 levels deep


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
        _check_depth(text, source)  # before composing: PyYAML's composer recurses once per level
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if node is None:
            return None
        _check_expanded_size(node, source)
        loader = yaml.SafeLoader("")  # construct the document from the node already composed
        try:
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CosimError(f"{source}: malformed YAML{where}: {problem}") from None


def _check_depth(text: str, source: str) -> None:
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):  # the parser is a state machine: no recursion
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                raise CosimError(f"{source}: the YAML nests deeper than {MAX_DEPTH} levels; "
                                 "expected a scenario-shaped document")
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def _check_expanded_size(root: yaml.Node, source: str) -> None:
    """Count the document's values with every alias expanded, without building it (iteratively)."""
    size: dict[int, int] = {}  # node id -> expanded size, once known
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    active: set[int] = set()
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if key in size:
            continue
        kids = ([n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
                else node.value if isinstance(node, yaml.SequenceNode) else [])
        if children_done:
            active.discard(key)
            size[key] = 1 + sum(size[id(k)] for k in kids)
            if size[key] > MAX_NODES:
                raise CosimError(f"{source}: the YAML expands to more than {MAX_NODES} values (aliases counted "
                                 "each time they are used); expected a scenario-sized document")
            continue
        if key in active:
            raise CosimError(f"{source}: a YAML alias refers to itself")
        active.add(key)
        stack.append((node, True))
        stack.extend((k, False) for k in kids if id(k) not in size)
