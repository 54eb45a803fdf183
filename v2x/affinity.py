"""Run a process on one core: for lockstep peers that alternate, one core is the fast place.

In lockstep one side computes while the other waits for it, so the two never need two cores,
and a hand-over between processes on one core is far cheaper than across cores: on the 2-vCPU
machines here a Zenoh round trip took 74 µs (median) on one core against ~500 µs across two
(benchmarks/RESULTS.md).
"""

from __future__ import annotations

import contextlib
import os


def _set_process_affinity(cpus: set[int]) -> None:
    """Every thread of this process (Zenoh's included) on ``cpus``."""
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except (ProcessLookupError, PermissionError):  # a thread that just ended
            pass


@contextlib.contextmanager
def one_core():
    """Run this process on one of its CPUs for the block; yields that CPU (``None`` where unsupported).

    Children started inside the block inherit it; give a process started otherwise the CPU with
    ``os.sched_setaffinity(pid, {cpu})``. The previous affinity is restored afterwards.
    """
    if not (hasattr(os, "sched_getaffinity") and os.path.isdir("/proc/self/task")):
        yield None
        return
    before = os.sched_getaffinity(0)
    cpu = max(before)
    _set_process_affinity({cpu})
    try:
        yield cpu
    finally:
        _set_process_affinity(before)
