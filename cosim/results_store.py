"""A study's results as one Parquet row per episode, and `cosim results` (DuckDB) over that file.

Columns: the study and its hash, `scenario`, `variant`, `point` (the draw index, the
same for every variant), every varied parameter under its dotted name, `cell_hash`,
`episode`, the initial state and noise seed, every metric (`rmse_ey`, `max_abs_ey`,
`mean_abs_delta`, `final_ey`, `diverged`), `solver_fallbacks`, the V2X counts
(`v2x_accepted`, `v2x_rejected`, `v2x_rejected_<reason>`, `v2x_sent`, `v2x_lost`,
`v2x_dropped`; null without V2X), for the safety filter its counts `filter_<count>` and
`filter_intervention_mean_abs` / `_max_abs` (|δ − δ_SAC|, rad; absent without a filter),
`error` (null when the episode ran to the end),
`ok`, and provenance (`git_commit`, `packages`). The per-cell JSON store beside it
stays what makes a run resumable; this file is rebuilt from it at the end of a run.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from controllers.files import atomic_write
from cosim.errors import CosimError

PARQUET = "episodes.parquet"
METRICS = ("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey", "diverged")
PACKAGES = ("cosim", "numpy", "scipy", "osqp", "pydantic", "eclipse-sumo", "libsumo", "eclipse-zenoh", "pynacl",
            "msgspec", "torch", "stable-baselines3", "pyarrow", "duckdb", "ray")
REPO = Path(__file__).resolve().parents[1]


@functools.cache
def provenance() -> dict[str, str]:
    """The git commit of the code (with `+dirty` for uncommitted changes) and the package versions."""
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True,
                                check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = "unknown (not a git checkout)"
    versions = {"python": sys.version.split()[0]}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return {"git_commit": commit, "packages": json.dumps(versions, sort_keys=True)}


def episode_rows(study, docs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per episode of every cell, in plan order."""
    prov = provenance()
    rows = []
    for cell, doc in zip(study.cells, docs, strict=True):
        for e in doc["episodes"]:
            row: dict[str, Any] = {"study": study.spec.name, "study_hash": study.study_hash}
            row.update({k: cell.label[k] for k in ("scenario", "variant", "point")})
            row.update({k: cell.label[k] for k in study.varied})
            row.update({"cell_hash": doc["hash"], "episode": e["episode"], "controller": e["controller"],
                        "scheduler": e.get("scheduler"), "sac_seed": e.get("sac_seed"), "seed": e["seed"]})
            row.update(dict(zip(("e_y0", "e_psi0", "v_y0", "r0"), e["x0"], strict=True)))
            failed = "error" in e
            row.update({k: (None if failed else e.get(k)) for k in METRICS})
            row["solver_fallbacks"] = None if failed else e.get("solver_fallbacks", 0)
            row.update(_filter_columns(e, failed))
            row.update(_v2x_columns(e.get("v2x")))
            row.update({"error": e.get("error"), "ok": not failed, **prov})
            rows.append(row)
    return rows


def _filter_columns(e: dict[str, Any], failed: bool) -> dict[str, Any]:
    """The safety filter's per-episode counts (`filter_<count>`) and intervention sizes; none for other kinds."""
    counts = {k: int(v) for k, v in sorted(e.get("counters", {}).items()) if k.startswith("filter_")}
    if not counts:
        return {}
    sizes = {k: (None if failed else e.get(k)) for k in ("filter_intervention_mean_abs", "filter_intervention_max_abs")}
    return {**counts, **sizes}


def _v2x_columns(v2x: dict[str, Any] | None) -> dict[str, Any]:
    if not v2x:
        return {"v2x_accepted": None, "v2x_rejected": None}
    receiver = v2x.get("receiver", {})
    rejected = {f"v2x_rejected_{k}": int(v) for k, v in sorted(receiver.items()) if k != "accepted"}
    out = {"v2x_accepted": int(receiver.get("accepted", 0)), "v2x_rejected": sum(rejected.values()), **rejected}
    out.update({k: int(v) for k, v in sorted(v2x.get("sent", {}).items())})
    return out


def _types() -> dict[str, Any]:
    """Fixed types for the columns that may be all null in one study (no V2X, no error, no SAC)."""
    import pyarrow as pa

    floats = dict.fromkeys(("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey"), pa.float64())
    ints = dict.fromkeys(("solver_fallbacks", "sac_seed", "v2x_accepted", "v2x_rejected"), pa.int64())
    return {**floats, **ints, "diverged": pa.bool_(), "error": pa.string(), "scheduler": pa.string()}


def _column(values: list[Any], type_=None):
    import pyarrow as pa

    try:
        return pa.array(values, type=type_)
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types (e.g. a choice of lists): JSON text
        return pa.array([None if v is None else json.dumps(v, sort_keys=True) for v in values])


def write_parquet(rows: list[dict[str, Any]], path: Path, meta: dict[str, str]) -> None:
    """Write the rows as one Parquet file (write-then-rename; same rows, same bytes)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names: list[str] = []
    for row in rows:
        names += [k for k in row if k not in names]
    types = _types()
    table = pa.table({n: _column([r.get(n) for r in rows], types.get(n)) for n in names})
    table = table.replace_schema_metadata({f"cosim.{k}": v for k, v in meta.items()})
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def read_table(out: Path):
    """The episode table of a study folder (or a Parquet file) as a pyarrow Table."""
    import pyarrow.parquet as pq

    path = out / PARQUET if out.is_dir() else out
    if not path.is_file():
        raise CosimError(f"{out}: no {PARQUET} here (run `cosim batch STUDY --out {out}` first)")
    try:
        return pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the user's input
        raise CosimError(f"{path}: not a readable Parquet file: {exc}".splitlines()[0]) from None


def _quote(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def query(out: Path, sql: str | None = None, group_by: list[str] | None = None) -> tuple[list[str], list[tuple]]:
    """Run `sql` (the table is `episodes`) or a per-group summary with DuckDB; (column names, rows)."""
    import duckdb

    table = read_table(out)
    for col in group_by or ():
        if col not in table.column_names:
            raise CosimError(f"--group-by: no column {col!r} (columns: {', '.join(table.column_names)})")
    con = duckdb.connect()
    con.register("episodes", table)
    if sql is None:
        keys = ", ".join(_quote(c) for c in (group_by or ["scenario", "variant"]))
        sql = (f"SELECT {keys}, count(*) AS episodes, count(*) FILTER (WHERE NOT ok) AS errors, "
               "avg(CAST(diverged AS DOUBLE)) AS diverged_rate, "
               "avg(rmse_ey) FILTER (WHERE ok AND NOT diverged) AS rmse_ey_mean, "
               "max(max_abs_ey) AS max_abs_ey_worst, avg(mean_abs_delta) AS mean_abs_delta_mean "
               f"FROM episodes GROUP BY {keys} ORDER BY {keys}")
    try:
        res = con.execute(sql)
    except duckdb.Error as exc:
        raise CosimError(f"--sql: {exc}".splitlines()[0]) from None
    return [d[0] for d in res.description], res.fetchall()


def markdown_table(names: list[str], rows: list[tuple]) -> str:
    def cell(v: Any) -> str:
        return "" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(names) + " |", "|" + "---|" * len(names)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
