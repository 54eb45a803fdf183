"""`cosim batch --backend ray` on a Ray cluster of two hosts, started as the README says: same bytes as one machine.

The head is 10.0.0.2 and the worker node 10.0.0.1, two network namespaces joined by one veth pair
(`tests/netns.py`), one CPU each. The driver runs on the head. Every Ray process gets its node's
own temporary folder and the cluster's token through the environment (``RAY_AUTH_MODE=token``,
``RAY_AUTH_TOKEN``); nothing here reads or writes ``~/.ray``.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from cosim.study import load_study
from cosim.study_run import run_study
from tests.batch_helpers import STUDY, same_results
from tests.netns import FIRST_IP as HEAD_IP
from tests.netns import SECOND_IP as WORKER_IP
from tests.netns import on, processes_in, two_hosts

RAY = str(Path(sys.executable).with_name("ray"))
PORT = 6379


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A head and a worker node of one CPU each; yields (namespaces, the environment that joins the cluster)."""
    pytest.importorskip("ray")
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32),
           "RAY_USAGE_STATS_ENABLED": "0"}
    common = ["--block", "--num-cpus=1", "--object-store-memory=100000000", "--disable-usage-stats"]
    # Ray's sockets live in its temporary folder, and a Unix socket's path has at most 107 bytes: pytest's
    # tmp_path is too deep for that
    temp = Path(tempfile.mkdtemp(prefix="ray2h-", dir="/tmp"))
    logs = tmp_path_factory.mktemp("ray-logs")
    nodes: list[subprocess.Popen] = []
    try:
        with two_hosts("head", "worker") as ns:
            for role, ip, extra in (("head", HEAD_IP, ["--head", f"--port={PORT}", "--include-dashboard=false"]),
                                    ("worker", WORKER_IP, [f"--address={HEAD_IP}:{PORT}"])):
                log_path = logs / f"{role}.log"
                with log_path.open("w") as log:
                    node = subprocess.Popen(on(ns[role], RAY, "start", *extra, *common, f"--node-ip-address={ip}",
                                               f"--temp-dir={temp / role}"), stdout=log, stderr=subprocess.STDOUT,
                                            env=env, start_new_session=True)
                nodes.append(node)
                deadline = time.monotonic() + 90
                while "Ray runtime started" not in log_path.read_text():
                    if node.poll() is not None or time.monotonic() > deadline:
                        pytest.fail(f"the Ray {role} did not start: {log_path.read_text()[-2000:]}")
                    time.sleep(0.2)
            # both nodes' CPUs are the cluster's before the study starts (a task that finds one node only runs there)
            probe = (f"import ray, sys; ray.init(address='{HEAD_IP}:{PORT}', logging_level='ERROR', "
                     "log_to_driver=False); sys.exit(0 if ray.cluster_resources().get('CPU', 0) >= 2 else 1)")
            deadline = time.monotonic() + 60
            while subprocess.run(on(ns["head"], sys.executable, "-c", probe), env=env,
                                 capture_output=True).returncode != 0:
                assert time.monotonic() < deadline, "the worker node never joined the cluster"
                time.sleep(0.5)
            yield ns, env
    finally:
        for node in nodes:  # ended with everything else in its namespace
            node.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_a_study_on_two_hosts_gives_the_bytes_of_one_machine_and_uses_both(cluster, tmp_path):
    ns, env = cluster
    study = tmp_path / "study.yaml"
    study.write_text(STUDY)
    seen = {role: 0 for role in ns}
    done = threading.Event()

    def watch() -> None:  # where the cells run: the namespaces of Ray's task processes
        while not done.is_set():
            for role, name in ns.items():
                seen[role] += sum(1 for pid in processes_in(name) if _cmdline(pid).startswith("ray::_compute"))
            time.sleep(0.2)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        driver = subprocess.run(on(ns["head"], sys.executable, "-m", "cosim.cli", "batch", str(study), "--backend",
                                   "ray", "--address", f"{HEAD_IP}:{PORT}", "--out", str(tmp_path / "cluster")),
                                capture_output=True, text=True, env=env, timeout=600)
    finally:
        done.set()
        watcher.join()
    assert driver.returncode == 0, driver.stderr[-3000:]
    assert seen["head"] > 0 and seen["worker"] > 0, seen  # cells ran on both hosts
    run_study(load_study(study), tmp_path / "one", workers=2)  # one machine, the local pool
    same_results(tmp_path / "one", tmp_path / "cluster")  # every cell, the Parquet file and the reports


@pytest.mark.slow
def test_a_driver_without_the_clusters_token_is_told_how_to_join(cluster, tmp_path):
    ns, env = cluster
    study = tmp_path / "study.yaml"
    study.write_text(STUDY)
    plain = {k: v for k, v in env.items() if not k.startswith("RAY_AUTH")}
    driver = subprocess.run(on(ns["head"], sys.executable, "-m", "cosim.cli", "batch", str(study), "--backend", "ray",
                               "--address", f"{HEAD_IP}:{PORT}", "--out", str(tmp_path / "o")),
                            capture_output=True, text=True, env=plain, timeout=300)
    last = driver.stderr.strip().splitlines()[-1]  # after Ray's own log lines of its retries
    assert driver.returncode == 2, driver.stderr[-2000:]
    assert last.startswith("cosim: error: --address") and "RAY_AUTH_MODE=token" in last, last
    assert not (tmp_path / "o" / "episodes.parquet").exists()


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""
