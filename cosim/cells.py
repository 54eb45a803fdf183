"""Cells of a batch: one resolved scenario each, run to one cell document (metrics per episode).

What a worker does (`run_cell`), whichever backend (`cosim.backends`) runs it; the driver that
stores the documents is `cosim.batch`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.kinds import CONTROLLERS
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
SOLVER_FALLBACKS = ("mpc_osqp_failures", "filter_solver_failed")  # episode counters: the MPC's, the filter's


def _failed_entry(scenario: Scenario, spec, error: str) -> dict[str, Any]:
    entry: dict[str, Any] = {"episode": spec.index, "controller": scenario.controller.kind, "x0": list(spec.x0),
                             "seed": spec.seed}
    kind = CONTROLLERS[scenario.controller.kind]
    if kind.learned:
        entry["sac_seed"] = scenario.controller.sac.seed
    if kind.scheduled:
        entry["scheduler"] = scenario.scheduler.kind
    entry["error"] = error
    return entry


def intervention_size(res) -> dict[str, float]:
    """How far the safety filter moved the SAC command (|δ − δ_SAC| over the steps it ran): mean and max
    as `filter_intervention_mean_abs` / `_max_abs` [rad]; empty for a controller without the column."""
    if res.recorded is None or "intervention" not in res.recorded.columns:
        return {}
    dev = np.abs(res.recorded.column("intervention"))
    dev = dev[np.isfinite(dev)]
    if not len(dev):
        return {}
    return {"filter_intervention_mean_abs": float(dev.mean()), "filter_intervention_max_abs": float(dev.max())}


def run_cell(cell: Cell, keep_traces: bool = False) -> dict[str, Any]:
    """Run every episode of the cell's scenario; the cell document (metrics per episode).

    An episode that raises is kept as an entry with `error` (and no metrics); one that
    fails mid-run keeps its partial metrics but carries `error` too. With `keep_traces`,
    the first episode's time series of `TRACE_KEEP` are kept for plots.
    """

    from cosim.episode import run_episode
    from cosim.runs import episode_entry

    entries, first = [], None
    for spec in cell.scenario.episodes():
        try:
            res = run_episode(cell.scenario, spec)
        except Exception as exc:  # noqa: BLE001 - any failure of one episode is that episode's error
            entries.append(_failed_entry(cell.scenario, spec, f"{type(exc).__name__}: {exc}".splitlines()[0]))
            continue
        entry = episode_entry(cell.scenario, res)
        # every solver failure a controller fell back from (never silent): the MPC's OSQP, the filter's QP
        entry["solver_fallbacks"] = sum(res.counters.get(k, 0) for k in SOLVER_FALLBACKS)
        entry.update(intervention_size(res))
        entries.append(entry)
        if res.recorded is not None:
            res.recorded.discard()  # a cell keeps metrics (and the first trace's columns in memory), no chunks
        first = first or res
    doc: dict[str, Any] = {
        "label": cell.label,
        "hash": cell_hash(cell),
        "scenario": cell.scenario.model_dump(mode="json"),
        "episodes": entries,
        "errors": sum("error" in e for e in entries),
    }
    if keep_traces and first is not None:
        doc["trace"] = {k: [None if v != v else v for v in first.trace[k].tolist()]
                        for k in TRACE_KEEP if k in first.trace}
    return doc


def errored_doc(cell: Cell, error: str) -> dict[str, Any]:
    """The document of a cell whose worker never returned (died every time it was tried)."""
    entries = [_failed_entry(cell.scenario, spec, error) for spec in cell.scenario.episodes()]
    return {"label": cell.label, "hash": cell_hash(cell), "scenario": cell.scenario.model_dump(mode="json"),
            "episodes": entries, "errors": len(entries)}


def doc_errors(doc: dict[str, Any]) -> int:
    return sum("error" in e for e in doc["episodes"])
