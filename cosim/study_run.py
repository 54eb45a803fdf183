"""`cosim batch STUDY`: a study through the batch runner, then its Parquet table, report, pictures and gates.

The output folder holds `store/` (the per-cell JSON store that makes the run
resumable), `episodes.parquet`, `report.md`, `report.json`, `chart.png` and, for a
2-D grid or a study's `heatmap.axes`, `heatmap_<scenario>_<metric>.png` (one per `--heatmap`
metric, pooled over the grid keys not drawn; with the study's `heatmap.limit`, the friction
limit drawn on them). Everything is derived from the cells, in
plan order, so the same study gives the same bytes on any backend and worker count.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.batch import BatchOutcome, run_batch
from cosim.results_store import PARQUET, episode_rows, provenance, read_table, write_parquet
from cosim.study import Study
from cosim.study_report import Frame, chart_rows, heatmaps, write_report


@dataclass
class StudyOutcome:
    batch: BatchOutcome
    frame: Frame
    report: dict[str, Any]


def run_study(study: Study, out: Path, workers: int = 2, backend: str = "local", address: str | None = None,
              retry_errors: bool = True, heatmap_metric: str = "failed") -> StudyOutcome:
    from cosim.errors import CosimError
    from cosim.gates import METRICS
    from cosim.plots import plot_ablation_chart
    from cosim.study_report import RATES

    wanted = heatmap_metric.split(",")
    for metric in wanted:
        if metric not in (*RATES, *METRICS):
            raise CosimError(f"--heatmap: expected a rate {list(RATES)} or a metric {list(METRICS)} "
                             f"(or several, comma-separated), got {metric!r}")
    numbers = study.axis_numbers()
    out.mkdir(parents=True, exist_ok=True)
    batch = run_batch(list(study.cells), out / "store", workers=workers, desc=study.spec.name, backend=backend,
                      address=address, retry_errors=retry_errors)
    meta = {"study": study.spec.name, "study_hash": study.study_hash, **provenance(),
            "grid": json.dumps(list(study.spec.grid)), "reference": study.reference,
            "study_file": study.path.read_text()}
    write_parquet(episode_rows(study, batch.docs), out / PARQUET, meta)
    frame = Frame.from_table(read_table(out))
    report = write_report(frame, out, study.spec.name, study.reference,
                          {k: meta[k] for k in ("study_hash", "git_commit", "packages")})
    axes = study.spec.heatmap_axes()
    for metric in wanted if axes else ():
        heatmaps(frame, list(axes), out, metric, study.spec.heatmap.limit, numbers,
                 pooled=tuple(k for k in study.spec.grid if k not in axes))
    plot_ablation_chart(chart_rows(frame), out / "chart.png")
    return StudyOutcome(batch, frame, report)


def failure_summary(batch: BatchOutcome, limit: int = 10) -> str:
    """'N episodes failed in M cells:' and one line per cell with its parameters and first error."""
    lines = [f"{batch.failed_episodes} episode(s) failed in {len(batch.failed)} cell(s):"]
    for f in batch.failed[:limit]:
        params = ", ".join(f"{k}={v}" for k, v in f["label"].items())
        lines.append(f"  cell {f['hash']} ({params}): {f['errors']} errored, first: {f['first']}")
    if len(batch.failed) > limit:
        lines.append(f"  ... and {len(batch.failed) - limit} more cells (see the `error` column of {PARQUET})")
    return "\n".join(lines)
