"""The one batch runner (`cosim batch`, `cosim ablate`, `cosim reproduce`): cells in parallel, resumable.

A cell is one resolved scenario (all of its episodes). Workers (a local process pool
or Ray tasks, `cosim.backends`) compute cell documents and hand them back; the driver
alone writes each finished cell to `<store>/cells/<hash>.json` by write-then-rename,
so an interrupted batch (Ctrl-C or kill -9) leaves only whole cells behind; rerun, it
loads those and computes only what is missing. Nothing is written twice. A lock file
keeps a second driver off the same store.

An episode that fails (a `CosimError` mid-run with its partial trace, or any
exception) is an error, never a success: its entry carries `error`, the cell counts
it, and an errored cell is computed again on the next run unless `retry_errors` is off.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.files import atomic_write
from cosim import jsonio
from cosim.cells import Cell, cell_hash, doc_errors, errored_doc, run_cell  # noqa: F401 (the batch API)
from cosim.errors import CosimError


def _store_file(store: Path, key: str) -> Path:
    return store / "cells" / f"{key}.json"


def _write_cell(path: Path, doc: dict[str, Any]) -> None:
    atomic_write(path, jsonio.dumps(doc, sort_keys=True) + "\n")


@contextlib.contextmanager
def store_lock(store: Path):
    """Hold `<store>/.lock` (flock: released by the kernel even on kill -9) or fail at once."""
    store.mkdir(parents=True, exist_ok=True)
    fd = os.open(store / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise CosimError(f"{store}: the store is in use by another batch driver (pid {holder})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


@dataclass
class BatchOutcome:
    """Every cell's document (input order), the cells computed now, and the failures."""

    docs: list[dict[str, Any]]
    computed: int = 0
    failed: list[dict[str, Any]] = field(default_factory=list)  # {"label", "hash", "errors", "first"}

    @property
    def failed_episodes(self) -> int:
        return sum(f["errors"] for f in self.failed)


def run_batch(cells: list[Cell], store: Path, workers: int = 2, desc: str = "cells", keep_traces: bool = False,
              backend: str = "local", address: str | None = None, retry_errors: bool = True) -> BatchOutcome:
    """Run the missing (and, with `retry_errors`, the errored) cells on `backend`; every cell's document.

    Ctrl-C stops the workers and raises KeyboardInterrupt with every finished cell on disk.
    """
    from cosim.backends import BACKENDS
    from cosim.progress import progress_bar

    if backend not in BACKENDS:
        raise CosimError(f"--backend: expected one of {sorted(BACKENDS)}, got {backend!r}")
    if workers < 1:
        raise CosimError(f"--workers: expected a positive number of workers, got {workers}")
    unique: dict[str, Cell] = {}
    for cell in cells:
        unique.setdefault(cell_hash(cell), cell)
    docs: dict[str, dict[str, Any]] = {}
    with store_lock(store):
        for key in unique:
            path = _store_file(store, key)
            if path.is_file():
                doc = json.loads(path.read_text())
                if not (retry_errors and doc_errors(doc)):
                    docs[key] = doc
        todo = {k: c for k, c in unique.items() if k not in docs}
        failed = sum(1 for d in docs.values() if doc_errors(d))
        bar = progress_bar(len(unique), initial=len(docs), desc=desc, unit="cell", postfix={"failed": failed})

        def on_done(key: str, doc: dict[str, Any]) -> None:
            nonlocal failed
            _write_cell(_store_file(store, key), doc)
            docs[key] = doc
            if doc_errors(doc):
                failed += 1
                bar.set_postfix(failed=failed, refresh=False)
            bar.update()

        try:
            if todo:
                BACKENDS[backend](todo, on_done, workers=workers, keep_traces=keep_traces, address=address)
        finally:
            bar.close()
    out = BatchOutcome([docs[cell_hash(c)] for c in cells], computed=len(todo))
    for key, cell in unique.items():
        if n := doc_errors(docs[key]):
            first = next(e["error"] for e in docs[key]["episodes"] if "error" in e)
            out.failed.append({"label": cell.label, "hash": key, "errors": n, "first": first})
    return out


def run_cells(cells: list[Cell], store: Path, workers: int = 2, desc: str = "cells", keep_traces: bool = False,
              backend: str = "local", address: str | None = None) -> list[dict[str, Any]]:
    """`run_batch` for the presets (`cosim ablate`, `cosim reproduce`): every cell's document, in input order."""
    return run_batch(cells, store, workers, desc, keep_traces, backend, address).docs
