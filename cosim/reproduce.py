"""`cosim reproduce`: every evaluation of the paper as degenerate scenarios, beside the paper's numbers.

Tables 2 (nominal), 3 (lambda sweep with the score J of Eq. lamscore), 4 (Cases A-D)
and 5 (the 5 x 5 IC grid x SAC seeds), and Fig. 1. All cells go through the shared
batch runner (parallel, resumable); the report puts our value beside the paper's in
every cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.kinds import CONTROLLERS as KINDS
from cosim import jsonio
from cosim import paper_values as paper
from cosim.batch import Cell, run_cells
from cosim.metrics import lam_score
from cosim.scenario import Scenario, load_scenario

PAPER_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
CONTROLLERS = ("pid", "mpc", "sac", "hybrid")
CASES = ("case_a", "case_b", "case_c", "case_d")


@dataclass(frozen=True)
class ReproduceOptions:
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    lams: tuple[float, ...] = paper.LAMS
    case_c_repeats: int | None = None  # None: the scenario file's (20 noise seeds)
    workers: int = 2
    paper_dir: Path = PAPER_DIR
    weights_dir: Path | None = None  # None: the committed actors
    backend: str = "local"  # the batch runner's backend (`cosim.backends`)
    address: str | None = None  # ray: a cluster to join


def _scenario(opts: ReproduceOptions, task: str, kind: str, sac_seed: int | None, lam: float | None) -> Scenario:
    sets = [f"controller.kind={kind}"]
    if sac_seed is not None:
        sets.append(f"controller.sac.seed={sac_seed}")
    if opts.weights_dir is not None:
        sets.append(f"controller.sac.weights_dir={opts.weights_dir}")
    if lam is not None:
        sets.append(f"scheduler.lam_nom={lam}")
    if task == "case_c" and opts.case_c_repeats is not None:
        sets.append(f"repeats={opts.case_c_repeats}")
    scenario = load_scenario(opts.paper_dir / f"{task}.yaml", sets)
    return scenario.model_copy(update={"outputs": scenario.outputs.model_copy(update={"trace": False,
                                                                                      "plot": False})})


def plan(opts: ReproduceOptions) -> list[Cell]:
    """Every (task, controller, SAC seed, lambda) cell of Tables 2-5."""
    cells = []
    for task in ("nominal", *CASES, "multi_ic"):
        for kind in CONTROLLERS:
            lams = opts.lams if (kind == "hybrid" and task == "nominal") else (paper.HYBRID_LAM,)
            seeds = opts.seeds if KINDS[kind].learned else (None,)
            for lam in lams if kind == "hybrid" else (None,):
                for seed in seeds:
                    label = {"task": task, "controller": kind, "sac_seed": seed, "lambda": lam}
                    cells.append(Cell(label, _scenario(opts, task, kind, seed, lam)))
    return cells


def _select(rows: list[tuple[dict, dict]], **match: Any) -> list[tuple[dict, dict]]:
    return [(lab, doc) for lab, doc in rows if all(lab.get(k) == v for k, v in match.items())]


def _per_seed(rows, metric: str, **match) -> np.ndarray:
    """One value per cell (per SAC seed): the metric averaged over the cell's episodes."""
    return np.array([np.mean([e[metric] for e in doc["episodes"]]) for _, doc in _select(rows, **match)])


def aggregate(cells: list[Cell], docs: list[dict]) -> dict[str, Any]:
    rows = list(zip([c.label for c in cells], docs, strict=True))
    lam12 = paper.HYBRID_LAM
    out: dict[str, Any] = {"table2": {}, "table3": {}, "table4": {}, "table5": {}}
    for kind in CONTROLLERS:
        m = {"lambda": lam12} if kind == "hybrid" else {}
        out["table2"][kind] = {
            key: _stats(_per_seed(rows, key, task="nominal", controller=kind, **m))
            for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey")
        }
        out["table4"][kind] = {case: _stats(_per_seed(rows, "rmse_ey", task=case, controller=kind, **m))
                               for case in CASES}
        eps = [(lab["sac_seed"], e) for lab, doc in _select(rows, task="multi_ic", controller=kind, **m)
               for e in doc["episodes"]]
        replicas = 1 if KINDS[kind].learned else len({lab["sac_seed"] for lab, _ in rows} - {None}) or 1
        conv = [e for _, e in eps if not e["diverged"]]
        out["table5"][kind] = {
            "pairs": len(eps) * replicas,
            "divergent": sum(e["diverged"] for _, e in eps) * replicas,
            "divergent_pairs": [[s, e["x0"][:2]] for s, e in eps if e["diverged"]],
            "rmse_ey": _stats(np.array([e["rmse_ey"] for e in conv])),
            "max_abs_ey": _stats(np.array([e["max_abs_ey"] for e in conv])),
            "note": "" if replicas == 1 else f"deterministic: {len(eps)} ICs counted once per SAC seed (x{replicas})",
        }
    for lam in sorted({lab["lambda"] for lab, _ in rows if lab["controller"] == "hybrid" and lab["task"] == "nominal"}):
        stats = {key: _stats(_per_seed(rows, key, task="nominal", controller="hybrid", **{"lambda": lam}))
                 for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta")}
        stats["J"] = lam_score(stats["rmse_ey"][0], stats["max_abs_ey"][0], stats["mean_abs_delta"][0])
        out["table3"][lam] = stats
    return out


def _stats(vals: np.ndarray) -> tuple[float, float]:
    return (float(np.mean(vals)), float(np.std(vals))) if len(vals) else (float("nan"), float("nan"))


def _fmt(stat, digits: int = 4, spread: bool = True) -> str:
    mean, std = stat
    if not np.isfinite(mean):
        return "n/a"
    if abs(mean) < 10 ** -digits and mean != 0:
        return f"{mean:.1e}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}" if spread and std else f"{mean:.{digits}f}"


def _ref(value, digits: int = 4) -> str:
    mean, std = value
    return f"{mean:.{digits}f} ± {std:.{digits}f}" if std else f"{mean:.{digits}f}"


def report_markdown(res: dict[str, Any], opts: ReproduceOptions) -> str:
    lines = ["# The paper's tables reproduced by `cosim reproduce`", "",
             f"SAC seeds {list(opts.seeds)}; each cell: ours (paper). SAC/Hybrid: mean ± std over seeds.", ""]
    lines += ["## Table 2 — nominal task", "",
              "| controller | RMSE(e_y) [m] | max|e_y| [m] | mean|δ| [rad] | e_y(T) [m] |", "|---|---|---|---|---|"]
    for kind in CONTROLLERS:
        ours, ref = res["table2"][kind], paper.TABLE2[kind]
        lines.append(
            f"| {kind} | {_fmt(ours['rmse_ey'])} ({_ref(ref['rmse_ey'])}) | {_fmt(ours['max_abs_ey'])} "
            f"({_ref(ref['max_abs_ey'])}) | {_fmt(ours['mean_abs_delta'], 5)} ({_ref(ref['mean_abs_delta'], 5)}) | "
            f"{ours['final_ey'][0]:.1e} (~{ref['final_ey']:.0e}) |")
    lines += ["", "## Table 3 — hybrid λ sweep on the nominal task", "",
              "| λ | RMSE(e_y) [m] | max|e_y| [m] | mean|δ| [rad] | J |", "|---|---|---|---|---|"]
    for lam, st in res["table3"].items():
        ref = paper.TABLE3.get(int(lam)) if float(lam).is_integer() else None
        r = (f" ({_ref(ref[0], 5)})", f" ({ref[1]:.4f})", f" ({ref[2]:.5f})", f" ({ref[3]:.5f})") if ref else ("",) * 4
        lines.append(f"| {lam:g} | {_fmt(st['rmse_ey'], 5)}{r[0]} | {_fmt(st['max_abs_ey'], 4, False)}{r[1]} | "
                     f"{_fmt(st['mean_abs_delta'], 5, False)}{r[2]} | {st['J']:.5f}{r[3]} |")
    lines += ["", "## Table 4 — robustness, RMSE(e_y) [m]", "", "| case | " + " | ".join(CONTROLLERS) + " |",
              "|---" * (len(CONTROLLERS) + 1) + "|"]
    for case in CASES:
        cells = [f"{_fmt(res['table4'][k][case])} ({_ref(paper.TABLE4[case][k])})" for k in CONTROLLERS]
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    lines += ["", "## Table 5 — multi-IC ensemble (5 × 5 grid × SAC seeds)", "",
              "| controller | divergent | RMSE(e_y) [m] (convergent) | mean max|e_y| [m] |", "|---|---|---|---|"]
    for kind in CONTROLLERS:
        t, ref = res["table5"][kind], paper.TABLE5[kind]
        lines.append(f"| {kind} | {t['divergent']}/{t['pairs']} ({ref[0]}/125) | {_fmt(t['rmse_ey'])} ({_ref(ref[1])}) "
                     f"| {_fmt(t['max_abs_ey'], 3)} ({_ref(ref[2], 3)}) |")
    lines += ["", "Divergent (SAC seed, (e_y0, e_psi0)) pairs:", ""]
    for kind in ("sac", "hybrid"):  # the paper's learned rows
        pairs = ", ".join(f"seed {s} ({x[0]:+.1f}, {x[1]:+.2f})" for s, x in res["table5"][kind]["divergent_pairs"])
        lines.append(f"- {kind}: {pairs or 'none'}")
    lines.append("- paper (both): " + ", ".join(f"seed {s} ({x[0]:+.1f}, {x[1]:+.2f})" for s, x in
                                                paper.TABLE5_DIVERGENT))
    lines += ["", "![Fig. 1](fig1.png)", ""]
    return "\n".join(lines)


def figure1(opts: ReproduceOptions, out: Path) -> None:
    """Fig. 1: e_y, e_psi, delta of the four controllers on the nominal task (SAC seed = first seed)."""
    from cosim.episode import run_episode
    from cosim.plots import plot_episodes

    seed = opts.seeds[0]
    results = []
    for kind in CONTROLLERS:
        sc = _scenario(opts, "nominal", kind, seed if KINDS[kind].learned else None,
                       paper.HYBRID_LAM if kind == "hybrid" else None)
        results.append(run_episode(sc, sc.episodes()[0]))
    labels = [k if k in ("pid", "mpc") else f"{k} (seed {seed})" for k in CONTROLLERS]
    plot_episodes(results, out / "fig1.png", title="nominal task, x0 = (0.2, 0.05, 0, 0)", labels=labels)


def reproduce(out: Path, opts: ReproduceOptions = ReproduceOptions()) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    cells = plan(opts)
    docs = run_cells(cells, out / "store", workers=opts.workers, desc="reproduce", backend=opts.backend,
                     address=opts.address)
    res = aggregate(cells, docs)
    (out / "results.json").write_text(jsonio.dumps(res, indent=2, sort_keys=True, default=str) + "\n")
    figure1(opts, out)
    (out / "report.md").write_text(report_markdown(res, opts))
    return res
