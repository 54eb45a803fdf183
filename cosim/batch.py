"""The batch runner shared by `cosim reproduce` and `cosim ablate`: cells in parallel, resumable.

A cell is one resolved scenario (all of its episodes). Each finished cell is
written to `<store>/cells/<hash>.json` by write-then-rename, so an interrupted
batch (even by kill -9) leaves only whole cells behind; rerun, it loads those and
computes only what is missing. Nothing is computed or written twice.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.files import atomic_write
from cosim import jsonio
from cosim.scenario import Scenario


@dataclass(frozen=True)
class Cell:
    """One unit of batch work: a label for tables and the fully resolved scenario."""

    label: dict[str, Any]
    scenario: Scenario


def cell_hash(cell: Cell) -> str:
    from cosim.runs import scenario_hash

    return scenario_hash(cell.scenario)


TRACE_KEEP = ("t", "s", "e_y", "delta", "lambda", "mu_true", "kappa")


def run_cell(cell: Cell, keep_traces: bool = False) -> dict[str, Any]:
    """Run every episode of the cell's scenario; the cell document (metrics per episode).

    With `keep_traces`, the first episode's time series of `TRACE_KEEP` are kept for plots.
    """
    from cosim.episode import run_episode
    from cosim.runs import episode_entry

    results = [run_episode(cell.scenario, spec) for spec in cell.scenario.episodes()]
    doc: dict[str, Any] = {
        "label": cell.label,
        "hash": cell_hash(cell),
        "scenario": cell.scenario.model_dump(mode="json"),
        "episodes": [episode_entry(cell.scenario, r) for r in results],
    }
    if keep_traces and results:
        doc["trace"] = {k: [None if v != v else v for v in results[0].trace[k].tolist()]
                        for k in TRACE_KEEP if k in results[0].trace}
    return doc


def _store_file(store: Path, cell: Cell) -> Path:
    return store / "cells" / f"{cell_hash(cell)}.json"


def _worker(args: tuple[Cell, str, bool]) -> str:
    cell, store, keep = args
    path = _store_file(Path(store), cell)
    atomic_write(path, jsonio.dumps(run_cell(cell, keep), sort_keys=True) + "\n")
    return str(path)


def run_cells(
    cells: list[Cell], store: Path, workers: int = 2, desc: str = "cells", keep_traces: bool = False
) -> list[dict[str, Any]]:
    """Run the missing cells (in `workers` processes) and return every cell's document, in input order."""
    from tqdm import tqdm

    unique: dict[str, Cell] = {}
    for cell in cells:
        unique.setdefault(cell_hash(cell), cell)
    todo = [c for c in unique.values() if not _store_file(store, c).is_file()]
    done_before = len(unique) - len(todo)
    bar = tqdm(total=len(unique), initial=done_before, desc=desc, file=sys.stderr, disable=None, unit="cell")
    jobs = [(c, str(store), keep_traces) for c in todo]
    if workers <= 1 or len(todo) <= 1:
        for job in jobs:
            _worker(job)
            bar.update()
    else:
        ctx = mp.get_context("forkserver")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            for fut in as_completed([pool.submit(_worker, j) for j in jobs]):
                fut.result()
                bar.update()
    bar.close()
    docs = {h: json.loads(_store_file(store, c).read_text()) for h, c in unique.items()}
    return [docs[cell_hash(c)] for c in cells]
