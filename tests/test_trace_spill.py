"""A long trace streams to disk in chunks: the same CSV bytes and metrics as in memory, and no chunk left behind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim import trace as trace_mod
from cosim.cli import main
from cosim.episode import run_episode
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios/paper/nominal.yaml"


def test_spilled_and_in_memory_runs_write_the_same_trace_and_metrics(tmp_path, monkeypatch):
    sets = ["--set", "steps=2500", "--set", "controller.kind=hybrid", "--set", "scheduler.kind=all"]
    assert main(["run", str(NOMINAL), "--out", str(tmp_path / "mem"), *sets]) == 0
    monkeypatch.setattr(trace_mod, "MEMORY_ROWS", 1000)
    monkeypatch.setattr(trace_mod, "CHUNK_ROWS", 300)
    monkeypatch.setattr(trace_mod, "PLOT_ROWS", 400)
    assert main(["run", str(NOMINAL), "--out", str(tmp_path / "spill"), *sets]) == 0
    assert (tmp_path / "spill/trace.csv").read_bytes() == (tmp_path / "mem/trace.csv").read_bytes()
    import json

    a = json.loads((tmp_path / "mem/metrics.json").read_text())["episodes"][0]
    b = json.loads((tmp_path / "spill/metrics.json").read_text())["episodes"][0]
    for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey", "diverged"):
        assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-15), key


def test_a_spilled_trace_keeps_every_stride_th_row_in_memory(monkeypatch):
    sc = load_scenario(NOMINAL, ["steps=2500"])
    full = run_episode(sc, sc.episodes()[0]).trace  # in memory: 2501 rows
    monkeypatch.setattr(trace_mod, "MEMORY_ROWS", 1000)
    monkeypatch.setattr(trace_mod, "CHUNK_ROWS", 300)
    monkeypatch.setattr(trace_mod, "PLOT_ROWS", 400)
    res = run_episode(sc, sc.episodes()[0])
    stride = res.recorded.stride
    assert stride == 7 and len(res.recorded.chunks) == 9
    np.testing.assert_array_equal(res.trace["e_y"], full["e_y"][::stride])
    chunks_dir = res.recorded.chunks[0].parent
    res.recorded.discard()
    assert not chunks_dir.exists()
