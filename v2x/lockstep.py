"""Transport-independent parts of the lockstep bus: wire frames, step staging, the pending queue.

Kept free of Zenoh so the ordering and bounding rules can be tested (and reasoned about) on
their own; :mod:`v2x.bus` feeds them from Zenoh callbacks.

Ordering rule: within a completed step the frames are sorted by
``(delivery_time_s, source, seq, data)`` before they enter the pending queue, and the pending
queue releases in that order once simulated time reaches ``delivery_time_s``. Arrival order on
the wire therefore never matters.
"""

from __future__ import annotations

import heapq
from typing import Annotated

import msgspec
from msgspec import Meta

SOURCE_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
"""Allowed source names: they become the last key-expression chunk."""

SourceName = Annotated[str, Meta(pattern=SOURCE_PATTERN)]


class Frame(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """One bus sample: the step it was sent in, its source, a per-source bus sequence, delivery time, envelope."""

    step: Annotated[int, Meta(ge=0)]
    source: SourceName
    seq: Annotated[int, Meta(ge=0)]
    delivery_time_s: Annotated[float, Meta(ge=0.0, le=1e9)]
    data: Annotated[bytes, Meta(max_length=65536)]


class StepMarker(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """End-of-step marker: step index and the number of frames each source published in it."""

    step: Annotated[int, Meta(ge=0)]
    counts: dict[SourceName, Annotated[int, Meta(ge=1)]]


class Delivery(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """A message released to the receiver: delivery time, source, bus sequence and the envelope bytes."""

    delivery_time_s: float
    source: str
    seq: int
    data: bytes


FRAME_DECODER = msgspec.msgpack.Decoder(Frame)
MARKER_DECODER = msgspec.msgpack.Decoder(StepMarker)
ACK_DECODER = msgspec.msgpack.Decoder(Annotated[int, Meta(ge=0)])
ENCODER = msgspec.msgpack.Encoder()


class StepStaging:
    """Frames and markers received but not yet claimed by :meth:`take`, bounded in every dimension.

    Not thread-safe by itself; :class:`v2x.bus.BusSubscriber` guards it with its condition lock.

    Parameters
    ----------
    next_step
        First step the receiver will claim.
    window_steps
        Frames or markers more than this many steps ahead of ``next_step`` are dropped.
    max_per_source
        Frames kept per (step, source); the rest are dropped.
    max_sources
        Distinct sources kept per step.
    """

    def __init__(self, next_step: int, window_steps: int, max_per_source: int, max_sources: int) -> None:
        self.next_step = next_step
        self.window_steps = window_steps
        self.max_per_source = max_per_source
        self.max_sources = max_sources
        self.frames: dict[int, dict[str, list[Frame]]] = {}
        self.markers: dict[int, dict[str, int]] = {}
        self.drops: dict[str, int] = dict.fromkeys(
            ("bad_frame", "late", "out_of_window", "staging_overflow", "unannounced", "duplicate_marker"), 0
        )
        # Marker accounting (one marker is expected per step): every marker that arrives for a step
        # still in the window, used or not, until the step is taken; those for no such step.
        self.marker_arrivals: dict[int, int] = {}
        self.markers_unplaced = 0
        self.last_markers = 0  # markers that had arrived for the step :meth:`take` claimed last

    def _in_window(self, step: int) -> bool:
        if step < self.next_step:
            self.drops["late"] += 1
            return False
        if step > self.next_step + self.window_steps:
            self.drops["out_of_window"] += 1
            return False
        return True

    def add_frame(self, frame: Frame) -> None:
        """Stage a frame (or count why it was dropped)."""
        if not self._in_window(frame.step):
            return
        by_source = self.frames.setdefault(frame.step, {})
        bucket = by_source.get(frame.source)
        if bucket is None:
            if len(by_source) >= self.max_sources:
                self.drops["staging_overflow"] += 1
                return
            bucket = by_source[frame.source] = []
        if len(bucket) >= self.max_per_source:
            self.drops["staging_overflow"] += 1
            return
        bucket.append(frame)

    def add_marker(self, marker: StepMarker, use: bool = True) -> None:
        """Record a step's announced counts (the first marker for a step wins); count every arrival.

        ``use=False``: a marker on a path the lockstep does not take its markers from (the bus key
        when they ride on another message): counted as arrived, never used.
        """
        if not self._in_window(marker.step):
            self.markers_unplaced += 1
            return
        self.marker_arrivals[marker.step] = self.marker_arrivals.get(marker.step, 0) + 1
        if not use:
            return
        if marker.step in self.markers:
            self.drops["duplicate_marker"] += 1
            return
        # Clamp to what staging can hold so a mis-configured peer causes drops, not a deadlock.
        self.markers[marker.step] = {s: min(n, self.max_per_source) for s, n in marker.counts.items()}

    def markers_waiting(self) -> int:
        """Markers that arrived for steps in the window not claimed yet (at the end of a run: steps it never had)."""
        return sum(self.marker_arrivals.values())

    def complete(self, step: int) -> bool:
        """True once the marker for ``step`` and every announced frame have arrived."""
        counts = self.markers.get(step)
        if counts is None:
            return False
        by_source = self.frames.get(step, {})
        return all(len(by_source.get(s, ())) >= n for s, n in counts.items())

    def missing(self, step: int) -> str:
        """What ``step`` still waits for (for timeout messages)."""
        counts = self.markers.get(step)
        if counts is None:
            return "end-of-step marker not received"
        by_source = self.frames.get(step, {})
        return ", ".join(f"{s}: {len(by_source.get(s, ()))}/{n}" for s, n in sorted(counts.items()))

    def take(self, step: int) -> list[Frame]:
        """Claim a complete step: its announced frames in canonical order; advance ``next_step``."""
        counts = self.markers.pop(step)
        by_source = self.frames.pop(step, {})
        self.last_markers = self.marker_arrivals.pop(step, 0)
        self.next_step = step + 1
        taken: list[Frame] = []
        for source, frames in by_source.items():
            n = counts.get(source, 0)
            frames.sort(key=frame_order)
            taken.extend(frames[:n])
            self.drops["unannounced"] += len(frames) - n
        taken.sort(key=frame_order)
        return taken


def frame_order(frame: Frame) -> tuple[float, str, int, bytes]:
    """Canonical order of frames: (delivery_time_s, source, seq, data)."""
    return (frame.delivery_time_s, frame.source, frame.seq, frame.data)


class PendingQueue:
    """Delivered-but-not-yet-due messages, ordered by (delivery_time_s, source, seq, data), bounded per source.

    Parameters
    ----------
    max_per_source
        Messages held per source; a newcomer beyond that is dropped and counted in :attr:`dropped`.
    """

    def __init__(self, max_per_source: int) -> None:
        self.max_per_source = max_per_source
        self._heap: list[tuple[float, str, int, bytes]] = []
        self._count: dict[str, int] = {}
        self.dropped: dict[str, int] = {}

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, frame: Frame) -> bool:
        """Queue a frame; False (and counted) if its source's queue is full."""
        n = self._count.get(frame.source, 0)
        if n >= self.max_per_source:
            self.dropped[frame.source] = self.dropped.get(frame.source, 0) + 1
            return False
        self._count[frame.source] = n + 1
        heapq.heappush(self._heap, frame_order(frame))
        return True

    def release(self, now_s: float) -> list[Delivery]:
        """Pop every message whose delivery time is <= ``now_s`` (1 ns tolerance), in canonical order."""
        out: list[Delivery] = []
        heap = self._heap
        limit = now_s + 1e-9
        while heap and heap[0][0] <= limit:
            t, source, seq, data = heapq.heappop(heap)
            self._count[source] -= 1
            out.append(Delivery(t, source, seq, data))
        return out
