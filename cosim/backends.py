"""Where the batch runner's cells are computed: a local process pool or Ray tasks.

Both take the cells still to do and a callback the driver uses to store each
finished document; neither writes anything itself. Results do not depend on the
backend or the worker count: a cell is computed from its resolved scenario alone, in
a fresh process of its own kind, and the driver writes it under its hash.

- `local` (default): a forkserver process pool of `workers` processes (in the driver
  for one worker). A worker that dies (segfault, OOM kill, kill -9) breaks the pool:
  the pool is rebuilt and the cells not yet finished are submitted again, up to
  `MAX_ATTEMPTS` times; a cell still unfinished then is stored as errored.
- `ray`: one Ray task per cell (`num_cpus=1`), retried by Ray itself when its worker
  dies (`max_retries`). `address=None` starts a private local Ray instance of
  `workers` CPUs (or uses the one this process already joined); `auto` or
  `HOST:PORT` joins a running cluster.

At most `IN_FLIGHT_PER_WORKER` cells per worker are submitted at a time, so a study
of a million cells does not put a million futures in the driver's memory.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from cosim.cells import Cell, errored_doc, run_cell
from cosim.errors import CosimError

MAX_ATTEMPTS = 3
IN_FLIGHT_PER_WORKER = 4
OnDone = Callable[[str, dict[str, Any]], None]


def _compute(cell: Cell, keep_traces: bool) -> dict[str, Any]:
    return run_cell(cell, keep_traces)


def _die_with_driver(driver_pid: int, poll_s: float = 0.5) -> None:
    """Worker initializer: end this worker once the driver is gone (even by kill -9), within ``poll_s``.

    The pool's workers are children of the forkserver, not of the driver, so a parent-death signal
    would not see the driver die: a daemon thread looks for the driver's process instead.
    """
    import os
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            try:
                os.kill(driver_pid, 0)
            except ProcessLookupError:
                os._exit(3)  # nothing of this worker's is worth keeping: the driver stores the cells
            except PermissionError:  # the pid exists (another user's now): keep watching
                pass

    threading.Thread(target=watch, name="cosim-driver-watch", daemon=True).start()


def run_local(todo: dict[str, Cell], on_done: OnDone, workers: int, keep_traces: bool = False,
              address: str | None = None) -> None:
    """Compute `todo` in a process pool (in this process for one worker); `on_done(hash, doc)` per cell."""
    if address is not None:
        raise CosimError("--address: only the ray backend joins a cluster (use --backend ray)")
    if workers <= 1:
        for key, cell in todo.items():
            on_done(key, _compute(cell, keep_traces))
        return
    pending = dict(todo)
    attempts = dict.fromkeys(todo, 0)
    ctx = mp.get_context("forkserver")
    while pending:
        queue = list(pending)
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_die_with_driver,
                                   initargs=(os.getpid(),))
        running: dict[Any, str] = {}
        try:
            while queue or running:
                while queue and len(running) < workers * IN_FLIGHT_PER_WORKER:
                    key = queue.pop(0)
                    attempts[key] += 1
                    running[pool.submit(_compute, pending[key], keep_traces)] = key
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    key = running.pop(fut)
                    doc = fut.result()  # BrokenProcessPool when a worker died
                    on_done(key, doc)
                    del pending[key]
        except BrokenProcessPool:
            for key in [k for k in pending if attempts[k] >= MAX_ATTEMPTS]:
                on_done(key, errored_doc(pending.pop(key), f"worker process died {MAX_ATTEMPTS} times"))
        except KeyboardInterrupt:  # stop now: the workers' unfinished cells are simply not stored
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True, cancel_futures=True)


_TOKEN_HINT = ("; if the head uses token authentication (a `ray start --head` of Ray 2.59 or later does), set "
               "RAY_AUTH_MODE=token here and give this machine the head's token (`ray get-auth-token` there) as "
               "RAY_AUTH_TOKEN or in ~/.ray/auth_token")


def _reachable(address: str) -> None:
    """Fail at once on a HOST:PORT nothing listens on (Ray itself retries for minutes)."""
    import socket

    host, sep, port = address.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=5).close()
    except OSError as exc:
        raise CosimError(f"--address {address}: no Ray head node answers there ({exc})") from None


def _init_private_ray(ray: Any, workers: int) -> None:
    """Start a private local Ray instance whose daemons and workers ignore SIGINT.

    A terminal's Ctrl-C reaches the whole foreground process group. Ray's GCS and raylet
    would die of it while the driver still talks to them, and the driver's core worker
    then aborts the process (exit 1, a C++ stack trace) instead of the clean exit 130.
    The children inherit SIG_IGN from the driver across exec. The driver alone takes the
    interrupt, cancels its tasks and shuts Ray down in order.
    """
    import signal

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level="ERROR",
                 object_store_memory=200 * 2**20)
    finally:
        signal.signal(signal.SIGINT, previous)


def run_ray(todo: dict[str, Cell], on_done: OnDone, workers: int, keep_traces: bool = False,
            address: str | None = None) -> None:
    """Compute `todo` as Ray tasks; `on_done(hash, doc)` per cell, in the driver."""
    import ray
    from ray.exceptions import RayError

    started = False
    if not ray.is_initialized():
        try:
            if address is None:
                _init_private_ray(ray, workers)
            else:
                _reachable(address)
                ray.init(address=address, log_to_driver=False, logging_level="ERROR")
        except (ConnectionError, RuntimeError, ValueError) as exc:
            hint = _TOKEN_HINT if address is not None and os.environ.get("RAY_AUTH_MODE") != "token" else ""
            raise CosimError(f"--address {address}: cannot join the Ray cluster: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}{hint}") from None
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1)(_compute)
        slots = max(1, int(ray.cluster_resources().get("CPU", workers))) * IN_FLIGHT_PER_WORKER
        queue = list(todo)
        running: dict[Any, str] = {}
        # On Ctrl-C the tasks still running are not cancelled one by one: a force-cancel racing
        # the task's own completion trips a fatal check in Ray's core worker (2.60, "Tried to
        # complete task that was not pending") and aborts the driver. Ending the driver's Ray
        # job (shutdown below, or the driver's exit on a cluster) ends the job's workers.
        while queue or running:
            while queue and len(running) < slots:
                key = queue.pop(0)
                running[task.remote(todo[key], keep_traces)] = key
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                key = running.pop(ref)
                try:
                    doc = ray.get(ref)
                except RayError as exc:  # the task's worker died more than max_retries times
                    doc = errored_doc(todo[key], f"{type(exc).__name__}: {exc}".splitlines()[0])
                on_done(key, doc)
    finally:
        if started:
            ray.shutdown()


BACKENDS: dict[str, Callable[..., None]] = {"local": run_local, "ray": run_ray}
