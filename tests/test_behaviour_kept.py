"""Behaviour is kept: the main job's trace, column by column, as the reference commit wrote it.

The references hold a SHA-256 per trace column of `cosim run` on wet_curve and spoofed. They were
first made at d3c9721, before the architecture change (issue 10), which passed against them
unchanged (at 692c7ff). Surface reports that outlive a blackout (issue 13) changed what the ego
knows, so they were made again after that merge; "source" in each file says when. A column added
later (a new flag) is not in a reference; every column that is must stay byte-identical.
"""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import pytest

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wet_curve", "spoofed"])
def test_trace_columns_are_byte_identical_to_the_reference(name, tmp_path):
    ref = json.loads((ROOT / f"tests/reference/{name}_trace.json").read_text())
    assert main(["run", str(ROOT / f"scenarios/{name}.yaml"), "--out", str(tmp_path)]) == 0
    with open(tmp_path / "trace.csv") as f:
        rows = list(csv.reader(f))
    assert len(rows) - 1 == ref["rows"]
    head = rows[0]
    got = {h: hashlib.sha256("\n".join(r[i] for r in rows[1:]).encode()).hexdigest() for i, h in enumerate(head)}
    assert [h for h in head if h in ref["columns"]] == list(ref["columns"])  # same columns, same order
    changed = [c for c, digest in ref["columns"].items() if got[c] != digest]
    assert not changed, f"trace columns that changed: {changed}"
