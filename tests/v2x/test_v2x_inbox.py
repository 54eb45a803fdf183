"""The pull inbox over real Zenoh sessions: same-session delivery, deadlines, origin filtering."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh

from v2x.inbox import WATCHDOG_PERIOD_S, Inbox
from v2x.sessions import open_listener, open_session


@pytest.fixture
def listener():
    session, endpoint = open_listener()
    yield session, endpoint
    session.close()


def test_a_same_session_put_is_in_the_inbox_when_put_returns(listener):
    session, _ = listener
    inbox = Inbox(session, "t/local/**", "t/local/wake", capacity=16, origin=zenoh.Locality.SESSION_LOCAL)
    pub = session.declare_publisher("t/local/a")
    try:
        for i in range(200):  # the embedded bus relies on this: no thread between put and poll
            pub.put(b"%d" % i)
            assert inbox.poll() == ("t/local/a", b"%d" % i)
        assert inbox.poll() is None
    finally:
        pub.undeclare()
        inbox.close()


def test_wait_ends_at_its_deadline_and_a_late_wake_up_is_skipped(listener):
    session, _ = listener
    inbox = Inbox(session, "t/wait", "t/wait", capacity=16)
    pub = session.declare_publisher("t/wait")
    try:
        t0 = time.monotonic()
        assert inbox.wait(t0 + 0.15) is None
        waited = time.monotonic() - t0
        assert 0.15 <= waited < 0.15 + 10 * WATCHDOG_PERIOD_S
        timer = threading.Timer(0.05, lambda: pub.put(b"late"))  # from another thread, while blocked
        timer.start()
        assert inbox.wait(time.monotonic() + 5.0) == ("t/wait", b"late")
        timer.join()
        pub.put(b"")  # empty payloads are wake-ups, never data
        assert inbox.poll() is None
    finally:
        pub.undeclare()
        inbox.close()


def test_a_local_inbox_never_sees_a_remote_peer(listener):
    session, endpoint = listener
    inbox = Inbox(session, "t/o/**", "t/o/wake", capacity=4, origin=zenoh.Locality.SESSION_LOCAL)
    remote_inbox = Inbox(session, "t/o/**", "t/o/wake", capacity=64)
    peer = open_session(connect=[endpoint])
    try:
        pub = peer.declare_publisher("t/o/x", congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + 5.0
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.001)
        for _ in range(20):  # more than the local inbox holds: it would block if it took them
            pub.put(b"remote")
        got = remote_inbox.wait(time.monotonic() + 5.0)
        assert got == ("t/o/x", b"remote")
        assert inbox.poll() is None
    finally:
        peer.close()
        inbox.close()
        remote_inbox.close()


def test_an_inbox_must_accept_local_samples(listener):
    session, _ = listener
    with pytest.raises(ValueError, match="wake-ups are local"):
        Inbox(session, "t/r", "t/r", capacity=4, origin=zenoh.Locality.REMOTE)
