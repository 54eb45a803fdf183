"""Micro benchmark of the lockstep bus: wall time per step, embedded and split.

One step = publish ``messages_per_step`` signed-envelope-sized frames from 3 sources, end the
step (frames + marker), wait for the step on the ego side and release what is due. Signing and
verification are timed separately (:func:`bench_crypto`). Runs on one core (the split
publisher inherits it; ``--all-cores`` leaves the affinity alone). Not a test: run it and
record the numbers::

    python benchmarks/v2x_bus_bench.py                    # all modes, 2000 steps, 5 messages/step
    python benchmarks/v2x_bus_bench.py --steps 5000 --messages 20
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from v2x.affinity import one_core
from v2x.bus import BusConfig, BusPublisher, BusSubscriber
from v2x.errors import V2XError
from v2x.lockstep import ENCODER, Frame
from v2x.messages import FrictionReport, MessageKind, Position, encode
from v2x.security import Signer, TrustList, Verifier
from v2x.sessions import EmbeddedBus, open_listener, open_session

_SOURCES = MappingProxyType(
    {"rsu1": MessageKind.DENM, "vehicles": MessageKind.FRICTION, "weather": MessageKind.WEATHER}
)
_ORDER = ("vehicles", "rsu1", "vehicles", "weather", "vehicles")


@dataclass(frozen=True)
class BenchResult:
    """Per-step wall time of the bus (microseconds) for one mode."""

    mode: str
    steps: int
    messages_per_step: int
    max_steps_ahead: int | None
    us_per_step_mean: float
    us_per_step_p50: float
    us_per_step_p99: float
    frame_bytes: int


def _sample_envelope() -> bytes:
    report = FrictionReport(12345, 10.0, Position(1234.5, -3.2), "e12_0", 0.42, 0.1, s_m=1230.0)
    return Signer.from_seed("vehicles", "bench").sign(MessageKind.FRICTION, encode(report), 10.0)


def _frame_bytes(data: bytes) -> int:
    return len(ENCODER.encode(Frame(1000, "vehicles", 1000, 50.002, data)))


def _publish_step(bus: BusPublisher, k: int, n: int, data: bytes, dt_s: float) -> None:
    for i in range(n):
        bus.publish(_ORDER[i % len(_ORDER)], k * dt_s + 0.002, data)
    bus.end_step(k)


def _summary(mode: str, per_step_s: list[float], n: int, ahead: int | None, frame_bytes: int) -> BenchResult:
    us = np.asarray(per_step_s) * 1e6
    return BenchResult(mode, len(us), n, ahead, float(us.mean()), float(np.percentile(us, 50)),
                       float(np.percentile(us, 99)), frame_bytes)


def bench_embedded(steps: int = 2000, messages_per_step: int = 5, dt_s: float = 0.05) -> BenchResult:
    """Both ends in one process and one session: publish + end_step + wait_step + release."""
    data = _sample_envelope()
    config = BusConfig(run_id="bench_embedded")
    with EmbeddedBus(config, _SOURCES) as bus:
        times = []
        for k in range(steps):
            t0 = time.perf_counter()
            _publish_step(bus.publisher, k, messages_per_step, data, dt_s)
            bus.subscriber.wait_step(k)
            bus.subscriber.release(k * dt_s)
            times.append(time.perf_counter() - t0)
    return _summary("embedded", times[steps // 10:], messages_per_step, config.max_steps_ahead, _frame_bytes(data))


def bench_split(
    steps: int = 2000, messages_per_step: int = 5, max_steps_ahead: int | None = 0, dt_s: float = 0.05
) -> BenchResult:
    """Ego side here, publisher in a child process over TCP; ``max_steps_ahead=0`` is strict lockstep.

    The figure is the ego side's wall time per step (wait_step + release), which in strict
    lockstep includes the round trip ack -> publisher -> frames + marker.
    """
    config = BusConfig(run_id="bench_split", max_steps_ahead=max_steps_ahead)
    session, endpoint = open_listener()
    try:
        sub = BusSubscriber(session, config)
        cmd = [sys.executable, str(Path(__file__).resolve()), "publisher", "--connect", endpoint, "--steps", str(steps),
               "--messages", str(messages_per_step), "--config", config.model_dump_json()]
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            sub.wait_ready()
            sub.wait_step(0)  # the first step includes the child's start-up: not timed
            times = []
            for k in range(1, steps):
                t0 = time.perf_counter()
                sub.wait_step(k)
                sub.release(k * dt_s)
                times.append(time.perf_counter() - t0)
            _, err = child.communicate(timeout=60)
        except BaseException:
            child.kill()
            child.communicate()
            raise
        if child.returncode != 0:
            raise V2XError(f"bench publisher exited with {child.returncode}: {err.strip()[-2000:]}")
        sub.close()
    finally:
        session.close()
    mode = "split" if max_steps_ahead == 0 else f"split_ahead{max_steps_ahead}"
    return _summary(mode, times[steps // 10:], messages_per_step, max_steps_ahead, _frame_bytes(_sample_envelope()))


def _publisher_child(endpoint: str, steps: int, n: int, config: BusConfig) -> None:
    session = open_session(connect=[endpoint])
    try:
        bus = BusPublisher(session, config, _SOURCES)
        bus.wait_ready()
        data = _sample_envelope()
        for k in range(steps):
            _publish_step(bus, k, n, data, 0.05)
        bus.flush()
        bus.close()
    finally:
        session.close()


def bench_crypto(n: int = 2000) -> dict[str, float]:
    """Microseconds per Ed25519 sign (incl. envelope encoding) and per full verification (incl. decoding)."""
    signer = Signer.from_seed("vehicles", "bench")
    verifier = Verifier(TrustList.from_seeds({"vehicles": "bench"}))
    payload = encode(FrictionReport(12345, 10.0, Position(1234.5, -3.2), "e12_0", 0.42, 0.1, s_m=1230.0))
    t0 = time.perf_counter()
    envelopes = [signer.sign(MessageKind.FRICTION, payload, 10.0) for _ in range(n)]
    t1 = time.perf_counter()
    accepted = sum(verifier.verify(e, 10.0) is not None for e in envelopes)
    t2 = time.perf_counter()
    if accepted != n:
        raise V2XError(f"bench_crypto: only {accepted}/{n} envelopes verified")
    return {"sign_us": (t1 - t0) / n * 1e6, "verify_us": (t2 - t1) / n * 1e6,
            "payload_bytes": float(len(payload)), "envelope_bytes": float(len(envelopes[0]))}


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: run the benchmarks (or the child publisher role) and print JSON lines."""
    parser = argparse.ArgumentParser(prog="python benchmarks/v2x_bus_bench.py")
    parser.add_argument("role", nargs="?", default="all", choices=["all", "publisher"])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--messages", type=int, default=5)
    parser.add_argument("--connect")
    parser.add_argument("--config")
    parser.add_argument("--all-cores", action="store_true", help="do not pin the processes to one core")
    args = parser.parse_args(argv)
    if args.role == "publisher":
        _publisher_child(args.connect, args.steps, args.messages, BusConfig.model_validate_json(args.config))
        return 0
    with contextlib.nullcontext() if args.all_cores else one_core() as cpu:
        print(json.dumps({"cpu": cpu, **bench_crypto()}))
        for result in (bench_embedded(args.steps, args.messages), bench_split(args.steps, args.messages, 0),
                       bench_split(args.steps, args.messages, 8)):
            print(json.dumps(asdict(result)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
