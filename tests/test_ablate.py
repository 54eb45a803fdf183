"""`cosim ablate` smoke run and its resumability after kill -9."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.ablate import AblationPlan, ablate, suite_files
from cosim.cli import main

ROOT = Path(__file__).resolve().parents[1]


def small_suite(tmp_path: Path) -> Path:
    suite = tmp_path / "suite.yaml"
    suite.write_text("scenarios:\n  - " + str(ROOT / "scenarios" / "corner_ics.yaml") + "\n  - "
                     + str(ROOT / "scenarios" / "paper" / "nominal.yaml") + "\n")
    return suite


@pytest.mark.slow
def test_ablation_smoke_writes_tables_and_plots(tmp_path, sac_weights_dir):
    plan = AblationPlan(scenarios=suite_files(small_suite(tmp_path)), schedulers=("fixed", "state", "all"),
                        controllers=("hybrid", "mpc"), seeds=(0,),
                        overrides=(f"controller.sac.weights_dir={sac_weights_dir}", "steps=100"))
    rows = ablate(plan, tmp_path / "out", workers=2)
    variants = {(r["scenario"], r["variant"]) for r in rows}
    assert ("corner_ics", "hybrid/state") in variants and ("nominal", "mpc") in variants
    assert len(rows) == 2 * 4
    mpc = next(r for r in rows if r == {**r, "scenario": "nominal", "variant": "mpc"})
    assert round(mpc["max_abs_ey_worst"], 4) == 0.2375
    for name in ("results.json", "results.md", "chart.png", "traces_corner_ics.png", "traces_nominal.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    assert len(doc["cells"]) == 2 * 4


def test_bad_suite_and_scheduler_names(tmp_path, capsys):
    assert main(["ablate", str(tmp_path / "missing")]) == 2
    assert "suite not found" in capsys.readouterr().err
    assert main(["ablate", str(small_suite(tmp_path)), "--schedulers", "fixed,psychic"]) == 2
    assert "psychic" in capsys.readouterr().err


@pytest.mark.slow
def test_ablation_resumes_after_kill_9_and_writes_nothing_twice(tmp_path, sac_weights_dir):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cosim.cli", "ablate", str(small_suite(tmp_path)), "--out", str(out),
           "--schedulers", "fixed,state,v2x,residual,all,oracle", "--controllers", "hybrid,mpc,pid",
           "--set", f"controller.sac.weights_dir={sac_weights_dir}", "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    cells = out / "store" / "cells"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(cells.glob("*.json"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p: p.stat().st_mtime_ns for p in cells.glob("*.json")}
    assert 3 <= len(before) < 16  # interrupted part-way
    assert not (out / "results.json").exists()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = {p: p.stat().st_mtime_ns for p in cells.glob("*.json")}
    assert len(after) == 2 * (6 + 2)
    assert all(after[p] == t for p, t in before.items())  # finished cells were not recomputed
    assert not list(cells.glob(".*.tmp"))
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert len(rows) == 2 * 8
