"""`cosim ablate`: scheduler variants x controllers x SAC seeds over a scenario suite, in parallel, resumable.

A suite is a folder of scenario files, a YAML file listing them (`scenarios: [...]`,
relative to the suite file), or one scenario file. Each (scenario, controller, scheduler, SAC seed) is one
cell of the shared batch runner; only the hybrid varies with the scheduler. Writes
`results.json`, `results.md` and plots (lambda(t), e_y(t) per variant; a chart of
RMSE, max|e_y| and divergences per scheduler and scenario).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from controllers.kinds import CONTROLLERS
from controllers.schedulers.variants import VARIANTS
from cosim import jsonio
from cosim.batch import Cell, run_batch
from cosim.errors import CosimError
from cosim.scenario import load_scenario

# the defaults come from the kinds themselves: every scheduler variant, the controllers that say so
DEFAULT_SCHEDULERS = tuple(VARIANTS)
DEFAULT_CONTROLLERS = tuple(sorted((k for k, kind in CONTROLLERS.items() if kind.ablation_default),
                                   key=lambda k: not CONTROLLERS[k].scheduled))


@dataclass(frozen=True)
class AblationPlan:
    scenarios: tuple[Path, ...]
    schedulers: tuple[str, ...] = DEFAULT_SCHEDULERS
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    seeds: tuple[int, ...] = (0,)
    overrides: tuple[str, ...] = ()


def suite_files(suite: Path) -> tuple[Path, ...]:
    """The scenario files of a suite folder (sorted) or suite file (in its order)."""
    if suite.is_dir():
        files = sorted(p for p in suite.glob("*.yaml"))
    elif suite.is_file():
        try:
            doc = yaml.safe_load(suite.read_text()) or {}
        except yaml.YAMLError as exc:
            raise CosimError(f"{suite}: malformed YAML: {exc}") from None
        if not isinstance(doc, dict):
            raise CosimError(f"{suite}: expected a suite file (`scenarios: [...]`) or a scenario file")
        if "scenarios" not in doc:  # a scenario file on its own is a suite of one
            return (suite,)
        if not isinstance(doc["scenarios"], list):
            raise CosimError(f"{suite}: `scenarios:` must be a list of scenario files")
        files = [suite.parent / str(p) for p in doc["scenarios"]]
    else:
        raise CosimError(f"{suite}: suite not found (expected a folder of scenarios or a suite YAML file)")
    if not files:
        raise CosimError(f"{suite}: the suite holds no scenario files")
    for f in files:
        if not f.is_file():
            raise CosimError(f"{suite}: scenario file {f} not found")
    return tuple(files)


def plan_cells(plan: AblationPlan) -> list[Cell]:
    if not plan.schedulers or not plan.controllers:
        raise CosimError("--schedulers / --controllers: expected at least one name")
    for s in plan.schedulers:
        if s not in VARIANTS:
            raise CosimError(f"--schedulers: expected names from {sorted(VARIANTS)}, got {s!r}")
    for c in plan.controllers:
        if c not in CONTROLLERS:
            raise CosimError(f"--controllers: expected names from {sorted(CONTROLLERS)}, got {c!r}")
    cells = []
    for path in plan.scenarios:
        for kind in plan.controllers:
            schedulers = plan.schedulers if CONTROLLERS[kind].scheduled else ("-",)
            seeds = plan.seeds if CONTROLLERS[kind].learned else (None,)
            for sched in schedulers:
                for seed in seeds:
                    sets = [*plan.overrides, f"controller.kind={kind}"]
                    if sched != "-":
                        sets.append(f"scheduler.kind={sched}")
                    if seed is not None:
                        sets.append(f"controller.sac.seed={seed}")
                    scenario = load_scenario(path, sets)
                    scenario = scenario.model_copy(
                        update={"outputs": scenario.outputs.model_copy(update={"trace": False, "plot": False})})
                    label = {"scenario": scenario.name, "controller": kind, "scheduler": sched, "sac_seed": seed}
                    cells.append(Cell(label, scenario))
    return cells


def variant_name(label: dict[str, Any]) -> str:
    return label["controller"] if label["scheduler"] == "-" else f"{label['controller']}/{label['scheduler']}"


def summarize(cells: list[Cell], docs: list[dict]) -> list[dict[str, Any]]:
    """One row per (scenario, variant): over all SAC seeds and episodes."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for cell, doc in zip(cells, docs, strict=True):
        groups.setdefault((cell.label["scenario"], variant_name(cell.label)), []).extend(doc["episodes"])
    rows = []
    for (scenario, variant), eps in groups.items():
        ok = [e for e in eps if "rmse_ey" in e and "error" not in e]  # a partial trace is an error, not a run
        conv = [e for e in ok if not e["diverged"]]
        rows.append({
            "scenario": scenario, "variant": variant, "episodes": len(eps),
            "diverged": sum(e["diverged"] for e in ok), "errors": len(eps) - len(ok),
            "rmse_ey_mean": float(np.mean([e["rmse_ey"] for e in conv])) if conv else None,
            "max_abs_ey_mean": float(np.mean([e["max_abs_ey"] for e in conv])) if conv else None,
            "max_abs_ey_worst": float(max(e["max_abs_ey"] for e in ok)) if ok else None,
            "mean_abs_delta_mean": float(np.mean([e["mean_abs_delta"] for e in conv])) if conv else None,
        })
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    out = ["| scenario | variant | diverged | RMSE(e_y) [m] | mean max|e_y| [m] | worst max|e_y| [m] | mean|δ| [rad] |",
           "|---|---|---|---|---|---|---|"]

    def f(v, d=4):
        return "n/a" if v is None else f"{v:.{d}f}"

    for r in rows:
        out.append(f"| {r['scenario']} | {r['variant']} | {r['diverged']}/{r['episodes']} | {f(r['rmse_ey_mean'])} | "
                   f"{f(r['max_abs_ey_mean'])} | {f(r['max_abs_ey_worst'])} | {f(r['mean_abs_delta_mean'], 5)} |")
    return "\n".join(out) + "\n"


def ablate(plan: AblationPlan, out: Path, workers: int = 2, backend: str = "local",
           address: str | None = None) -> list[dict[str, Any]]:
    """The ablation preset of the batch runner; errored episodes are counted in `errors` and reported."""
    from cosim.plots import plot_ablation_chart, plot_ablation_traces
    from cosim.study_run import failure_summary

    cells = plan_cells(plan)
    outcome = run_batch(cells, out / "store", workers=workers, desc="ablate", keep_traces=True, backend=backend,
                        address=address)
    docs = outcome.docs
    if outcome.failed:
        print(failure_summary(outcome), file=sys.stderr)
    rows = summarize(cells, docs)
    results = {"rows": rows, "cells": [{"label": c.label, "hash": d["hash"], "episodes": d["episodes"]}
                                       for c, d in zip(cells, docs, strict=True)]}
    (out / "results.json").write_text(jsonio.dumps(results, indent=2, sort_keys=True) + "\n")
    (out / "results.md").write_text("# Scheduler ablation\n\n" + markdown(rows))
    first_seed = plan.seeds[0]
    for scenario in dict.fromkeys(c.label["scenario"] for c in cells):
        series = [(variant_name(c.label), d["trace"]) for c, d in zip(cells, docs, strict=True)
                  if c.label["scenario"] == scenario and c.label["sac_seed"] in (None, first_seed) and "trace" in d]
        plot_ablation_traces(series, out / f"traces_{scenario}.png", f"{scenario} (SAC seed {first_seed})")
    plot_ablation_chart(rows, out / "chart.png")
    return rows
