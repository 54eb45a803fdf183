"""Split mode: the SUMO/V2X side and the ego side as two processes (or hosts) over Zenoh TLS.

World side (`serve_world`, `cosim world`): owns SUMO and the V2X sources. Per step k
it applies the ego's state x_k (write-back), steps SUMO, publishes the V2X frames on
the bus and the road frame (t, s, kappa, mu, the curvature preview, ..., and the V2X
step's lockstep marker) on `cosim/<run>/road`. Ego side (`RemoteRoad` in the engine
loop of `cosim run --connect`): takes road frame k, runs scheduler, controller and
plant, publishes x_{k+1} on `cosim/<run>/ego`. Every number crosses as a MessagePack
float64, the V2X bus is in lockstep and both sides run the same code with the same
seeds, so the trace is byte-identical to the embedded run's.

The link is mutual TLS (`cosim.v2x_tls`: a CA of the run's, a certificate per role) and both
sessions enforce Zenoh access control (`split_access_control`): a peer without a certificate of
the run's CA cannot connect; one with the ego's certificate cannot put world keys, one with the
world's cannot put ego keys. What a holder of a valid certificate can still do to the lockstep
is detected: road frames and ego states carry their step and a wrong one ends the episode, and
the ego side counts the V2X step markers it receives against those it expects
(`v2x_markers_*` trace columns, ``markers`` in metrics.json; a difference is the episode's error).

Every put between the processes costs ~25-100 µs here, so a step has as few as the lockstep
allows: the V2X marker rides on the road frame, and the bus's ack flow control is off (the
world waits for each ego state anyway, so it is never more than one step ahead).
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Self

import msgspec
import numpy as np

from controllers.kinds import CONTROLLERS
from cosim.errors import CosimError
from cosim.render_log import MAX_STEPS as MAX_RENDER_STEPS
from cosim.render_log import MU_EVERY, RenderLog
from cosim.road import RoadLifetime, RoadSample
from cosim.roads import build_road
from cosim.scenario import EpisodeSpec, Scenario
from cosim.v2x_link import WorldSideV2X
from cosim.v2x_sources import source_kinds
from v2x.bus import BusPublisher
from v2x.errors import V2XError

TIMEOUT_S = 30.0  # a live peer that says nothing for this long is stuck
PEER_POLL_S = 0.2  # how often a wait looks at the peer's liveliness
PEER_GRACE_S = 0.3  # after the peer's token is gone, what it sent before has this long to arrive


class RouteInit(msgspec.Struct, array_like=True, frozen=True):
    """The route's lanes and their shape points, so the ego side rebuilds the identical geometry."""

    shapes: list[tuple[str, str, list[tuple[float, float]], float]]


class RoadFrame(msgspec.Struct, array_like=True, frozen=True):
    step: int
    t_s: float
    s_m: float
    kappa: float
    mu_true: float
    preview: list[float]
    extra: dict[str, float]
    error: str = ""
    v2x_marker: dict[str, int] | None = None  # the V2X step's frames per source (None: V2X off)
    traffic: list[tuple[float, float, float]] = []  # the vehicles around the ego (x, y, s), for the video
    span_mu: list[float] | None = None  # the route spans' friction on the render log's snapshot steps


class EgoState(msgspec.Struct, array_like=True, frozen=True):
    step: int
    x: list[float]
    done: bool = False


def road_key(run_id: str) -> str:
    return f"cosim/{run_id}/road"


def ego_key(run_id: str) -> str:
    return f"cosim/{run_id}/ego"


def split_bus_config(bus, run_id: str):
    """The V2X bus parameters both processes use in split mode (the same on both sides, or no bus)."""
    return bus.model_copy(update={"run_id": run_id, "max_steps_ahead": None})


def route_shapes(route) -> list[tuple[str, str, list[tuple[float, float]], float]]:
    """Per-lane point slices of a built route: fed to build_route_geometry they rebuild it exactly."""
    shapes = []
    for span in route.lanes:
        a = int(np.searchsorted(route.s_m, span.s0_m))
        b = int(np.searchsorted(route.s_m, span.s1_m))
        pts = [(float(x), float(y)) for x, y in route.points_m[a : b + 1]]
        shapes.append((span.lane_id, span.edge_id, pts, float(span.sumo_length_m)))
    return shapes


def alive_key(run_id: str, side: str) -> str:
    return f"cosim/{run_id}/alive/{side}"


# What each role puts (run ids are one key chunk). The V2X frames and markers are the world's; acks the ego's.
ROLE_KEYS = {
    "world": {"put": ["cosim/*/road", "cosim/*/v2x/**"], "liveliness_token": ["cosim/*/alive/world"]},
    "ego": {"put": ["cosim/*/ego", "cosim/*/ack"], "liveliness_token": ["cosim/*/alive/ego"]},
}


def split_access_control() -> dict:
    """Zenoh ``access_control`` for both split-mode sessions: deny by default; per peer role, by its certificate.

    A session applies it to every remote peer: it takes from a peer (ingress) only the puts and
    liveliness tokens of that peer's role, and sends it (egress) only those of the other role,
    its own. Subscriptions and liveliness queries are allowed both ways on ``cosim/**``.
    """
    from cosim.v2x_tls import ROLES

    rules, policies = [], []
    declares = {"id": "declares", "permission": "allow", "flows": ["ingress", "egress"], "key_exprs": ["cosim/**"],
                "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]}
    rules.append(declares)
    for role, other in (("world", "ego"), ("ego", "world")):
        mine = []
        for flow, owner in (("ingress", role), ("egress", other)):
            for message, keys in ROLE_KEYS[owner].items():
                rule_id = f"{role}-{flow}-{message}"
                rules.append({"id": rule_id, "permission": "allow", "flows": [flow], "messages": [message],
                              "key_exprs": keys})
                mine.append(rule_id)
        policies.append({"rules": [*mine, "declares"], "subjects": [role]})
    subjects = [{"id": role, "cert_common_names": [cn]} for role, cn in ROLES.items()]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def open_split_session(listen: list[str] | None = None, connect: list[str] | None = None, tls=None):
    """A split-mode Zenoh session: mutual TLS with ``tls`` (:class:`v2x.sessions.TlsFiles`) and the roles' access
    control; ``tls=None``: plain TCP (``--insecure``), no authentication.

    Low-latency transport on both ends (`v2x.sessions.session_config`).
    """
    from v2x.sessions import open_session

    return open_session(listen or [], connect or [], tls=tls,
                        access_control=split_access_control() if tls is not None else None, low_latency=True)


def check_endpoint(option: str, endpoint: str, tls_dir, insecure: bool) -> None:
    """A split endpoint must be ``tls/`` with certificates, or ``tcp/`` when the user said --insecure."""
    proto = endpoint.split("/", 1)[0] if "/" in endpoint else ""
    if proto == "tls" and tls_dir is None:
        raise CosimError(f"{option} {endpoint}: a tls/ endpoint needs --tls DIR (the certificates of "
                         "`cosim keys SCENARIO FILE --tls DIR`)")
    if proto == "tcp" and not insecure:
        raise CosimError(f"{option} {endpoint}: plain TCP lets any process on the network join the run; use a tls/ "
                         "endpoint with --tls DIR, or say --insecure")
    if proto == "tls" and insecure:
        raise CosimError(f"{option} {endpoint}: --insecure is for tcp/ endpoints only")
    if proto not in ("tls", "tcp"):
        raise CosimError(f"{option} {endpoint!r}: expected tls/HOST:PORT (or tcp/HOST:PORT with --insecure)")


class _Channel:
    """One Zenoh publisher and one inbox (read on this thread, see :mod:`v2x.inbox`), with readiness waits.

    Each side holds a Zenoh liveliness token for the episode and watches the other's: when the peer
    process dies (even by kill -9) its session's link drops and Zenoh withdraws the token within
    milliseconds, so a wait for the peer ends with the cause in about `PEER_GRACE_S`, not at the
    `TIMEOUT_S` that only a live but silent peer reaches.
    """

    def __init__(self, session, pub_key: str, sub_key: str, decoder: msgspec.msgpack.Decoder,
                 me: str, peer: str) -> None:
        import zenoh

        from v2x.inbox import Inbox

        self._decoder, self.peer = decoder, peer
        # express: a per-step control message, sent at once rather than batched (latency, not throughput)
        self.pub = session.declare_publisher(pub_key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        self._inbox = Inbox(session, sub_key, sub_key, capacity=64)  # the peers are at most a step apart
        self._seen_peer = self._peer_gone = False
        self._token = session.liveliness().declare_token(me)
        self._watch = session.liveliness().declare_subscriber(peer, self._on_liveliness, history=True)

    def _on_liveliness(self, sample) -> None:  # Zenoh's thread: two flags, nothing else
        import zenoh

        if sample.kind == zenoh.SampleKind.PUT:
            self._seen_peer = True
        elif self._seen_peer:
            self._peer_gone = True

    def wait_matched(self, what: str, timeout_s: float | None = TIMEOUT_S) -> None:
        """Until the other side subscribes to this publisher; ``timeout_s=None``: for as long as it takes."""
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        while not getattr(self.pub.matching_status, "matching", False):
            if self._peer_gone:
                raise CosimError(f"split: the other process is gone (its liveliness token {self.peer} was "
                                 f"withdrawn) while waiting for a peer for {what}")
            if time.monotonic() > deadline:
                raise CosimError(f"split: no peer for {what} after {timeout_s:.0f} s (is the other side up at "
                                 "this endpoint, with certificates of the same CA?)")
            time.sleep(0.001)

    def next(self, what: str) -> bytes:
        deadline = time.monotonic() + TIMEOUT_S
        gone_since = None
        while True:
            item = self._inbox.wait(min(deadline, time.monotonic() + PEER_POLL_S))
            if item is not None:
                return item[1]
            now = time.monotonic()
            if self._peer_gone:  # what it sent before it died is read first
                gone_since = now if gone_since is None else gone_since
                if now - gone_since >= PEER_GRACE_S:
                    raise CosimError(f"split: the other process is gone (its liveliness token {self.peer} was "
                                     f"withdrawn) while waiting for {what}")
            if now >= deadline:
                raise CosimError(f"split: no {what} from the other side after {TIMEOUT_S:.0f} s")

    def get(self, what: str):
        data = self.next(what)
        try:
            return self._decoder.decode(data)
        except msgspec.MsgspecError as exc:
            raise CosimError(f"split: undecodable {what}: {exc}") from None

    def close(self) -> None:
        self._watch.undeclare()
        self._token.undeclare()
        self.pub.undeclare()
        self._inbox.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


ENCODER = msgspec.msgpack.Encoder()


def render_data(road, k: int) -> tuple[list[tuple[float, float, float]], list[float] | None]:
    """What the ego side's render log needs of step k, from the world's (the same side file as embedded)."""
    log = getattr(road, "render_log", None)
    if log is None or not log.traffic or k >= MAX_RENDER_STEPS:
        return [], None
    traffic = [(float(v.x_m), float(v.y_m), float(v.s_m)) for v in log.traffic[-1]]
    return traffic, ([float(m) for m in log.mu[-1]] if k % MU_EVERY == 0 and log.mu else None)


def serve_episode(scenario: Scenario, spec: EpisodeSpec, session, wait_s: float | None = TIMEOUT_S) -> None:
    """The world side of one episode: SUMO, V2X sources and the road frames, in lockstep with the ego.

    ``wait_s``: how long to wait for the ego to come (None: for as long as it takes).
    """
    run_id = scenario.run_id(spec)
    cfg = scenario.v2x
    n_preview = CONTROLLERS[scenario.controller.kind].preview(scenario.controller)
    with contextlib.ExitStack() as stack:
        chan = stack.enter_context(_Channel(session, road_key(run_id), ego_key(run_id),
                                            msgspec.msgpack.Decoder(EgoState), alive_key(run_id, "world"),
                                            alive_key(run_id, "ego")))

        def fail(k: int, exc: CosimError) -> None:
            chan.pub.put(ENCODER.encode(RoadFrame(k, 0.0, 0.0, 0.0, 0.0, [], {}, str(exc))))

        chan.wait_matched("the road frames", wait_s)
        world_side = None
        try:
            road = stack.enter_context(build_road(scenario, spec))
            if cfg.enabled:  # the frames are flushed by the express road frame
                publisher = stack.enter_context(BusPublisher(session, split_bus_config(cfg.bus, run_id),
                                                             source_kinds(cfg), express=False, send_marker=False))
                try:
                    publisher.wait_ready()
                except V2XError as exc:
                    raise CosimError(f"v2x: the bus did not come up: {exc}") from None
                from cosim.v2x_keys import Keyring, require_key_file

                world_side = WorldSideV2X(cfg, road.route_geometry(), road.lane_frictions(), scenario.road.weather,
                                          spec.seed, publisher, Keyring.load(require_key_file(cfg), cfg).signers(cfg))
                road.add_step_listener(world_side.step)
        except CosimError as exc:
            return fail(-1, exc)
        chan.pub.put(ENCODER.encode(RouteInit(route_shapes(road.route_geometry()))))
        for k in range(scenario.n_steps):
            if k > 0:
                state = chan.get("ego state")
                if state.done:
                    return
                if state.step != k:  # a second ego-side sender (or a lost state) would shift the lockstep
                    return fail(k, CosimError(f"split: expected ego state {k}, got {state.step} (a second "
                                              "ego-side sender on the run's keys?)"))
                road.write_back(np.asarray(state.x))
            try:
                sample = road.advance(k)
                preview = road.preview(sample.s_m, n_preview)
            except CosimError as exc:
                return fail(k, exc)
            marker = world_side.last_counts if world_side is not None else None
            traffic, span_mu = render_data(road, k)
            chan.pub.put(ENCODER.encode(RoadFrame(k, sample.t_s, sample.s_m, sample.kappa, sample.mu_true,
                                                  np.asarray(preview, dtype=float).tolist(), dict(sample.extra),
                                                  v2x_marker=marker, traffic=traffic, span_mu=span_mu)))
        chan.get("final ego state")


class RemoteRoad(RoadLifetime):
    """The ego side's road: frames from the world process instead of a local SUMO."""

    def __init__(self, session, run_id: str, on_marker=None) -> None:
        """``on_marker(step, counts)`` gets each road frame's V2X marker (``BusSubscriber.add_marker``)."""
        self._on_marker = on_marker
        self._decoder_init = msgspec.msgpack.Decoder(RouteInit)
        self._decoder_frame = msgspec.msgpack.Decoder(RoadFrame)
        self._chan = _Channel(session, ego_key(run_id), road_key(run_id), msgspec.msgpack.Decoder(),
                              alive_key(run_id, "ego"), alive_key(run_id, "world"))
        self._frame: RoadFrame | None = None
        self.route = None
        self._k = 0
        self.render_log = RenderLog()  # filled from the road frames: the world process records it

    def start(self) -> None:
        from cosim.sumo.geometry import build_route_geometry

        self._chan.wait_matched("the ego states")
        data = self._chan.next("route")
        try:
            init = self._decoder_init.decode(data)
        except msgspec.MsgspecError:
            frame = self._decoder_frame.decode(data)
            raise CosimError(frame.error or "split: the world side failed to start") from None
        self.route = build_route_geometry(init.shapes)

    def advance(self, k: int) -> RoadSample:
        frame = self._decoder_frame.decode(self._chan.next(f"road frame {k}"))
        if frame.error:
            raise CosimError(frame.error)
        if frame.step != k:
            raise CosimError(f"split: expected road frame {k}, got {frame.step} (a second world-side sender on the "
                             "run's keys?)")
        if (frame.v2x_marker is None) != (self._on_marker is None):
            raise CosimError("split: the world and ego processes disagree on v2x.enabled")
        if self._on_marker is not None:
            self._on_marker(k, frame.v2x_marker)
        self.render_log.add(k, frame.traffic, frame.span_mu)
        self._frame, self._k = frame, k
        return RoadSample(t_s=frame.t_s, s_m=frame.s_m, kappa=frame.kappa, mu_true=frame.mu_true,
                          extra=dict(frame.extra))

    def preview(self, s_m: float, n: int) -> np.ndarray:
        return np.asarray(self._frame.preview[:n])

    def write_back(self, x: np.ndarray) -> None:
        self._chan.pub.put(ENCODER.encode(EgoState(self._k + 1, np.asarray(x, dtype=float).tolist())))

    def close(self) -> None:
        try:
            self._chan.pub.put(ENCODER.encode(EgoState(self._k + 1, [], done=True)))
        finally:
            self._chan.close()

    def route_geometry(self):
        return self.route

    def route_xy(self) -> np.ndarray | None:
        return None if self.route is None else np.asarray(self.route.points_m)


def serve_world(scenario: Scenario, listen: str, tls=None, wait_s: float | None = None) -> int:
    """`cosim world`: serve every episode of the scenario, in order, to one ego process.

    ``tls``: the world's :class:`v2x.sessions.TlsFiles` (None: plain TCP, ``--insecure``). ``wait_s``: how
    long each episode waits for the ego (None: until it comes). Says on stdout when it listens and
    when an episode is served.
    """
    try:
        session = open_split_session(listen=[listen], tls=tls)
    except V2XError as exc:
        raise CosimError(f"--listen {listen}: {exc}") from None
    episodes = scenario.episodes()
    until = "until it comes (Ctrl-C to stop)" if wait_s is None else f"for {wait_s:g} s"
    n = f"{len(episodes)} episode" + ("s" if len(episodes) != 1 else "")
    print(f"cosim world: {scenario.name}, {n}, listening on {listen}; waiting for the ego (`cosim run --connect`) "
          f"{until}", flush=True)
    try:
        for spec in episodes:
            serve_episode(scenario, spec, session, wait_s)
            print(f"cosim world: episode {spec.index} served", flush=True)
    finally:
        session.close()
    return 0


def spawn_world(scenario_path: str, overrides: list[str], tls_dir: Path,
                cpu: int | None = None) -> tuple[subprocess.Popen, str]:
    """Start `cosim world` for this scenario on a free loopback ``tls/`` port; returns the process and its endpoint.

    ``tls_dir``: the run's certificates (`cosim.v2x_tls.make_tls_files`); the world uses its own, the
    caller connects with the ego's. ``cpu``: run the world process on that CPU only (see
    :func:`v2x.affinity.one_core`).
    """
    from v2x.sessions import free_tcp_endpoint

    endpoint = free_tcp_endpoint(protocol="tls")
    cmd = [sys.executable, "-m", "cosim.cli", "world", str(Path(scenario_path)), "--listen", endpoint,
           "--tls", str(tls_dir), "--wait-s", f"{TIMEOUT_S:g}"]  # its ego is this process: it comes at once
    for item in overrides:
        cmd += ["--set", item]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if cpu is not None:  # before its interpreter starts any thread: they all inherit it
        os.sched_setaffinity(proc.pid, {cpu})
    return proc, endpoint
