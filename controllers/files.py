"""Writing files so that a reader never sees half of one (cosim imports this; controllers needs it too)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: Path, content: str | bytes | Callable[[Path], None]) -> None:
    """Write ``content`` to a temporary file beside ``path`` and rename it over ``path``.

    ``content``: text, bytes, or a function that writes the temporary path it is given (e.g.
    ``np.savez_compressed``). The temporary name carries the process id, so concurrent writers
    of the same file never share one; the rename is atomic on POSIX, so an interrupted write
    (even kill -9) leaves either the old file or the new one.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{''.join(path.suffixes[-1:])}")
    try:
        if isinstance(content, str):
            tmp.write_text(content)
        elif isinstance(content, bytes):
            tmp.write_bytes(content)
        else:
            content(tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
