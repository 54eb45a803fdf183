"""Zenoh peer sessions with explicit endpoints, and the embedded (one-process) bus.

Every session is a Zenoh peer with explicit ``listen`` / ``connect`` endpoints on loopback and
multicast scouting off, so nothing depends on discovery. ``scouting/delay=0`` avoids a ~500 ms
stall on some opens; :meth:`v2x.bus.BusPublisher.wait_ready` then covers the window in which
the peer is not connected yet.
"""

from __future__ import annotations

import os
import re
import socket
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from v2x.bus import BusConfig, BusPublisher, BusSubscriber
from v2x.errors import V2XError
from v2x.messages import MessageKind


@dataclass(frozen=True)
class TlsFiles:
    """Mutual TLS: the CA that signs every peer, and this session's own certificate and private key (PEM)."""

    ca: Path
    cert: Path
    key: Path


_RUST_SOURCE = re.compile(r"\s+at \S+\.rs:\d+\.?")


def _json(value: Any) -> str:
    return msgspec.json.encode(value).decode()


def session_config(listen: Sequence[str] = (), connect: Sequence[str] = (), tls: TlsFiles | None = None,
                   access_control: Mapping[str, Any] | None = None, low_latency: bool = False) -> zenoh.Config:
    """Zenoh peer config: explicit endpoints, multicast scouting off, no scouting delay.

    ``tls``: the ``tls/`` endpoints present ``tls.cert`` (listening and connecting alike) and
    accept only a peer whose certificate ``tls.ca`` signed (``enable_mtls``). ``access_control``:
    Zenoh's ``access_control`` section (rules, subjects, policies), as a plain mapping.
    ``low_latency``: Zenoh's low-latency unicast transport (each put written to the link by the
    putting thread, no batching task between; QoS priorities off, which it requires). Both ends
    of a link must set it.
    """
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/delay", "0")
    config.insert_json5("listen/endpoints", _json(list(listen)))
    config.insert_json5("connect/endpoints", _json(list(connect)))
    if tls is not None:
        link = {"root_ca_certificate": str(tls.ca), "enable_mtls": True,
                "listen_certificate": str(tls.cert), "listen_private_key": str(tls.key),
                "connect_certificate": str(tls.cert), "connect_private_key": str(tls.key)}
        config.insert_json5("transport/link/tls", _json(link))
    if access_control is not None:
        config.insert_json5("access_control", _json(dict(access_control)))
    if low_latency:
        config.insert_json5("transport/unicast/lowlatency", "true")
        config.insert_json5("transport/unicast/qos/enabled", "false")
    return config


# Zenoh's receive runtime on one worker thread (ZENOH_RUNTIME, read when a process opens its first session; on
# this 2-core machine its default is 2, every other runtime already has 1). A co-simulation's bus is driven in
# lockstep (split mode: two processes on one core handing each step back and forth), so a second receive worker
# only adds wake-ups; measured in benchmarks/RESULTS.md ("Step throughput").
RUNTIME = "(rx: (worker_threads: 1))"


def open_session(listen: Sequence[str] = (), connect: Sequence[str] = (), tls: TlsFiles | None = None,
                 access_control: Mapping[str, Any] | None = None, low_latency: bool = False) -> zenoh.Session:
    """Open a peer session; a :class:`V2XError` names the endpoints if Zenoh refuses.

    The process's first session starts Zenoh's runtimes with `RUNTIME`, unless the user set ZENOH_RUNTIME.
    """
    os.environ.setdefault("ZENOH_RUNTIME", RUNTIME)
    try:
        return zenoh.open(session_config(listen, connect, tls, access_control, low_latency))
    except zenoh.ZError as exc:
        why = _RUST_SOURCE.sub("", str(exc)).strip()  # Zenoh appends where in its Rust code it failed
        raise V2XError(f"cannot open Zenoh session (listen={list(listen)}, connect={list(connect)}): {why}") from None


def free_tcp_endpoint(host: str = "127.0.0.1", protocol: str = "tcp") -> str:
    """``<protocol>/<host>:<port>`` (tcp or tls) with a TCP port the OS just reported free (bind to port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        port = probe.getsockname()[1]
    return f"{protocol}/{host}:{port}"


def open_listener(attempts: int = 5) -> tuple[zenoh.Session, str]:
    """Open a listening peer session on a free loopback TCP port; returns it and its endpoint."""
    last: V2XError | None = None
    for _ in range(attempts):  # the free port can be taken between probe and listen
        endpoint = free_tcp_endpoint()
        try:
            return open_session(listen=[endpoint]), endpoint
        except V2XError as exc:
            last = exc
    raise last or V2XError("could not open a listening session")


class EmbeddedBus:
    """Both ends in one process.

    By default one peer session carries both ends, with no listener and no scouting at all: no
    other process can connect to it, let alone publish on the run's keys, and Zenoh hands each
    put to the ego side's inbox before it returns (no thread in between). ``two_sessions=True``
    (bus tests and benchmarks) makes the ego session listen on a free ``tcp/127.0.0.1`` port and
    connects a second, publisher session to it over loopback TCP instead. Both sides have completed
    :meth:`~BusPublisher.wait_ready` when the constructor returns. Use as a context manager
    or call :meth:`close`.
    """

    def __init__(self, config: BusConfig, sources: Mapping[str, MessageKind], first_step: int = 0,
                 two_sessions: bool = False, listen: bool = False, one_thread: bool = False) -> None:
        """``listen`` (bus tests only): the one session also listens on loopback, so a rogue peer can reach it.

        ``one_thread`` (the episode loop): one thread drives both ends in turn, each step's
        publishing before its wait. The publisher then cannot run ahead, so no acks flow, and the
        step's marker (the frame counts) goes to the subscriber in memory instead of over Zenoh:
        two puts and their reads less per step. The frames still cross the bus.
        """
        if one_thread and (two_sessions or listen):
            raise V2XError("EmbeddedBus: one_thread needs the one session without a listener")
        if len(sources) > config.max_sources:  # the ego's inbox is sized for max_sources (a full one blocks)
            raise V2XError(f"{len(sources)} sources on one bus; the ego side takes at most "
                           f"max_sources={config.max_sources}")
        self._sessions: list[zenoh.Session] = []
        try:
            if two_sessions or listen:
                ego_session, self.endpoint = open_listener()
            else:
                ego_session, self.endpoint = open_session(), None
            self._sessions.append(ego_session)
            if two_sessions:
                self._sessions.append(open_session(connect=[self.endpoint]))
            local = not two_sessions
            self.subscriber = BusSubscriber(ego_session, config, first_step, local=local, acks=not one_thread)
            self.publisher = BusPublisher(self._sessions[-1], config, sources, first_step, local=local,
                                          send_marker=not one_thread, flow_control=not one_thread,
                                          on_marker=self.subscriber.add_marker if one_thread else None)
            self.publisher.wait_ready()
            self.subscriber.wait_ready()
        except BaseException:
            self._close_sessions()
            raise

    def _close_sessions(self) -> None:
        for session in reversed(self._sessions):
            session.close()
        self._sessions.clear()

    def close(self) -> None:
        """Undeclare both sides and close both sessions."""
        if self._sessions:
            self.publisher.close()
            self.subscriber.close()
            self._close_sessions()

    def __enter__(self) -> EmbeddedBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
