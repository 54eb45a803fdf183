"""Run folders on disk: resolved scenario, metrics.json, trace.csv, plots.

`runs/<scenario>-<hash>/` where the hash is of the resolved scenario, so the same
scenario always lands in the same folder. Files are written to a temporary name and
renamed, and numbers are printed with repr precision: same scenario, same bytes.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import yaml

from controllers.files import atomic_write
from controllers.kinds import CONTROLLERS
from cosim import jsonio
from cosim.episode import EpisodeResult
from cosim.errors import CosimError
from cosim.scenario import Scenario


def scenario_hash(scenario: Scenario) -> str:
    blob = json.dumps(scenario.model_dump(mode="json"), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:10]


def default_run_dir(scenario: Scenario, root: Path = Path("runs")) -> Path:
    return root / f"{scenario.name}-{scenario_hash(scenario)}"


MANIFEST = ".cosim-files"  # what the last run wrote into its folder, so the next one can clear it


def prepare_run_dir(out: Path) -> None:
    """Make ``out`` ready before any work: a writable folder, the previous run's files gone.

    Raises CosimError naming the folder when it is a file, cannot be made or written, or its name
    is too long; only files a previous run listed in its manifest are removed.
    """
    try:
        if out.exists() and not out.is_dir():
            raise CosimError(f"--out {out}: is a file, expected a folder for the run")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        manifest = out / MANIFEST
        if manifest.is_file():
            for name in manifest.read_text().split():
                if "/" not in name and name not in ("", ".", ".."):
                    (out / name).unlink(missing_ok=True)
            manifest.unlink()
    except OSError as exc:
        raise CosimError(f"--out {out}: cannot write the run there ({exc.strerror or exc})") from None


def record_files(out: Path, names: list[str]) -> None:
    """Add ``names`` to the run folder's manifest (files written by cosim into ``out``)."""
    manifest = out / MANIFEST
    old = manifest.read_text().split() if manifest.is_file() else []
    atomic_write(manifest, "\n".join(dict.fromkeys([*old, *names])) + "\n")


def episode_entry(scenario: Scenario, result: EpisodeResult) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "episode": result.spec.index,
        "controller": scenario.controller.kind,
        "x0": list(result.spec.x0),
        "seed": result.spec.seed,
    }
    kind = CONTROLLERS[scenario.controller.kind]
    if kind.learned:
        entry["sac_seed"] = scenario.controller.sac.seed
    if kind.scheduled:
        entry["scheduler"] = scenario.scheduler.kind
    entry.update(result.metrics)
    if result.counters:
        entry["counters"] = dict(result.counters)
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


def _trace_columns(res: EpisodeResult) -> list[str]:
    """The episode's columns in order of first appearance (a spilled trace's, chunk by chunk)."""
    if res.recorded is None or not res.recorded.chunks:
        return list(res.trace)
    names: list[str] = []
    for path in res.recorded.chunks:
        with np.load(path) as data:
            names += [c for c in data.files if c not in names]
    return names


def write_trace_csv(results: list[EpisodeResult], fh: TextIO) -> None:
    """All episodes in one table with an `episode` column; repr floats, empty for NaN; streamed chunk by chunk."""
    columns: list[str] = []
    for res in results:
        columns += [c for c in _trace_columns(res) if c not in columns]
    fh.write(",".join(["episode", "k", *columns]) + "\n")
    for res in results:
        chunks = res.recorded.iter_chunks() if res.recorded is not None else iter([res.trace])
        k0 = 0
        for chunk in chunks:
            n = len(next(iter(chunk.values())))
            cols = [chunk.get(c) for c in columns]
            for i in range(n):
                cells = [str(res.spec.index), str(k0 + i)]
                for col in cols:
                    v = np.nan if col is None else col[i]
                    cells.append("" if np.isnan(v) else repr(float(v)))
                fh.write(",".join(cells) + "\n")
            k0 += n


def trace_csv(results: list[EpisodeResult]) -> str:
    """`write_trace_csv` into a string (short runs, tests)."""
    buf = io.StringIO()
    write_trace_csv(results, buf)
    return buf.getvalue()


def write_run(scenario: Scenario, results: list[EpisodeResult], out_dir: Path, plots: bool = True) -> dict[str, Any]:
    """Write the run folder; returns the metrics document (every file it wrote is in the folder's manifest)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = ["scenario.yaml", "metrics.json"]
    atomic_write(out_dir / "scenario.yaml", yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False))
    entries = [episode_entry(scenario, r) for r in results]
    doc = {"scenario": scenario.name, "hash": scenario_hash(scenario), "episodes": entries,
           "summary": summarize(entries)}
    atomic_write(out_dir / "metrics.json", jsonio.dumps(doc, indent=2) + "\n")
    if scenario.outputs.trace:
        def stream(tmp: Path) -> None:
            with open(tmp, "w") as fh:
                write_trace_csv(results, fh)

        atomic_write(out_dir / "trace.csv", stream)
        written.append("trace.csv")
    if scenario.outputs.plot and plots:
        from cosim.plots import plot_episodes

        plot_episodes(results, out_dir / "fig1.png", title=f"{scenario.name} ({scenario.controller.kind})")
        written.append("fig1.png")
        first = results[0]
        if first.route_xy is not None and "x" in first.trace:
            from cosim.plots import plot_route_map

            plot_route_map(first, out_dir / "route_map.png", title=f"{scenario.name}: ego path (episode 0)")
            written.append("route_map.png")
        if "mu_est" in first.trace:
            from cosim.plots import plot_v2x_timeline

            plot_v2x_timeline(first, out_dir / "v2x_timeline.png", title=f"{scenario.name}: V2X over the route")
            written.append("v2x_timeline.png")
    record_files(out_dir, written)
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
