"""Run folders on disk: resolved scenario, metrics.json, trace.csv, plots.

`runs/<scenario>-<hash>/` where the hash is of the resolved scenario, so the same
scenario always lands in the same folder. Files are written to a temporary name and
renamed, and numbers are printed with repr precision: same scenario, same bytes.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cosim.episode import EpisodeResult
from cosim.scenario import Scenario


def scenario_hash(scenario: Scenario) -> str:
    blob = json.dumps(scenario.model_dump(mode="json"), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:10]


def default_run_dir(scenario: Scenario, root: Path = Path("runs")) -> Path:
    return root / f"{scenario.name}-{scenario_hash(scenario)}"


def episode_entry(scenario: Scenario, result: EpisodeResult) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "episode": result.spec.index,
        "controller": scenario.controller.kind,
        "x0": list(result.spec.x0),
        "seed": result.spec.seed,
    }
    if scenario.controller.kind in ("sac", "hybrid", "filter"):
        entry["sac_seed"] = scenario.controller.sac.seed
    if scenario.controller.kind in ("hybrid", "filter"):
        entry["scheduler"] = scenario.scheduler.kind
    entry.update(result.metrics)
    if result.summary:
        entry.update(result.summary)
    if result.error:
        entry["error"] = result.error
    return entry


def summarize(entries: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [e for e in entries if "rmse_ey" in e]
    conv = [e for e in ok if not e["diverged"]]
    summary: dict[str, Any] = {"episodes": len(entries), "diverged": sum(e["diverged"] for e in ok)}
    for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta"):
        vals = np.array([e[key] for e in conv])
        if len(vals):
            summary[f"{key}_mean"] = float(vals.mean())
            summary[f"{key}_std"] = float(vals.std())
    return summary


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def trace_csv(results: list[EpisodeResult]) -> str:
    """All episodes in one table with an `episode` column; repr floats, empty for NaN."""
    columns: list[str] = []
    for res in results:
        columns += [c for c in res.trace if c not in columns]
    lines = [",".join(["episode", "k", *columns])]
    for res in results:
        n = len(next(iter(res.trace.values())))
        cols = [res.trace.get(c) for c in columns]
        for k in range(n):
            cells = [str(res.spec.index), str(k)]
            for col in cols:
                v = np.nan if col is None else col[k]
                cells.append("" if np.isnan(v) else repr(float(v)))
            lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_run(scenario: Scenario, results: list[EpisodeResult], out_dir: Path) -> dict[str, Any]:
    """Write the run folder; returns the metrics document."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / "scenario.yaml", yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False))
    entries = [episode_entry(scenario, r) for r in results]
    doc = {"scenario": scenario.name, "hash": scenario_hash(scenario), "episodes": entries,
           "summary": summarize(entries)}
    atomic_write(out_dir / "metrics.json", json.dumps(doc, indent=2) + "\n")
    if scenario.outputs.trace:
        atomic_write(out_dir / "trace.csv", trace_csv(results))
    if scenario.outputs.plot:
        from cosim.plots import plot_episodes

        plot_episodes(results, out_dir / "fig1.png", title=f"{scenario.name} ({scenario.controller.kind})")
        first = results[0]
        if first.route_xy is not None and "x" in first.trace:
            from cosim.plots import plot_route_map

            plot_route_map(first, out_dir / "route_map.png", title=f"{scenario.name}: ego path (episode 0)")
        if "mu_est" in first.trace:
            from cosim.plots import plot_v2x_timeline

            plot_v2x_timeline(first, out_dir / "v2x_timeline.png", title=f"{scenario.name}: V2X over the route")
    return doc


def metrics_table(entries: list[dict[str, Any]], limit: int = 30) -> str:
    """A short fixed-width table of episode metrics for the terminal."""
    head = f"{'ep':>3} {'controller':<10} {'x0 (e_y, e_psi)':<17} {'seed':>4} {'RMSE':>9} {'max|e_y|':>9} " \
           f"{'mean|d|':>9} {'e_y(T)':>10} div"
    rows = [head]
    for e in entries[:limit]:
        if "rmse_ey" not in e:
            rows.append(f"{e['episode']:>3} {e['controller']:<10} error: {e.get('error')}")
            continue
        x0 = f"({e['x0'][0]:+.2f}, {e['x0'][1]:+.2f})"
        rows.append(f"{e['episode']:>3} {e['controller']:<10} {x0:<17} {e['seed']:>4} {e['rmse_ey']:9.5f} "
                    f"{e['max_abs_ey']:9.4f} {e['mean_abs_delta']:9.5f} {e['final_ey']:10.2e} "
                    f"{'yes' if e['diverged'] else 'no'}")
    if len(entries) > limit:
        rows.append(f"... {len(entries) - limit} more episodes in metrics.json")
    return "\n".join(rows)
