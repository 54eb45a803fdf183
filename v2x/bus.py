"""The Zenoh V2X bus with a per-step lockstep barrier.

Key expressions::

    cosim/<run>/v2x/{denm,friction,weather}/<source>   one Frame per message (delivery time inside)
    cosim/<run>/v2x/step                               StepMarker: step index + frames per source
    cosim/<run>/ack                                    step index the ego side has finished (flow control)

Frames and markers share one key space so that the ego side reads them, in order, from one
:class:`~v2x.inbox.Inbox` on its own thread.

Publisher side (:class:`BusPublisher`): stage the step's messages with :meth:`~BusPublisher.publish`
(bounded per source, excess dropped and counted), then :meth:`~BusPublisher.end_step` puts the
frames and the marker. Ego side (:class:`BusSubscriber`): :meth:`~BusSubscriber.wait_step` blocks
until the step's marker *and* every announced frame have arrived, sorts them canonically into the
pending queue, and :meth:`~BusSubscriber.release` hands out the messages whose delivery time has
come. What the ego receives at each step is thus a function of the published data only.

Sessions are Zenoh peers with explicit endpoints and multicast scouting off
(:func:`v2x.sessions.open_session`; :class:`v2x.sessions.EmbeddedBus` wires both ends in one
process). Start-up pitfalls handled: puts before a subscriber is known are dropped
silently, so :meth:`BusPublisher.wait_ready` waits for every publisher's ``matching_status``; the
ego's ack publisher likewise waits for the publisher side's ack subscriber.
"""

from __future__ import annotations

import re
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Self

import msgspec
import zenoh
from pydantic import Field

from v2x.errors import BusTimeoutError, V2XError
from v2x.inbox import Inbox
from v2x.lockstep import (
    ACK_DECODER,
    ENCODER,
    FRAME_DECODER,
    MARKER_DECODER,
    SOURCE_PATTERN,
    Delivery,
    Frame,
    PendingQueue,
    StepMarker,
    StepStaging,
)
from v2x.messages import MessageKind
from v2x.params import Params


class BusConfig(Params):
    """Bus parameters shared by both sides of a run."""

    run_id: str = Field("run", pattern=SOURCE_PATTERN, description="<run> chunk of every key expression")
    max_per_source_per_step: int = Field(64, ge=1, description="frames one source may publish per step")
    max_pending_per_source: int = Field(256, ge=1, description="delivered-but-not-due messages kept per source")
    max_sources: int = Field(64, ge=1, description="distinct sources per step the ego side accepts")
    max_steps_ahead: int | None = Field(
        8, ge=0, description="steps the publisher may run ahead of the ego's ack; None: no flow control "
                             "(the engine's runs take no acks: their lockstep keeps the world a step ahead at most)"
    )
    barrier_timeout_s: float = Field(10.0, gt=0.0, description="longest wait for a step or an ack")
    ready_timeout_s: float = Field(10.0, gt=0.0, description="longest wait for the peer at start-up")


def data_key(run_id: str, kind: MessageKind, source: str) -> str:
    """``cosim/<run>/v2x/<kind>/<source>``."""
    return f"cosim/{run_id}/v2x/{MessageKind(kind).topic}/{source}"


def step_key(run_id: str) -> str:
    """``cosim/<run>/v2x/step``: the lockstep end-of-step marker."""
    return f"cosim/{run_id}/v2x/step"


def ack_key(run_id: str) -> str:
    """``cosim/<run>/ack``: the ego side's finished-step acknowledgement."""
    return f"cosim/{run_id}/ack"


def _origin(local: bool) -> zenoh.Locality:
    """Where an inbox takes samples from: only this session when the other end is in it, else anywhere.

    With both ends in one session the draining thread also fills the inbox, so a remote peer must
    not be able to fill it up (a full FIFO would block that thread's own put for good).
    """
    return zenoh.Locality.SESSION_LOCAL if local else zenoh.Locality.ANY


class BusPublisher:
    """Publisher side of the lockstep bus for a fixed set of sources.

    Parameters
    ----------
    session
        An open Zenoh session.
    config
        Bus parameters.
    sources
        ``{source name: message kind}``; names become key-expression chunks.
    first_step
        Index of the first step that will be published.
    local
        The ego side is in this same session (:class:`v2x.sessions.EmbeddedBus`): acks are taken
        from this session only.
    express
        Send the marker express, which flushes the step's batched frames to a remote ego side at
        once. Not needed with both ends in one session.
    send_marker
        Put the marker on the bus. ``False``: :meth:`end_step` only returns the counts and the
        caller carries them in a per-step message of its own (split mode's road frame), which
        the ego side hands to :meth:`BusSubscriber.add_marker`: one put less per step.
    on_marker
        With ``send_marker=False``: ``on_marker(step, counts)`` receives each step's counts from
        :meth:`end_step` (the embedded bus of one thread hands them to its subscriber in memory).
    flow_control
        ``False``: take no acks, whatever ``config.max_steps_ahead`` says, for a publisher that
        cannot run ahead (one thread drives both ends in turn).
    """

    def __init__(
        self, session: zenoh.Session, config: BusConfig, sources: Mapping[str, MessageKind], first_step: int = 0,
        local: bool = False, express: bool = True, send_marker: bool = True,
        on_marker: Callable[[int, dict[str, int]], None] | None = None, flow_control: bool = True,
    ) -> None:
        bad = [s for s in sources if not _valid_source(s)]
        if bad:
            raise V2XError(f"bus sources {bad}: names must match {SOURCE_PATTERN}")
        self.config = config
        block = zenoh.CongestionControl.BLOCK
        self._pubs = {
            s: session.declare_publisher(data_key(config.run_id, k, s), congestion_control=block)
            for s, k in sources.items()
        }
        self._marker = (session.declare_publisher(step_key(config.run_id), congestion_control=block,
                                                  express=express and not local) if send_marker else None)
        self._on_marker = None if send_marker else on_marker
        self._acked = first_step - 1
        self._acks = None
        # one ack per step; the ego is at most `ahead` + 1 behind
        if config.max_steps_ahead is not None and flow_control:
            key = ack_key(config.run_id)
            self._acks = Inbox(session, key, key, capacity=config.max_steps_ahead + 64, origin=_origin(local))
        self._staged: dict[str, list[Frame]] = {s: [] for s in sources}
        self._seq = dict.fromkeys(sources, 0)
        self._next_step = first_step
        self.published = dict.fromkeys(sources, 0)
        self.dropped = dict.fromkeys(sources, 0)

    def _take_ack(self, data: bytes) -> None:
        try:
            step = ACK_DECODER.decode(data)
        except msgspec.MsgspecError:
            return
        self._acked = max(self._acked, step)

    def _await_ack(self, step: int, timeout_s: float) -> None:
        """Take the acks that are in; block until ``step`` is acknowledged (BusTimeoutError after ``timeout_s``)."""
        while (item := self._acks.poll()) is not None:
            self._take_ack(item[1])
        deadline = time.monotonic() + timeout_s
        while self._acked < step:
            item = self._acks.wait(deadline)
            if item is None:
                raise BusTimeoutError(f"run {self.config.run_id!r}: ego side did not acknowledge step {step}")
            self._take_ack(item[1])

    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Block until every data publisher and the marker publisher match a subscriber."""
        timeout_s = self.config.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        pubs = [*self._pubs.values(), *([self._marker] if self._marker is not None else [])]
        while not all(_matching(p) for p in pubs):
            if time.monotonic() > deadline:
                raise BusTimeoutError(f"run {self.config.run_id!r}: no ego-side subscriber after {timeout_s} s")
            time.sleep(0.001)

    def has_room(self, source: str) -> bool:
        """Whether ``source`` may still stage a message this step (a flood stops here, before any work)."""
        staged = self._staged.get(source)
        return staged is not None and len(staged) < self.config.max_per_source_per_step

    def publish(self, source: str, delivery_time_s: float, data: bytes) -> bool:
        """Stage one message for the current step; False (and counted in :attr:`dropped`) past the per-step bound."""
        staged = self._staged.get(source)
        if staged is None:
            raise V2XError(f"bus source {source!r} was not declared; declared: {sorted(self._staged)}")
        if len(staged) >= self.config.max_per_source_per_step:
            self.dropped[source] += 1
            return False
        staged.append(Frame(self._next_step, source, self._seq[source], float(delivery_time_s), data))
        self._seq[source] += 1
        return True

    def end_step(self, step: int) -> dict[str, int]:
        """Put the staged frames of ``step`` and its marker; returns the counts announced (the marker's).

        With flow control, first waits until the ego side has acknowledged step
        ``step - 1 - max_steps_ahead``.
        """
        if step != self._next_step:
            raise V2XError(f"end_step({step}) out of order: expected step {self._next_step}")
        if self._acks is not None:
            self._await_ack(step - 1 - self.config.max_steps_ahead, self.config.barrier_timeout_s)
        counts: dict[str, int] = {}
        for source, frames in self._staged.items():
            if frames:
                pub = self._pubs[source]
                for frame in frames:
                    pub.put(ENCODER.encode(frame))
                counts[source] = len(frames)
                self.published[source] += len(frames)
                frames.clear()
        if self._marker is not None:
            self._marker.put(ENCODER.encode(StepMarker(step, counts)))
        elif self._on_marker is not None:
            self._on_marker(step, counts)
        self._next_step = step + 1
        return counts

    def flush(self, timeout_s: float | None = None) -> None:
        """Wait until the ego side acknowledged the last ended step (no-op without flow control)."""
        if self._acks is not None:
            self._await_ack(self._next_step - 1, timeout_s or self.config.barrier_timeout_s)

    def close(self) -> None:
        """Undeclare publishers and the ack inbox (the session stays open)."""
        for pub in self._pubs.values():
            pub.undeclare()
        if self._marker is not None:
            self._marker.undeclare()
        if self._acks is not None:
            self._acks.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _matching(publisher: zenoh.Publisher) -> bool:
    """Whether ``publisher`` has a matching subscriber.

    The 1.10 stub types ``matching_status`` as ``bool`` but it returns a ``MatchingStatus`` object
    (always truthy): read its ``.matching``.
    """
    status = publisher.matching_status
    return bool(getattr(status, "matching", status))


def _valid_source(name: str) -> bool:
    return re.fullmatch(SOURCE_PATTERN, name) is not None


@dataclass(frozen=True)
class BusStats:
    """Counters of the ego side: frames taken, drops by reason, pending-queue drops per source."""

    frames_taken: int
    drops: dict[str, int]
    pending_dropped: dict[str, int]
    pending: int


class BusSubscriber:
    """Ego side of the lockstep bus.

    Parameters
    ----------
    session
        An open Zenoh session.
    config
        Bus parameters (same as the publisher side's).
    first_step
        Index of the first step :meth:`wait_step` will be called with.
    local
        The publisher side is in this same session (:class:`v2x.sessions.EmbeddedBus`). Its
        frames are then read from a session-local inbox, and whatever a remote peer sends on the
        bus's keys arrives through a callback and is staged (and counted) like any frame.
    express
        Send the acks express (at once). Not needed with both ends in one session, or when an
        express message follows each ack on the same session anyway (split mode's ego state).
    bus_markers
        Take the step markers from the bus's marker key. ``False``: they come by
        :meth:`add_marker` only (split mode's road frames), and one on the bus key is counted
        (:attr:`markers_last_step`, :meth:`markers_unplaced`) but never used: a peer cannot
        announce a step before the world does.
    acks
        ``False``: send no acks (the publisher takes none: see ``BusPublisher(flow_control=False)``).

    Not thread-safe: every method is called from the thread that runs the ego side.
    """

    def __init__(self, session: zenoh.Session, config: BusConfig, first_step: int = 0, local: bool = False,
                 express: bool = True, bus_markers: bool = True, acks: bool = True) -> None:
        self.config = config
        self._bus_markers = bus_markers
        run = config.run_id
        window = (config.max_steps_ahead if config.max_steps_ahead is not None else 64) + 2
        self._staging = StepStaging(first_step, window, config.max_per_source_per_step, config.max_sources)
        self._pending = PendingQueue(config.max_pending_per_source)
        self._frames_taken = 0
        self._data_prefix = f"cosim/{run}/v2x/"
        self._marker_key = step_key(run)
        # What staging can hold over its window, plus the markers: a publisher that keeps to the
        # per-step bounds never fills the FIFO between two drains.
        capacity = window * (config.max_per_source_per_step * config.max_sources + 1)
        self._inbox = Inbox(session, f"cosim/{run}/v2x/**", f"cosim/{run}/v2x/wake", capacity, _origin(local))
        self._strangers: deque[tuple[str, bytes]] = deque()  # remote samples, in embedded mode
        self._strangers_cap = capacity
        self._strangers_over = self._strangers_over_counted = 0
        self._stranger_sub = (
            session.declare_subscriber(f"cosim/{run}/v2x/**", self._on_stranger, allowed_origin=zenoh.Locality.REMOTE)
            if local else None
        )
        self._ack = (
            session.declare_publisher(ack_key(run), congestion_control=zenoh.CongestionControl.BLOCK,
                                      express=express and not local)
            if config.max_steps_ahead is not None and acks else None
        )

    def _on_stranger(self, sample: zenoh.Sample) -> None:
        """On a Zenoh thread: only queue (deque appends are atomic); staging is the ego thread's."""
        try:
            if len(self._strangers) < self._strangers_cap:
                self._strangers.append((str(sample.key_expr), sample.payload.to_bytes()))
            else:
                self._strangers_over += 1  # only this thread writes it
        except Exception:  # a Zenoh callback must never raise
            pass

    def _take(self, key: str, data: bytes) -> None:
        """Stage one sample of the bus's key space (or count it as a bad frame)."""
        staging = self._staging
        try:
            if key == self._marker_key:
                staging.add_marker(MARKER_DECODER.decode(data), use=self._bus_markers)
                return
            frame = FRAME_DECODER.decode(data)
        except msgspec.MsgspecError:
            staging.drops["bad_frame"] += 1
            return
        if key.startswith(self._data_prefix) and key.rsplit("/", 1)[-1] == frame.source:
            staging.add_frame(frame)
        else:
            staging.drops["bad_frame"] += 1

    def _drain(self) -> None:
        """Stage everything that has arrived."""
        while (item := self._inbox.poll()) is not None:
            self._take(*item)
        strangers = self._strangers
        while strangers:
            self._take(*strangers.popleft())
        over = self._strangers_over - self._strangers_over_counted
        if over:
            self._staging.drops["staging_overflow"] += over
            self._strangers_over_counted += over

    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Block until the publisher side's ack subscriber is known (no-op without flow control)."""
        if self._ack is None:
            return
        timeout_s = self.config.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while not _matching(self._ack):
            if time.monotonic() > deadline:
                raise BusTimeoutError(f"run {self.config.run_id!r}: no publisher side after {timeout_s} s")
            time.sleep(0.001)

    def add_marker(self, step: int, counts: Mapping[str, int]) -> None:
        """A step's marker that came another way than the bus (see ``BusPublisher(send_marker=False)``)."""
        self._staging.add_marker(StepMarker(step, dict(counts)))

    def wait_step(self, step: int, timeout_s: float | None = None) -> int:
        """Block until ``step`` is complete, move its frames to the pending queue, acknowledge it.

        Returns the number of frames queued. Steps must be claimed in order.
        """
        staging = self._staging
        if step != staging.next_step:
            raise V2XError(f"wait_step({step}) out of order: expected step {staging.next_step}")
        self._drain()
        timeout_s = self.config.barrier_timeout_s if timeout_s is None else timeout_s  # the bound of every wait
        if not staging.complete(step):
            deadline = time.monotonic() + timeout_s
            while not staging.complete(step):
                item = self._inbox.wait(deadline)
                if item is not None:
                    self._take(*item)
                self._drain()  # strangers too, and a last look after a timeout
                if item is None and not staging.complete(step):
                    raise BusTimeoutError(f"run {self.config.run_id!r}: step {step} incomplete after "
                                          f"{timeout_s} s ({staging.missing(step)})")
        frames = staging.take(step)
        queued = sum(self._pending.push(f) for f in frames)
        self._frames_taken += len(frames)
        if self._ack is not None:
            self._ack.put(ENCODER.encode(step))
        return queued

    @property
    def markers_last_step(self) -> int:
        """Markers that had arrived for the step :meth:`wait_step` claimed last (one is expected)."""
        return self._staging.last_markers

    def markers_unplaced(self) -> int:
        """Markers for no step the run claimed, after staging what has arrived: for a step already claimed or
        outside the window, and those waiting for a step not claimed (called when the run is over, those are
        for steps it never had)."""
        self._drain()
        return self._staging.markers_unplaced + self._staging.markers_waiting()

    def release(self, now_s: float) -> list[Delivery]:
        """Messages whose delivery time is <= ``now_s``, in (delivery_time, source, seq) order."""
        return self._pending.release(now_s)

    def stats(self) -> BusStats:
        """A snapshot of the counters (after staging what has arrived)."""
        self._drain()
        drops = dict(self._staging.drops)
        return BusStats(self._frames_taken, drops, dict(self._pending.dropped), len(self._pending))

    def close(self) -> None:
        """Undeclare the inbox, the strangers' subscriber and the ack publisher (the session stays open)."""
        self._inbox.close()
        if self._stranger_sub is not None:
            self._stranger_sub.undeclare()
        if self._ack is not None:
            self._ack.undeclare()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
