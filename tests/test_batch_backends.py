"""The batch runner on both backends: same bytes for any backend and worker count; a dead worker is
retried; a driver killed with kill -9 resumes writing nothing twice; Ctrl-C; the store lock; errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim.ablate import summarize
from cosim.batch import Cell, store_lock
from cosim.cli import main
from cosim.scenario import load_scenario
from cosim.study import load_study
from cosim.study_run import run_study
from tests.batch_helpers import N_CELLS, STUDY, same_results

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study_path(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("study") / "study.yaml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def reference(study_path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "out"
    run_study(load_study(study_path), out, workers=1)
    return out


@pytest.fixture
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, object_store_memory=200 * 2**20)
    yield ray
    ray.shutdown()


def descendants(pid: int) -> list[int]:
    """Every live process below `pid` (from /proc), children first."""
    parent = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                parent[int(p.name)] = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, frontier = [], [pid]
    while frontier:
        kids = [c for c, pp in parent.items() if pp in frontier]
        out += kids
        frontier = kids
    return out


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def start(study: Path, out: Path, backend: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "cosim.cli", "batch", str(study), "--out", str(out), "--workers", "2",
           "--backend", backend]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for_cells(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 240) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline and len(list((out / "store" / "cells").glob("*.json"))) < n:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)


def kill_tree(proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    """kill -9 the driver and every process it started (Ray's own daemons included), by pid."""
    tree = descendants(proc.pid)
    os.killpg(proc.pid, sig)
    for pid in tree:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass
    proc.wait()


@pytest.mark.slow
def test_same_bytes_on_any_backend_and_worker_count(study_path, reference, tmp_path, local_ray):
    run_study(load_study(study_path), tmp_path / "local2", workers=2)
    same_results(reference, tmp_path / "local2")
    run_study(load_study(study_path), tmp_path / "ray", workers=2, backend="ray")
    same_results(reference, tmp_path / "ray")
    rows = pq.read_table(reference / "episodes.parquet").to_pylist()
    assert len(rows) == N_CELLS * 4 and all(r["ok"] for r in rows)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", "ray"])
def test_driver_killed_with_kill_9_resumes_and_writes_nothing_twice(study_path, reference, tmp_path, backend):
    out = tmp_path / "out"
    proc = start(study_path, out, backend)
    wait_for_cells(out, 2, proc)
    kill_tree(proc)
    before = {p: p.stat().st_mtime_ns for p in (out / "store" / "cells").glob("*.json")}
    assert 2 <= len(before) < N_CELLS and not (out / "episodes.parquet").exists()
    proc = start(study_path, out, backend)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert f"{N_CELLS} cells ({N_CELLS - len(before)} computed now)" in stdout
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())  # finished cells were not rewritten
    assert not list((out / "store" / "cells").glob(".*.tmp"))
    same_results(reference, out)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_worker_killed_mid_cell_is_retried(study_path, reference, tmp_path, backend):
    out = tmp_path / "out"
    proc = start(study_path, out, backend)
    wait_for_cells(out, 1, proc)
    if backend == "local":  # the pool's workers are the forkserver's children
        server = next(p for p in descendants(proc.pid) if "forkserver" in cmdline(p))
        victims = descendants(server)
    else:  # Ray names a worker process after the task it runs
        victims = [p for p in descendants(proc.pid) if cmdline(p).startswith("ray::_compute")]
    assert victims
    os.kill(victims[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert f"{N_CELLS} cells ({N_CELLS} computed now)" in stdout
    same_results(reference, out)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", "ray"])
def test_ctrl_c_stops_and_leaves_a_resumable_store(study_path, reference, tmp_path, backend):
    out = tmp_path / "out"
    proc = start(study_path, out, backend)
    wait_for_cells(out, 1, proc)
    tree = descendants(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "rerun the same command to resume" in stderr
    deadline = time.time() + 15  # workers (and Ray) stop too; exited ones may stay zombies until reaped
    while time.time() < deadline and [p for p in tree if running(p)]:
        time.sleep(0.2)
    assert not [p for p in tree if running(p)]
    before = {p: p.stat().st_mtime_ns for p in (out / "store" / "cells").glob("*.json")}
    assert 1 <= len(before) < N_CELLS and not list((out / "store" / "cells").glob(".*.tmp"))
    assert main(["batch", str(study_path), "--out", str(out), "--backend", backend]) == 0
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())
    same_results(reference, out)


def test_a_second_driver_on_the_same_store_is_refused(study_path, tmp_path, capsys):
    out = tmp_path / "out"
    with store_lock(out / "store"):
        assert main(["batch", str(study_path), "--out", str(out)]) == 2
    assert f"in use by another batch driver (pid {os.getpid()})" in capsys.readouterr().err


@pytest.mark.slow
def test_errored_episodes_are_errors_reported_and_retried(tmp_path, capsys):
    study = tmp_path / "s.yaml"  # 110 s at 15 m/s drives the ego off the end of the 1734 m route
    study.write_text(f"name: errs\nscenarios: [{ROOT / 'scenarios' / 'wet_curve.yaml'}]\n"
                     "set: {v2x.enabled: false, controller.mpc.v2x_adapted: false}\n"
                     "variants: {mpc: {controller.kind: mpc}}\ngrid: {duration_s: [20.0, 110.0]}\n")
    out = tmp_path / "out"
    assert main(["batch", str(study), "--out", str(out), "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "1 episode(s) failed in 1 cell(s):" in err and "duration_s=110.0" in err and "left the network" in err
    rows = {r["duration_s"]: r for r in pq.read_table(out / "episodes.parquet").to_pylist()}
    bad, good = rows[110.0], rows[20.0]
    assert not bad["ok"] and "left the network" in bad["error"] and bad["rmse_ey"] is None
    assert good["ok"] and good["error"] is None and good["rmse_ey"] > 0
    groups = json.loads((out / "report.json").read_text())["groups"]
    assert groups[0]["errors"] == 1 and groups[0]["rates"]["error"]["value"] == 0.5
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "store" / "cells").glob("*.json")}
    assert main(["batch", str(study), "--out", str(out), "--workers", "1", "--no-retry-errors"]) == 1
    assert {p.name: p.stat().st_mtime_ns for p in (out / "store" / "cells").glob("*.json")} == stamps
    assert main(["batch", str(study), "--out", str(out), "--workers", "1"]) == 1  # the errored cell again
    after = {p.name: p.stat().st_mtime_ns for p in (out / "store" / "cells").glob("*.json")}
    assert sum(after[k] != stamps[k] for k in stamps) == 1


def test_ablation_counts_a_partial_trace_as_an_error_not_a_run():
    scenario = load_scenario(ROOT / "scenarios" / "paper" / "nominal.yaml")
    cell = Cell({"scenario": "nominal", "controller": "mpc", "scheduler": "-", "sac_seed": None}, scenario)
    ok = {"episode": 0, "rmse_ey": 0.03, "max_abs_ey": 0.2, "mean_abs_delta": 0.001, "diverged": False}
    partial = {**ok, "episode": 1, "rmse_ey": 0.001, "error": "ego left the network"}
    (row,) = summarize([cell], [{"episodes": [ok, partial]}])
    assert (row["episodes"], row["errors"], row["diverged"], row["rmse_ey_mean"]) == (2, 1, 0, 0.03)


def test_a_ray_address_nobody_answers_on_is_one_line_and_exit_2(study_path, tmp_path, capsys):
    assert main(["batch", str(study_path), "--out", str(tmp_path / "o"), "--backend", "ray",
                 "--address", "127.0.0.1:1"]) == 2
    assert "--address 127.0.0.1:1: no Ray head node answers there" in capsys.readouterr().err
    assert main(["batch", str(study_path), "--out", str(tmp_path / "o"), "--address", "auto"]) == 2
    assert "only the ray backend joins a cluster" in capsys.readouterr().err


def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = list(Path(f"/proc/{p}/task").iterdir())
        except FileNotFoundError:
            continue
        for task in tasks:
            try:
                kids = [int(c) for c in (task / "children").read_text().split()]
            except FileNotFoundError:
                continue
            out.update(kids)
            todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False


@pytest.mark.slow
def test_workers_end_when_the_driver_is_killed(tmp_path):
    """kill -9 of `cosim ablate` (the local pool): its workers and forkserver do not outlive it."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "cosim.cli", "ablate", str(ROOT / "scenarios/corner_ics.yaml"), "--workers", "2",
           "--controllers", "hybrid", "--out", str(tmp_path / "abl")]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(_descendants(driver.pid)) < 3 and time.monotonic() < deadline:  # forkserver + 2 workers
        time.sleep(0.1)
    family = _descendants(driver.pid)
    assert len(family) >= 3, "the pool did not start"
    os.kill(driver.pid, signal.SIGKILL)
    killed = time.monotonic()
    driver.wait()
    while any(_alive(p) for p in family) and time.monotonic() - killed < 30:
        time.sleep(0.05)
    survivors = [p for p in family if _alive(p)]
    assert not survivors, f"processes that outlived their driver: {survivors}"
    assert time.monotonic() - killed < 10.0, f"the pool took {time.monotonic() - killed:.1f} s to end"
