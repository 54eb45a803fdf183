"""The per-step trace of an episode: in memory while it is short, streamed to disk in chunks when long.

A trace of at most `MEMORY_ROWS` rows (a 400-step paper episode, a 30 s SUMO run, anything up
to ~2.8 h of simulated time) is kept whole in memory, exactly as its consumers (metrics,
plots, the CSV) read it. A longer one is written to a spill folder in chunks of `CHUNK_ROWS`
rows as it is recorded, so the memory of a run does not grow with its length: the metrics are
then computed by one pass over the chunks, the CSV is streamed from them, and the in-memory
trace the figures and batch tables read is every `stride`-th row (`Trace.stride`).
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.metrics import episode_metrics

MEMORY_ROWS = 200_000
CHUNK_ROWS = 50_000
PLOT_ROWS = 20_000  # rows a spilled trace keeps in memory for figures and batch tables (at most ~2x this)


@dataclass
class Trace:
    """What an episode recorded: the columns in memory (whole, or every `stride`-th row) and any chunks."""

    columns: dict[str, np.ndarray]
    rows: int
    stride: int = 1
    chunks: list[Path] = field(default_factory=list)  # spilled rows, in order (empty: `columns` is whole)

    def iter_chunks(self) -> Iterator[dict[str, np.ndarray]]:
        """The whole trace, a chunk at a time (the columns themselves when nothing was spilled)."""
        if not self.chunks:
            yield self.columns
            return
        for path in self.chunks:
            with np.load(path) as data:
                yield {k: data[k] for k in data.files}

    def column(self, name: str) -> np.ndarray:
        """One whole column (NaN where a row has none), gathered from the chunks if the trace spilled."""
        if not self.chunks:
            return self.columns.get(name, np.full(self.rows, np.nan))
        return np.concatenate([c.get(name, np.full(len(next(iter(c.values()))), np.nan))
                               for c in self.iter_chunks()])

    def metrics(self) -> dict[str, float | bool]:
        """The paper's metrics (`cosim.metrics`) from e_y(1..T) and delta(0..T-1): the same numbers spilled or not.

        Only these two columns are gathered whole (8 bytes a row each), never the trace.
        """
        e_y = self.column("e_y")[1:]
        delta = self.column("delta")[:-1] if "delta" in self.columns else np.zeros(0)
        return episode_metrics(e_y, delta) if len(e_y) else {}

    def nansum(self, column: str) -> float:
        return float(sum(np.nansum(c[column]) for c in self.iter_chunks() if column in c))

    def discard(self) -> None:
        """Remove the spill folder (once the run folder is written)."""
        if self.chunks:
            shutil.rmtree(self.chunks[0].parent, ignore_errors=True)


class TraceRecorder:
    """Column-wise trace; info keys may appear at any step (missing entries are NaN)."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self.spill = steps + 1 > MEMORY_ROWS
        self.capacity = CHUNK_ROWS if self.spill else steps + 1
        self.stride = max(1, math.ceil((steps + 1) / PLOT_ROWS)) if self.spill else 1
        self.columns: dict[str, np.ndarray] = {}  # the current block (the whole trace without spilling)
        self.rows = 0
        self._base = 0
        self._chunks: list[Path] = []
        self._folder: Path | None = None
        self._kept: dict[str, list[np.ndarray]] = {}

    def record(self, k: int, values: dict[str, float]) -> None:
        i = k - self._base
        if i >= self.capacity:
            self._flush()
            i = k - self._base
        for key, value in values.items():
            col = self.columns.get(key)
            if col is None:
                col = self.columns[key] = np.full(self.capacity, np.nan)
            col[i] = value
        self.rows = max(self.rows, k + 1)

    def _flush(self) -> None:
        if self._folder is None:
            self._folder = Path(tempfile.mkdtemp(prefix="cosim-trace-"))
        n = self.rows - self._base
        block = {key: col[:n] for key, col in self.columns.items()}
        path = self._folder / f"chunk_{len(self._chunks):06d}.npz"
        np.savez(path, **block)
        self._chunks.append(path)
        offset = (-self._base) % self.stride  # keep the rows whose index is a multiple of the stride
        for key, col in block.items():
            self._kept.setdefault(key, [np.full(len(range(0, self._base, self.stride)), np.nan)])
            self._kept[key].append(col[offset::self.stride].copy())  # a copy: the chunk itself is let go
        for key in self._kept:
            if key not in block:
                self._kept[key].append(np.full(len(range(offset, n, self.stride)), np.nan))
        self._base += n
        self.columns = {}

    def result(self) -> Trace:
        if not self.spill:
            return Trace({key: col[: self.rows] for key, col in self.columns.items()}, self.rows)
        if self.rows > self._base:
            self._flush()
        return Trace({key: np.concatenate(parts) for key, parts in self._kept.items()}, self.rows, self.stride,
                     list(self._chunks))
