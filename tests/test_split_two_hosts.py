"""Split mode across two hosts: the README's three commands, in two network namespaces joined by one veth pair.

The world's host is 10.0.0.2 and the ego's 10.0.0.1, as in the README (`tests/netns.py`). Each host
gets only its own files (the key file, ``ca.pem`` and its role's certificate and key), as the README
says to copy them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.cli import main
from tests.netns import FIRST_IP as WORLD_IP
from tests.netns import on, two_hosts

ROOT = Path(__file__).resolve().parents[1]
WET = str(ROOT / "scenarios/wet_curve.yaml")
PORT = 7447
COSIM = [sys.executable, "-m", "cosim.cli"]


@pytest.fixture
def hosts():
    with two_hosts("world", "ego") as ns:
        yield ns


def host_files(tmp_path: Path, role: str, *host: str) -> Path:
    """`cosim keys ... --tls DIR [--host ...]` once, then a folder per host with only its own files: ``keys.json``
    and ``tls/`` (``ca.pem``, the role's certificate and key). The commands run in it with the README's relative
    paths."""
    made = tmp_path / "made"
    if not made.exists():
        assert main(["keys", WET, str(made / "keys.json"), "--tls", str(made / "tls"), *host]) == 0
    home = tmp_path / role
    (home / "tls").mkdir(parents=True)
    shutil.copy(made / "keys.json", home / "keys.json")
    for name in ("ca.pem", f"{role}.pem", f"{role}.key"):
        shutil.copy(made / "tls" / name, home / "tls" / name)
    return home


def can_connect(ns: str, address: str) -> bool:
    """Whether a TCP connection from namespace ``ns`` to ``address`` (HOST:PORT) is accepted."""
    host, port = address.rsplit(":", 1)
    probe = f"import socket; socket.create_connection(({host!r}, {port}), timeout=1).close()"
    return subprocess.run(on(ns, sys.executable, "-c", probe), capture_output=True).returncode == 0


def start_world(ns: str, home: Path) -> subprocess.Popen:
    """`cosim world` on the world's host, listening on every address; returns once it accepts connections."""
    world = subprocess.Popen(on(ns, *COSIM, "world", WET, "--listen", f"tls/0.0.0.0:{PORT}", "--tls", "tls",
                                "--set", "v2x.keys=keys.json"), cwd=home, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not can_connect(ns, f"127.0.0.1:{PORT}"):
        assert world.poll() is None, world.communicate()[1]
        assert time.monotonic() < deadline, "the world never listened"
        time.sleep(0.2)
    return world


@pytest.mark.slow
@pytest.mark.parametrize("first", ["world", "ego"])
def test_the_readme_commands_run_across_two_hosts_byte_for_byte_as_one(hosts, tmp_path, first):
    """Either side may start first: an ego that finds no world yet waits for it (its certificate check included)."""
    world_home = host_files(tmp_path, "world", "--host", WORLD_IP)
    ego_home = host_files(tmp_path, "ego")
    ego_cmd = on(hosts["ego"], *COSIM, "run", WET, "--connect", f"tls/{WORLD_IP}:{PORT}", "--tls", "tls",
                 "--set", "v2x.keys=keys.json", "--out", str(tmp_path / "split"))
    ego = None
    if first == "ego":  # its start-up and certificate check take ~2 s here: the world comes up after them
        ego = subprocess.Popen(ego_cmd, cwd=ego_home, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(4.0)
        assert ego.poll() is None, ego.communicate()[1]
    world = start_world(hosts["world"], world_home)
    try:
        assert can_connect(hosts["ego"], f"{WORLD_IP}:{PORT}")  # over the link
        assert not can_connect(hosts["ego"], f"127.0.0.1:{PORT}")  # the ego's own loopback has no world
        if ego is None:
            ego = subprocess.Popen(ego_cmd, cwd=ego_home, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, err = ego.communicate(timeout=180)
        assert ego.returncode == 0, err
        said, err = world.communicate(timeout=30)
        assert world.returncode == 0, err
        assert said.splitlines() == [f"cosim world: wet_curve, 1 episode, listening on tls/0.0.0.0:{PORT}; waiting for "
                                     "the ego (`cosim run --connect`) until it comes (Ctrl-C to stop)",
                                     "cosim world: episode 0 served"], said
    finally:
        for proc in (ego, world):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    assert main(["run", WET, "--set", f"v2x.keys={ego_home / 'keys.json'}", "--out", str(tmp_path / "one")]) == 0
    for name in ("trace.csv", "metrics.json"):
        assert (tmp_path / "split" / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


@pytest.mark.slow
def test_a_world_certificate_without_the_hosts_address_is_one_line_at_once(hosts, tmp_path):
    world_home = host_files(tmp_path, "world")  # `cosim keys` without --host 10.0.0.2
    ego_home = host_files(tmp_path, "ego")
    world = start_world(hosts["world"], world_home)
    try:
        t0 = time.monotonic()
        ego = subprocess.run(on(hosts["ego"], *COSIM, "run", WET, "--connect", f"tls/{WORLD_IP}:{PORT}",
                                "--tls", "tls", "--set", "v2x.keys=keys.json", "--out", str(tmp_path / "split")),
                             cwd=ego_home, capture_output=True, text=True, timeout=60)
        took = time.monotonic() - t0
    finally:
        world.kill()
        world.wait()
    lines = ego.stderr.strip().splitlines()
    assert ego.returncode == 2 and len(lines) == 1, ego.stderr
    assert f"does not name {WORLD_IP}" in lines[0] and f"--host {WORLD_IP}" in lines[0], lines[0]
    assert took < 15.0  # the start-up and the check, not Zenoh's 30 s wait for a peer
