"""A small deterministic V2X scenario run embedded (one process) or split (two processes over TCP).

Straight road along x, ego at x = v t; one roadside unit, vehicles ahead reading a wet patch,
a weather service that starts reporting rain. The received-message log (every released
:class:`~v2x.lockstep.Delivery`, per step) must be byte-identical in both modes for one seed.

Usage::

    python benchmarks/v2x_split_demo.py compare --seed 7 --steps 200     # runs both, prints log hashes
    python benchmarks/v2x_split_demo.py publisher --connect tcp/127.0.0.1:PORT --scenario '{...}'  (child role)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

from pydantic import BaseModel, ConfigDict, Field

from v2x.bus import BusConfig, BusPublisher, BusSubscriber
from v2x.channel import ChannelConfig, ChannelModel, link_generator
from v2x.errors import V2XError
from v2x.lockstep import ENCODER
from v2x.messages import MessageKind, PrecipitationType, SurfaceState
from v2x.pipeline import EgoSide, PublisherSide
from v2x.security import Signer, TrustList, Verifier
from v2x.sessions import EmbeddedBus, open_listener, open_session
from v2x.sources import (
    RoadsideUnit,
    RoadsideUnitConfig,
    VehicleObservation,
    VehicleReporter,
    VehicleReporterConfig,
    WatchedLane,
    WeatherService,
    WeatherServiceConfig,
    WeatherState,
)
from v2x.world_model import WorldModel

LANE_LENGTH_M = 250.0
PREVIEW_M = 300.0


class DemoScenario(BaseModel):
    """Parameters of the demo run (JSON-serialisable: it is passed to the child process)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    seed: int = Field(7, ge=0)
    steps: int = Field(200, ge=1)
    dt_s: float = Field(0.05, gt=0.0)
    speed_mps: float = Field(15.0, ge=0.0)
    n_vehicles: int = Field(10, ge=0)
    vehicle_rate_factor: float = Field(1.0, gt=0.0, description="multiplies the CAM-like rate (flood tests)")
    burst_step: int | None = Field(None, ge=0, description="step at which the 'flood' source bursts")
    burst_size: int = Field(0, ge=0, description="messages in the burst (untrusted key, pre-signed once)")
    bus: BusConfig = BusConfig(run_id="demo")


def lane_of(x_m: float) -> str:
    """Lane id of the demo road at ``x_m`` (one lane per 250 m edge)."""
    return f"e{int(max(x_m, 0.0) // LANE_LENGTH_M)}_0"


def true_mu(lane_id: str, t_s: float) -> float:
    """Ground truth: dry 0.9, except edge 1 (250-500 m), wet (0.35) once it rains at t >= 1 s."""
    return 0.35 if lane_id == "e1_0" and t_s >= 1.0 else 0.9


def weather_at(t_s: float) -> WeatherState:
    """Dry until 1 s, then rain."""
    if t_s < 1.0:
        return WeatherState()
    return WeatherState(PrecipitationType.RAIN, 6.0, 3000.0, SurfaceState.WET, 0.6)


SOURCES = MappingProxyType({"rsu1": MessageKind.DENM, "vehicles": MessageKind.FRICTION, "weather": MessageKind.WEATHER,
                            "flood": MessageKind.FRICTION})


def trust_list(scenario: DemoScenario) -> TrustList:
    """Trust list of the demo (the 'flood' source is deliberately not in it)."""
    return TrustList.from_seeds({name: f"demo/{scenario.seed}/{name}" for name in ("rsu1", "vehicles", "weather")})


class DemoPublisher:
    """The publisher ("SUMO") side: ground truth -> sources -> PublisherSide."""

    def __init__(self, scenario: DemoScenario, bus: BusPublisher) -> None:
        self.scenario = scenario
        s = scenario.seed
        watched = (WatchedLane(lane_id="e1_0", x_m=250.0, y_m=0.0, length_m=250.0),
                   WatchedLane(lane_id="e2_0", x_m=500.0, y_m=0.0, length_m=250.0))
        self.rsu = RoadsideUnit(RoadsideUnitConfig(name="rsu1", station_id=101, x_m=375.0, y_m=8.0,
                                                   watched=watched, rate_hz=2.0), seed=s)
        self.vehicles = VehicleReporter(VehicleReporterConfig(rate_hz=10.0 * scenario.vehicle_rate_factor,
                                                              equipped_share=0.5), seed=s)
        self.weather = WeatherService(WeatherServiceConfig(rate_hz=1.0))
        signers = {n: Signer.from_seed(n, f"demo/{s}/{n}") for n in ("rsu1", "vehicles", "weather")}
        signers["flood"] = Signer.from_seed("flood", "rogue")
        self.side = PublisherSide(signers, ChannelModel(ChannelConfig.its_g5(), seed=s), bus)
        self._truth_rng = link_generator(s, "truth/vehicles")

    def step(self, k: int) -> None:
        """Build, sign, channel and publish step ``k``."""
        sc = self.scenario
        t = k * sc.dt_s
        ego_x = sc.speed_mps * t
        lane_mu = {f"e{i}_0": true_mu(f"e{i}_0", t) for i in range(4)}
        noise = self._truth_rng.normal(0.0, 0.1, size=sc.n_vehicles)  # SUMO device.friction stdDev 0.1
        vehicles = []
        for i in range(sc.n_vehicles):
            x = ego_x + 40.0 + 25.0 * i
            vehicles.append(VehicleObservation(f"veh{i}", x, 0.0, lane_of(x), true_mu(lane_of(x), t) + noise[i], x))
        out = [*self.rsu.due(t, lane_mu, SurfaceState.WET if t >= 1.0 else SurfaceState.DRY),
               *self.vehicles.due(t, vehicles), *self.weather.due(t, weather_at(t))]
        side = self.side
        if sc.burst_step == k and sc.burst_size:
            # Pre-signed once: signing 1e5 messages would test pynacl, not the bus.
            data = side.signers["flood"].sign(MessageKind.FRICTION, b"\x90", t)
            for _ in range(sc.burst_size):
                side.bus.publish("flood", t, data)
        side.step(k, t, out, (ego_x, 0.0))


class DemoEgo:
    """The ego side: bus -> verifier -> world model; keeps the per-step received log."""

    def __init__(self, scenario: DemoScenario, bus: BusSubscriber) -> None:
        self.scenario = scenario
        verifier = Verifier(trust_list(scenario), distance_to_road=lambda x, y: abs(y))
        world = WorldModel(lambda x, y: x if abs(y) < 20.0 else None)
        self.side = EgoSide(bus, verifier, world)
        self.log: list[bytes] = []
        self.estimates: list[float | None] = []

    def step(self, k: int) -> None:
        """Receive step ``k``; append its deliveries to :attr:`log` and the friction ahead to :attr:`estimates`."""
        sc = self.scenario
        t = k * sc.dt_s
        report = self.side.step(k, t)
        self.log.append(ENCODER.encode((k, report.deliveries)))
        est = self.side.world.friction_ahead(sc.speed_mps * t, PREVIEW_M, t)
        self.estimates.append(None if est is None else est.mu)


@dataclass(frozen=True)
class DemoResult:
    """Per-step received log, its SHA-256, the verifier counts and the friction-ahead trace."""

    log: tuple[bytes, ...]
    digest: str
    counts: dict[str, int]
    estimates: tuple[float | None, ...]
    publisher_dropped: dict[str, int]


def _result(ego: DemoEgo, dropped: dict[str, int]) -> DemoResult:
    digest = hashlib.sha256(b"".join(ego.log)).hexdigest()
    return DemoResult(tuple(ego.log), digest, ego.side.verifier.counts, tuple(ego.estimates), dropped)


def run_embedded(scenario: DemoScenario) -> DemoResult:
    """Both sides in this process, in one Zenoh session."""
    with EmbeddedBus(scenario.bus, SOURCES) as bus:
        pub, ego = DemoPublisher(scenario, bus.publisher), DemoEgo(scenario, bus.subscriber)
        for k in range(scenario.steps):
            pub.step(k)
            ego.step(k)
        return _result(ego, dict(bus.publisher.dropped))


def run_split(scenario: DemoScenario, timeout_s: float = 60.0) -> DemoResult:
    """Ego side here, publisher side in a child process connecting over TCP on 127.0.0.1."""
    session, endpoint = open_listener()
    try:
        sub = BusSubscriber(session, scenario.bus)
        cmd = [sys.executable, str(Path(__file__).resolve()), "publisher", "--connect", endpoint,
               "--scenario", scenario.model_dump_json()]
        child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            sub.wait_ready()
            ego = DemoEgo(scenario, sub)
            for k in range(scenario.steps):
                ego.step(k)
            out, err = child.communicate(timeout=timeout_s)
        except BaseException as exc:
            child.kill()
            _, err = child.communicate()
            if isinstance(exc, V2XError):
                raise V2XError(f"{exc}; publisher stderr: {err.strip()[-2000:]}") from exc
            raise
        if child.returncode != 0:
            raise V2XError(f"split publisher exited with {child.returncode}: {err.strip()[-2000:]}")
        sub.close()
        return _result(ego, _parse_dropped(out))
    finally:
        session.close()


def _parse_dropped(stdout: str) -> dict[str, int]:
    for line in stdout.splitlines():
        if line.startswith("dropped "):
            return {str(k): int(v) for k, v in json.loads(line[len("dropped "):]).items()}
    return {}


def run_publisher_process(endpoint: str, scenario: DemoScenario) -> dict[str, int]:
    """Child role: connect, wait for the ego side, publish every step, wait for the last ack."""
    session = open_session(connect=[endpoint])
    try:
        bus = BusPublisher(session, scenario.bus, SOURCES)
        bus.wait_ready()
        pub = DemoPublisher(scenario, bus)
        for k in range(scenario.steps):
            pub.step(k)
        bus.flush()
        dropped = dict(bus.dropped)
        bus.close()
        return dropped
    finally:
        session.close()


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python benchmarks/v2x_split_demo.py")
    sub = parser.add_subparsers(dest="role", required=True)
    p = sub.add_parser("publisher")
    p.add_argument("--connect", required=True)
    p.add_argument("--scenario", required=True)
    c = sub.add_parser("compare")
    c.add_argument("--seed", type=int, default=7)
    c.add_argument("--steps", type=int, default=200)
    args = parser.parse_args(argv)
    try:
        if args.role == "publisher":
            dropped = run_publisher_process(args.connect, DemoScenario.model_validate_json(args.scenario))
            print("dropped " + json.dumps(dropped), flush=True)
            return 0
        scenario = DemoScenario(seed=args.seed, steps=args.steps)
        emb, split = run_embedded(scenario), run_split(scenario)
        print(f"embedded {emb.digest}\nsplit    {split.digest}\nidentical {emb.log == split.log}")
        print(f"verifier {emb.counts}")
        return 0 if emb.log == split.log else 1
    except V2XError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
