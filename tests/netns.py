"""Two hosts on one machine: two network namespaces joined by one veth pair (for the tests across hosts).

Each namespace has its own loopback and one address on the link (10.0.0.2 and 10.0.0.1, the
README's), so the only way from one to the other is that link. Making namespaces needs root
(CAP_NET_ADMIN) and iproute2; without them :func:`two_hosts` skips the test and says why.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

FIRST_IP, SECOND_IP = "10.0.0.2", "10.0.0.1"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def on(ns: str, *cmd: str) -> list[str]:
    """``cmd`` run inside namespace ``ns``."""
    return ["ip", "netns", "exec", ns, *cmd]


def processes_in(ns: str) -> list[int]:
    """Every live process whose network namespace is ``ns`` (from /proc)."""
    try:
        target = os.stat(f"/run/netns/{ns}").st_ino
    except OSError:
        return []
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                live = (p / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie waits for its parent
                if live and os.stat(p / "ns" / "net").st_ino == target:
                    found.append(int(p.name))
            except (OSError, IndexError):
                continue
    return found


def kill_all_in(ns: str, grace_s: float = 1.0) -> None:
    """SIGTERM every process of namespace ``ns``, then SIGKILL what is left after ``grace_s`` (Ray 2.60's daemons
    do not end on SIGTERM; ``ray stop`` would end every Ray process of the machine, not only these)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in processes_in(ns):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + grace_s
        while processes_in(ns) and time.monotonic() < deadline:
            time.sleep(0.1)


@contextlib.contextmanager
def two_hosts(first: str, second: str) -> Iterator[dict[str, str]]:
    """Namespaces named for the roles ``first`` (at 10.0.0.2) and ``second`` (10.0.0.1); yields role -> namespace.

    On the way out every process left in them is ended and the namespaces (and the link) go.
    """
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("two hosts are two network namespaces here: that needs root and iproute2")
    tag = os.getpid()
    ns = {first: f"cosim-{first}-{tag}", second: f"cosim-{second}-{tag}"}
    made: list[str] = []
    try:
        try:
            for name in ns.values():
                _ip("netns", "add", name)
                made.append(name)
            _ip("link", "add", f"c1-{tag}", "type", "veth", "peer", "name", f"c2-{tag}")
            for role, dev, address in ((first, f"c1-{tag}", FIRST_IP), (second, f"c2-{tag}", SECOND_IP)):
                _ip("link", "set", dev, "netns", ns[role])
                _ip("-n", ns[role], "addr", "add", f"{address}/24", "dev", dev)
                _ip("-n", ns[role], "link", "set", dev, "up")
                _ip("-n", ns[role], "link", "set", "lo", "up")
        except subprocess.CalledProcessError as exc:
            pytest.skip(f"cannot make network namespaces here: {exc.stderr.strip()}")
        yield ns
    finally:
        for name in made:  # the veth pair goes with its namespaces
            kill_all_in(name)
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
