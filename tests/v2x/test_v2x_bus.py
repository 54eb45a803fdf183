"""The lockstep bus over real Zenoh sessions: ordering, determinism, garbage, floods, split mode."""

from __future__ import annotations

import random
import threading
import time

import msgspec
import pytest
import zenoh

from benchmarks.v2x_split_demo import SOURCES, DemoEgo, DemoPublisher, DemoScenario, run_embedded, run_split
from v2x.bus import BusConfig, BusPublisher, BusSubscriber, data_key, step_key
from v2x.errors import BusTimeoutError, V2XError
from v2x.lockstep import ENCODER, Frame, StepMarker
from v2x.messages import MessageKind
from v2x.sessions import EmbeddedBus, open_listener, open_session

TWO = {"a": MessageKind.FRICTION, "b": MessageKind.DENM}


def test_release_follows_delivery_time_not_publish_order():
    with EmbeddedBus(BusConfig(run_id="order"), TWO) as bus:
        items = [("a", 0.003, b"a3"), ("b", 0.001, b"b1"), ("a", 0.060, b"a60"), ("b", 0.003, b"b3")]
        random.Random(1).shuffle(items)
        for src, t, data in items:
            assert bus.publisher.publish(src, t, data)
        assert bus.publisher.end_step(0) == {"a": 2, "b": 2}
        assert bus.subscriber.wait_step(0) == 4
        assert [d.data for d in bus.subscriber.release(0.0)] == []
        assert [d.data for d in bus.subscriber.release(0.05)] == [b"b1", b"a3", b"b3"]  # ties: by source
        bus.publisher.end_step(1)  # an empty step still has a marker
        assert bus.subscriber.wait_step(1) == 0
        assert [d.data for d in bus.subscriber.release(0.1)] == [b"a60"]


def test_same_seed_same_deliveries_and_seed_matters():
    a, b = run_embedded(DemoScenario(seed=3, steps=80)), run_embedded(DemoScenario(seed=3, steps=80))
    assert a.log == b.log and a.estimates == b.estimates
    assert sum(len(msgspec.msgpack.decode(entry)[1]) for entry in a.log) > 50
    assert run_embedded(DemoScenario(seed=4, steps=80)).digest != a.digest


def test_barrier_errors():
    with EmbeddedBus(BusConfig(run_id="errors", barrier_timeout_s=0.3), TWO) as bus:
        with pytest.raises(V2XError, match="out of order"):
            bus.subscriber.wait_step(1)
        with pytest.raises(BusTimeoutError, match="marker not received"):
            bus.subscriber.wait_step(0, timeout_s=0.2)
        with pytest.raises(V2XError, match="not declared"):
            bus.publisher.publish("zzz", 0.0, b"")
        with pytest.raises(V2XError, match="out of order"):
            bus.publisher.end_step(3)


def test_garbage_on_the_bus_is_counted_and_the_loop_goes_on():
    config = BusConfig(run_id="garbage")
    with EmbeddedBus(config, TWO, listen=True) as bus:  # a session a rogue peer can reach
        rogue = open_session(connect=[bus.endpoint])
        try:
            rogue_pub = rogue.declare_publisher(data_key("garbage", MessageKind.FRICTION, "a"))
            rogue_step = rogue.declare_publisher(step_key("garbage"))
            while not (rogue_pub.matching_status.matching and rogue_step.matching_status.matching):
                time.sleep(0.001)
            rogue_pub.put(b"\xc1not msgpack")
            rogue_pub.put(ENCODER.encode(Frame(0, "b", 0, 0.0, b"wrong key")))  # source does not match key
            rogue_step.put(b"[]")
            for k in range(3):
                bus.publisher.publish("a", k * 0.05, b"ok")
                bus.publisher.end_step(k)
                bus.subscriber.wait_step(k)
                assert [d.data for d in bus.subscriber.release(k * 0.05)] == [b"ok"]
            deadline = time.monotonic() + 5.0
            while bus.subscriber.stats().drops["bad_frame"] < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert bus.subscriber.stats().drops["bad_frame"] == 3
        finally:
            rogue.close()


@pytest.mark.slow
def test_flood_burst_through_the_publisher_is_bounded():
    base = run_embedded(DemoScenario(seed=5, steps=60))
    flood = run_embedded(DemoScenario(seed=5, steps=60, burst_step=20, burst_size=100_000))
    assert len(flood.log) == 60  # every step completed
    assert flood.publisher_dropped["flood"] == 100_000 - 64
    assert flood.counts["untrusted_key"] == 64  # the ones that passed the bound, all rejected
    assert flood.estimates == base.estimates  # the world model is untouched
    assert {k: v for k, v in flood.counts.items() if k != "untrusted_key"} == {
        k: v for k, v in base.counts.items() if k != "untrusted_key"}


@pytest.mark.slow
def test_source_at_ten_times_its_rate_is_dropped_not_stalling():
    bus = BusConfig(run_id="demo", max_per_source_per_step=4)
    base = run_embedded(DemoScenario(seed=5, steps=60, bus=bus))
    fast = run_embedded(DemoScenario(seed=5, steps=60, bus=bus, vehicle_rate_factor=10.0))
    assert len(fast.log) == 60 and fast.publisher_dropped["vehicles"] > 0
    assert fast.publisher_dropped["rsu1"] == fast.publisher_dropped["weather"] == 0

    def others(result):
        return [[d for d in msgspec.msgpack.decode(e)[1] if d[1] != "vehicles"] for e in result.log]

    assert others(fast) == others(base)  # the other sources' deliveries are unchanged


@pytest.mark.slow
def test_raw_flood_from_a_rogue_peer_does_not_stall_or_leak():
    scenario = DemoScenario(seed=5, steps=40, bus=BusConfig(run_id="rawflood"))
    base = run_embedded(scenario)
    n = 100_000
    with EmbeddedBus(scenario.bus, SOURCES, listen=True) as bus:  # a session a rogue peer can reach
        pub, ego = DemoPublisher(scenario, bus.publisher), DemoEgo(scenario, bus.subscriber)
        rogue = open_session(connect=[bus.endpoint])
        try:
            # BLOCK so that every rogue frame really reaches the ego side (DROP would lose them in transit).
            rogue_pub = rogue.declare_publisher(data_key("rawflood", MessageKind.FRICTION, "rogue"),
                                                congestion_control=zenoh.CongestionControl.BLOCK)
            while not rogue_pub.matching_status.matching:
                time.sleep(0.001)
            frame = ENCODER.encode(Frame(10, "rogue", 0, 0.5, b"x" * 100))
            flood = threading.Thread(target=lambda: [rogue_pub.put(frame) for _ in range(n)])
            flood.start()
            for k in range(scenario.steps):
                pub.step(k)
                ego.step(k)
            flood.join(timeout=60.0)
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline:
                drops = bus.subscriber.stats().drops
                if drops["late"] + drops["staging_overflow"] + drops["unannounced"] >= n:
                    break
                time.sleep(0.02)
        finally:
            rogue.close()
    assert drops["late"] + drops["staging_overflow"] + drops["unannounced"] == n  # all counted, none delivered
    assert tuple(ego.log) == base.log


@pytest.mark.slow
def test_split_mode_is_byte_identical_to_embedded():
    scenario = DemoScenario(seed=7, steps=200)
    embedded = run_embedded(scenario)
    split = run_split(scenario)
    assert split.log == embedded.log and split.digest == embedded.digest
    assert split.counts == embedded.counts and split.estimates == embedded.estimates
    strict = run_split(DemoScenario(seed=7, steps=200, bus=BusConfig(run_id="demo", max_steps_ahead=0)))
    assert strict.log == embedded.log


def test_marker_wire_format():
    marker = StepMarker(3, {"rsu1": 2})
    assert msgspec.msgpack.decode(ENCODER.encode(marker)) == [3, {"rsu1": 2}]


def test_a_marker_carried_outside_the_bus_completes_the_step():
    config = BusConfig(run_id="carried", max_steps_ahead=None, barrier_timeout_s=0.3)
    session, _ = open_listener()
    try:
        sub = BusSubscriber(session, config, local=True)
        pub = BusPublisher(session, config, TWO, local=True, send_marker=False)
        pub.wait_ready()
        pub.publish("a", 0.01, b"a0")
        counts = pub.end_step(0)
        assert counts == {"a": 1}
        with pytest.raises(BusTimeoutError, match="marker not received"):
            sub.wait_step(0)  # the frame is there, the marker is not: no step yet
        sub.add_marker(0, counts)
        assert sub.wait_step(0) == 1
        assert [d.data for d in sub.release(0.05)] == [b"a0"]
        pub.close()
        sub.close()
    finally:
        session.close()


def test_a_one_thread_embedded_bus_hands_the_marker_over_in_memory_and_takes_no_acks():
    """The episode loop's bus: the frames cross Zenoh, the counts do not, and nothing waits for an ack."""
    with EmbeddedBus(BusConfig(run_id="one", max_steps_ahead=0), TWO, one_thread=True) as bus:
        assert bus.publisher._marker is None and bus.publisher._acks is None and bus.subscriber._ack is None
        for k in range(20):  # max_steps_ahead=0 with acks would need each ack before the next end_step
            assert bus.publisher.publish("a", 0.05 * k, b"a%d" % k)
            assert bus.publisher.end_step(k) == {"a": 1}
            assert bus.subscriber.wait_step(k) == 1  # the frame came over the bus, the marker in memory
            assert [d.data for d in bus.subscriber.release(0.05 * k)] == [b"a%d" % k]
        assert bus.publisher.end_step(20) == {}
        assert bus.subscriber.wait_step(20) == 0
        assert bus.subscriber.stats().drops["duplicate_marker"] == 0
    with pytest.raises(V2XError, match="one_thread"):
        EmbeddedBus(BusConfig(run_id="one"), TWO, one_thread=True, listen=True)


def test_an_embedded_bus_with_more_sources_than_the_ego_takes_is_refused():
    many = {f"s{i}": MessageKind.FRICTION for i in range(3)}
    with pytest.raises(V2XError, match="max_sources=2"):
        EmbeddedBus(BusConfig(run_id="many", max_sources=2), many)


def test_the_embedded_bus_opens_no_listener():
    """Embedded mode: one session, no endpoint at all, so no other process can reach the run's keys."""
    import os
    import subprocess

    with EmbeddedBus(BusConfig(run_id="closed"), TWO) as bus:
        assert bus.endpoint is None
        listening = subprocess.run(["ss", "-ltnup"], capture_output=True, text=True, check=True).stdout
        assert f"pid={os.getpid()}," not in listening
