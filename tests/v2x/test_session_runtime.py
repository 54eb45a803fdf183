"""Zenoh's runtimes as our sessions start them: one receive worker unless the user set ZENOH_RUNTIME."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import collections, os, time
from v2x.sessions import open_listener, open_session
listener, endpoint = open_listener()
peer = open_session(connect=[endpoint])
time.sleep(0.3)
names = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
print(sum(name.startswith("rx-") for name in names))
peer.close()
listener.close()
"""


@pytest.mark.parametrize(("user", "rx_workers"), [(None, 1), ("(rx: (worker_threads: 2))", 2)])
def test_a_process_first_session_starts_one_receive_worker_unless_the_user_says_otherwise(user, rx_workers):
    env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    if user is not None:
        env["ZENOH_RUNTIME"] = user
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60,
                         check=True)
    assert int(out.stdout.split()[-1]) == rx_workers
