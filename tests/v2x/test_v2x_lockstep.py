"""Staging and pending-queue rules of the lockstep bus, without a transport."""

from __future__ import annotations

import random

from v2x.lockstep import Frame, PendingQueue, StepMarker, StepStaging


def frames(step: int) -> list[Frame]:
    return [Frame(step, src, seq, step * 0.05 + 0.001 * ((seq * 7) % 5), bytes([seq]))
            for src in ("a", "b", "c") for seq in range(6)]


def test_take_is_independent_of_arrival_order():
    results = []
    for seed in range(5):
        st = StepStaging(0, 4, 64, 16)
        items: list[Frame | StepMarker] = [*frames(0), StepMarker(0, {"a": 6, "b": 6, "c": 6})]
        random.Random(seed).shuffle(items)
        for it in items:
            (st.add_marker if isinstance(it, StepMarker) else st.add_frame)(it)
        assert st.complete(0)
        results.append(st.take(0))
    assert all(r == results[0] for r in results)
    keys = [(f.delivery_time_s, f.source, f.seq) for f in results[0]]
    assert keys == sorted(keys)


def test_incomplete_until_all_announced_frames_arrive():
    st = StepStaging(0, 4, 64, 16)
    st.add_marker(StepMarker(0, {"a": 2}))
    assert not st.complete(0) and st.missing(0) == "a: 0/2"
    st.add_frame(Frame(0, "a", 0, 0.0, b""))
    st.add_frame(Frame(1, "a", 0, 0.0, b""))  # next step's frame does not count for step 0
    assert not st.complete(0)
    st.add_frame(Frame(0, "a", 1, 0.0, b""))
    assert st.complete(0)
    assert not st.complete(1)


def test_staging_bounds_and_drop_reasons():
    st = StepStaging(5, 2, 3, 2)
    st.add_frame(Frame(4, "a", 0, 0.0, b""))  # late
    st.add_frame(Frame(8, "a", 0, 0.0, b""))  # beyond the window
    for i in range(10):
        st.add_frame(Frame(5, "a", i, 0.0, b""))  # 3 kept
    st.add_frame(Frame(5, "b", 0, 0.0, b""))
    st.add_frame(Frame(5, "c", 0, 0.0, b""))  # third source
    st.add_marker(StepMarker(5, {"a": 100}))  # clamped to 3
    st.add_marker(StepMarker(5, {"a": 1}))
    assert st.complete(5)
    taken = st.take(5)
    assert [f.source for f in taken] == ["a"] * 3
    assert st.drops == {"bad_frame": 0, "late": 1, "out_of_window": 1, "staging_overflow": 8,
                        "unannounced": 1, "duplicate_marker": 1}
    assert st.next_step == 6


def test_pending_queue_releases_by_time_and_bounds_per_source():
    q = PendingQueue(max_per_source=3)
    for i, t in enumerate([0.3, 0.1, 0.2, 0.15, 0.05]):
        q.push(Frame(0, "a" if i < 4 else "b", i, t, b""))
    assert q.dropped == {"a": 1} and len(q) == 4
    assert [(d.source, d.delivery_time_s) for d in q.release(0.2)] == [("b", 0.05), ("a", 0.1), ("a", 0.2)]
    assert q.release(0.25) == []
    assert q.push(Frame(1, "a", 9, 0.4, b""))  # room again
    assert [d.delivery_time_s for d in q.release(1.0)] == [0.3, 0.4]


def test_every_marker_is_counted_once_and_one_off_the_lockstep_path_is_never_used():
    st = StepStaging(next_step=0, window_steps=4, max_per_source=8, max_sources=8)
    st.add_marker(StepMarker(0, {}), use=False)  # a rogue's, on the bus key while markers ride elsewhere
    st.add_marker(StepMarker(0, {"a": 1}))
    st.add_marker(StepMarker(0, {}))  # a duplicate: counted, the first used one stays
    st.add_marker(StepMarker(99, {}))  # outside the window
    assert st.markers[0] == {"a": 1} and not st.complete(0)
    st.add_frame(Frame(0, "a", 0, 0.0, b"x"))
    assert [f.data for f in st.take(0)] == [b"x"]
    assert st.last_markers == 3 and st.markers_unplaced == 1
    st.add_marker(StepMarker(0, {}))  # late: for a step already taken
    assert st.markers_unplaced == 2 and st.marker_arrivals == {} and st.markers_waiting() == 0
    st.add_marker(StepMarker(2, {}))  # early, for a step in the window that the run may never claim
    st.add_marker(StepMarker(3, {}))
    assert st.markers_unplaced == 2 and st.markers_waiting() == 2
