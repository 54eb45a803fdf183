"""A Zenoh subscriber read on its owner's thread: no Python callback thread, no GIL hand-over.

zenoh-python runs every callback subscriber on a thread of its own, which has to take the GIL
from the control loop for each sample; on a 2-core machine that slowed every other part of the
step loop about threefold (see benchmarks/RESULTS.md). An :class:`Inbox` is a FIFO-handler
subscriber instead. Zenoh fills it without the GIL: a put in the same session is in it before
``put`` returns (~1 µs), a remote sample is pushed by Zenoh's I/O thread, and a blocking
receive waits inside Zenoh with the GIL released.

Zenoh's blocking ``recv`` has no timeout. The first wait that has to block starts a watchdog
thread; once the wait's deadline passes, it puts an empty sample on ``wake_key``, a key the
inbox matches, published to this session only. Empty payloads are therefore wake-ups: senders
on the inbox's key expression must send non-empty payloads.

A full FIFO blocks whoever pushes into it. Nothing on the draining thread may put into its own
inbox more than ``capacity`` samples between two drains; ``origin`` keeps remote senders (a
flooding peer) out of an inbox that this thread also fills, or local ones out of a remote one.
"""

from __future__ import annotations

import threading
import time

import zenoh

WATCHDOG_PERIOD_S = 0.02


class _Watchdog:
    """Wakes a blocked :meth:`Inbox.wait` once its deadline has passed."""

    def __init__(self, wake: zenoh.Publisher) -> None:
        self.deadline: float | None = None  # written by the waiting thread, read here
        self._wake = wake
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cosim-inbox-watchdog", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(WATCHDOG_PERIOD_S):
            deadline = self.deadline
            if deadline is not None and time.monotonic() >= deadline:
                self.deadline = None
                self._wake.put(b"")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


class Inbox:
    """Samples of ``key_expr`` as ``(key, payload)``, polled or awaited on the calling thread.

    Parameters
    ----------
    session
        An open Zenoh session.
    key_expr
        What to subscribe to.
    wake_key
        A concrete key matched by ``key_expr`` for the watchdog's wake-ups.
    capacity
        FIFO bound (samples); memory is taken as samples arrive, not up front.
    origin
        ``ANY`` or ``SESSION_LOCAL`` (the wake-ups are session-local, so ``REMOTE`` cannot wake).
    """

    def __init__(self, session: zenoh.Session, key_expr: str, wake_key: str, capacity: int,
                 origin: zenoh.Locality = zenoh.Locality.ANY) -> None:
        if origin == zenoh.Locality.REMOTE:
            raise ValueError("an Inbox must accept session-local samples: its wake-ups are local")
        self._session = session
        self._wake_key = wake_key
        self._sub = session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(capacity), allowed_origin=origin)
        self._watchdog: _Watchdog | None = None
        self._wake: zenoh.Publisher | None = None

    def poll(self) -> tuple[str, bytes] | None:
        """The next sample if one is there, else ``None`` (wake-ups skipped)."""
        while True:
            sample = self._sub.try_recv()
            if sample is None:
                return None
            data = sample.payload.to_bytes()
            if data:
                return str(sample.key_expr), data

    def wait(self, deadline: float) -> tuple[str, bytes] | None:
        """The next sample, blocking until ``deadline`` (``time.monotonic()``); ``None`` once it has passed."""
        item = self.poll()
        if item is not None:
            return item
        if self._watchdog is None:
            self._wake = self._session.declare_publisher(self._wake_key,
                                                         allowed_destination=zenoh.Locality.SESSION_LOCAL)
            self._watchdog = _Watchdog(self._wake)
        try:
            while True:
                self._watchdog.deadline = deadline
                sample = self._sub.recv()
                data = sample.payload.to_bytes()
                if data:
                    return str(sample.key_expr), data
                if time.monotonic() >= deadline:  # else a late wake-up from an earlier wait: go on
                    return None
        finally:
            self._watchdog.deadline = None

    def close(self) -> None:
        """Stop the watchdog, undeclare the subscriber (the session stays open)."""
        if self._watchdog is not None:
            self._watchdog.stop()
            self._wake.undeclare()
        self._sub.undeclare()
