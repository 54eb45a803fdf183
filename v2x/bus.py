"""The Zenoh V2X bus with a per-step lockstep barrier.

Key expressions::

    cosim/<run>/v2x/{denm,friction,weather}/<source>   one Frame per message (delivery time inside)
    cosim/<run>/step                                   StepMarker: step index + frames per source
    cosim/<run>/ack                                    step index the ego side has finished (flow control)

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
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

import msgspec
import zenoh
from pydantic import BaseModel, ConfigDict, Field

from v2x.errors import BusTimeoutError, V2XError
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


class BusConfig(BaseModel):
    """Bus parameters shared by both sides of a run."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    run_id: str = Field("run", pattern=SOURCE_PATTERN, description="<run> chunk of every key expression")
    max_per_source_per_step: int = Field(64, ge=1, description="frames one source may publish per step")
    max_pending_per_source: int = Field(256, ge=1, description="delivered-but-not-due messages kept per source")
    max_sources: int = Field(64, ge=1, description="distinct sources per step the ego side accepts")
    max_steps_ahead: int | None = Field(
        8, ge=0, description="steps the publisher may run ahead of the ego's ack; None: no flow control"
    )
    barrier_timeout_s: float = Field(10.0, gt=0.0, description="longest wait for a step or an ack")
    ready_timeout_s: float = Field(10.0, gt=0.0, description="longest wait for the peer at start-up")


def data_key(run_id: str, kind: MessageKind, source: str) -> str:
    """``cosim/<run>/v2x/<kind>/<source>``."""
    return f"cosim/{run_id}/v2x/{MessageKind(kind).topic}/{source}"


def step_key(run_id: str) -> str:
    """``cosim/<run>/step``: the lockstep end-of-step marker."""
    return f"cosim/{run_id}/step"


def ack_key(run_id: str) -> str:
    """``cosim/<run>/ack``: the ego side's finished-step acknowledgement."""
    return f"cosim/{run_id}/ack"


def _wait(cond: threading.Condition, predicate, timeout_s: float) -> bool:
    with cond:
        return cond.wait_for(predicate, timeout_s)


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
    """

    def __init__(
        self, session: zenoh.Session, config: BusConfig, sources: Mapping[str, MessageKind], first_step: int = 0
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
        self._marker = session.declare_publisher(step_key(config.run_id), congestion_control=block, express=True)
        self._cond = threading.Condition()
        self._acked = first_step - 1
        self._ack_sub = None
        if config.max_steps_ahead is not None:
            self._ack_sub = session.declare_subscriber(ack_key(config.run_id), self._on_ack)
        self._staged: dict[str, list[Frame]] = {s: [] for s in sources}
        self._seq = dict.fromkeys(sources, 0)
        self._next_step = first_step
        self.published = dict.fromkeys(sources, 0)
        self.dropped = dict.fromkeys(sources, 0)

    def _on_ack(self, sample: zenoh.Sample) -> None:
        try:
            step = ACK_DECODER.decode(sample.payload.to_bytes())
        except msgspec.MsgspecError:
            return
        with self._cond:
            if step > self._acked:
                self._acked = step
                self._cond.notify_all()

    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Block until every data publisher and the marker publisher match a subscriber."""
        timeout_s = self.config.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        pubs = [*self._pubs.values(), self._marker]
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
        """Put the staged frames of ``step`` and its marker; returns the counts announced.

        With flow control, first waits until the ego side has acknowledged step
        ``step - 1 - max_steps_ahead``.
        """
        if step != self._next_step:
            raise V2XError(f"end_step({step}) out of order: expected step {self._next_step}")
        ahead = self.config.max_steps_ahead
        if ahead is not None and not _wait(self._cond, lambda: self._acked >= step - 1 - ahead,
                                           self.config.barrier_timeout_s):
            raise BusTimeoutError(f"run {self.config.run_id!r}: ego side did not acknowledge step {step - 1 - ahead}")
        counts: dict[str, int] = {}
        for source, frames in self._staged.items():
            if frames:
                pub = self._pubs[source]
                for frame in frames:
                    pub.put(ENCODER.encode(frame))
                counts[source] = len(frames)
                self.published[source] += len(frames)
                frames.clear()
        self._marker.put(ENCODER.encode(StepMarker(step, counts)))
        self._next_step = step + 1
        return counts

    def flush(self, timeout_s: float | None = None) -> None:
        """Wait until the ego side acknowledged the last ended step (no-op without flow control)."""
        if self._ack_sub is None:
            return
        last = self._next_step - 1
        if not _wait(self._cond, lambda: self._acked >= last, timeout_s or self.config.barrier_timeout_s):
            raise BusTimeoutError(f"run {self.config.run_id!r}: ego side did not acknowledge step {last}")

    def close(self) -> None:
        """Undeclare publishers and the ack subscriber (the session stays open)."""
        for pub in (*self._pubs.values(), self._marker):
            pub.undeclare()
        if self._ack_sub is not None:
            self._ack_sub.undeclare()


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
    """

    def __init__(self, session: zenoh.Session, config: BusConfig, first_step: int = 0) -> None:
        self.config = config
        window = (config.max_steps_ahead if config.max_steps_ahead is not None else 64) + 2
        self._staging = StepStaging(first_step, window, config.max_per_source_per_step, config.max_sources)
        self._pending = PendingQueue(config.max_pending_per_source)
        self._cond = threading.Condition()
        self._frames_taken = 0
        self._data_prefix = f"cosim/{config.run_id}/v2x/"
        self._sub_data = session.declare_subscriber(f"cosim/{config.run_id}/v2x/**", self._on_data)
        self._sub_step = session.declare_subscriber(step_key(config.run_id), self._on_marker)
        self._ack = (
            session.declare_publisher(ack_key(config.run_id), congestion_control=zenoh.CongestionControl.BLOCK,
                                      express=True)
            if config.max_steps_ahead is not None else None
        )

    # Zenoh callbacks run on Zenoh's threads: they must never raise, so anything unexpected in a
    # sample is counted as a bad frame.
    def _on_data(self, sample: zenoh.Sample) -> None:
        try:
            frame = FRAME_DECODER.decode(sample.payload.to_bytes())
            key = str(sample.key_expr)
            ok = key.startswith(self._data_prefix) and key.rsplit("/", 1)[-1] == frame.source
        except Exception:  # see comment above
            ok, frame = False, None
        with self._cond:
            if not ok or frame is None:
                self._staging.drops["bad_frame"] += 1
                return
            self._staging.add_frame(frame)
            if frame.step == self._staging.next_step:
                self._cond.notify_all()

    def _on_marker(self, sample: zenoh.Sample) -> None:
        try:
            marker = MARKER_DECODER.decode(sample.payload.to_bytes())
        except Exception:  # never raise on a Zenoh thread
            marker = None
        with self._cond:
            if marker is None:
                self._staging.drops["bad_frame"] += 1
                return
            self._staging.add_marker(marker)
            self._cond.notify_all()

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

    def wait_step(self, step: int, timeout_s: float | None = None) -> int:
        """Block until ``step`` is complete, move its frames to the pending queue, acknowledge it.

        Returns the number of frames queued. Steps must be claimed in order.
        """
        staging = self._staging
        if step != staging.next_step:
            raise V2XError(f"wait_step({step}) out of order: expected step {staging.next_step}")
        timeout_s = self.config.barrier_timeout_s if timeout_s is None else timeout_s
        with self._cond:
            if not self._cond.wait_for(lambda: staging.complete(step), timeout_s):
                raise BusTimeoutError(
                    f"run {self.config.run_id!r}: step {step} incomplete after {timeout_s} s ({staging.missing(step)})"
                )
            frames = staging.take(step)
        queued = sum(self._pending.push(f) for f in frames)
        self._frames_taken += len(frames)
        if self._ack is not None:
            self._ack.put(ENCODER.encode(step))
        return queued

    def release(self, now_s: float) -> list[Delivery]:
        """Messages whose delivery time is <= ``now_s``, in (delivery_time, source, seq) order."""
        return self._pending.release(now_s)

    def stats(self) -> BusStats:
        """A snapshot of the counters."""
        with self._cond:
            drops = dict(self._staging.drops)
        return BusStats(self._frames_taken, drops, dict(self._pending.dropped), len(self._pending))

    def close(self) -> None:
        """Undeclare subscribers and the ack publisher (the session stays open)."""
        self._sub_data.undeclare()
        self._sub_step.undeclare()
        if self._ack is not None:
            self._ack.undeclare()

