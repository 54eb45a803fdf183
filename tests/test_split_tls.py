"""Split mode's authenticated bus: mutual TLS with the run's CA and access control by certificate role.

Every test opens real Zenoh sessions: a world-like session listening on ``tls/`` with the world's
certificate, an ego-like one connected with the ego's, and a second, rogue session. "Does not
arrive" is shown against an allowed put the same rogue sends right after (one link keeps their
order), so a test never passes because it looked too early.
"""

from __future__ import annotations

import stat
import time
from pathlib import Path

import pytest
import zenoh

from cosim.cli import main
from cosim.split import open_split_session
from cosim.v2x_tls import EGO_CN, WORLD_CN, make_tls_files
from v2x.sessions import free_tcp_endpoint, open_session, session_config

ROOT = Path(__file__).resolve().parents[1]
WET = str(ROOT / "scenarios/wet_curve.yaml")


class Seen:
    """Keys of the samples a session's subscriber on ``cosim/r/**`` got, from Zenoh's thread."""

    def __init__(self, session) -> None:
        self.keys: list[str] = []
        self.sub = session.declare_subscriber("cosim/r/**", lambda s: self.keys.append(str(s.key_expr)))

    def wait_for(self, key: str, timeout_s: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while key not in self.keys and time.monotonic() < deadline:
            time.sleep(0.005)
        return key in self.keys


@pytest.fixture
def pair(tmp_path):
    """A world session listening on tls/ and an ego session connected to it; yields (files, endpoint, world, ego)."""
    files = make_tls_files(tmp_path / "run")
    endpoint = free_tcp_endpoint(protocol="tls")
    world = open_split_session(listen=[endpoint], tls=files["world"])
    ego = open_split_session(connect=[endpoint], tls=files["ego"])
    try:
        yield files, endpoint, world, ego
    finally:
        ego.close()
        world.close()


def rogue_session(endpoint: str, tls, mode: str = "peer"):
    """A rogue on the run's own transport settings (low latency, as `open_split_session`); the other rogues
    below use Zenoh's defaults."""
    config = session_config(connect=[endpoint], tls=tls, low_latency=True)
    config.insert_json5("mode", f'"{mode}"')
    return zenoh.open(config)


def test_keys_writes_owner_only_certificates_of_one_ca_per_role(tmp_path, capsys):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    out, tls = tmp_path / "keys.json", tmp_path / "tls"
    assert main(["keys", WET, str(out), "--tls", str(tls), "--host", "world.example", "--host", "10.0.0.2"]) == 0
    names = sorted(p.name for p in tls.iterdir())
    assert names == ["ca.pem", "ego.key", "ego.pem", "world.key", "world.pem"]
    assert all(stat.S_IMODE((tls / n).stat().st_mode) == 0o600 for n in names)
    ca = x509.load_pem_x509_certificate((tls / "ca.pem").read_bytes())
    for role, cn in (("world", WORLD_CN), ("ego", EGO_CN)):
        cert = x509.load_pem_x509_certificate((tls / f"{role}.pem").read_bytes())
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == cn
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert "world.example" in san.get_values_for_type(x509.DNSName)
    out.unlink()
    assert main(["keys", WET, str(out), "--tls", str(tls)]) == 2  # certificates are never replaced by accident
    assert "holds certificates" in capsys.readouterr().err


def test_the_ego_and_world_sessions_talk_over_mutual_tls(pair):
    _, _, world, ego = pair
    at_world, at_ego = Seen(world), Seen(ego)
    time.sleep(0.2)  # the subscriptions cross the link
    world.put("cosim/r/road", b"frame")
    ego.put("cosim/r/ego", b"state")
    assert at_ego.wait_for("cosim/r/road") and at_world.wait_for("cosim/r/ego")


@pytest.mark.parametrize("who", ["no certificate, plain tcp", "no certificate, tls", "another CA's ego certificate"])
def test_a_peer_without_a_certificate_of_the_runs_ca_cannot_connect_or_publish(pair, tmp_path, who):
    files, endpoint, world, ego = pair
    at_world, at_ego = Seen(world), Seen(ego)
    if who == "no certificate, plain tcp":
        rogue = open_session(connect=[endpoint.replace("tls/", "tcp/")])
    elif who == "no certificate, tls":  # trusts the run's CA, presents nothing
        config = session_config(connect=[endpoint])
        config.insert_json5("transport/link/tls/root_ca_certificate", f'"{files["ego"].ca}"')
        rogue = zenoh.open(config)
    else:
        rogue = open_session(connect=[endpoint], tls=make_tls_files(tmp_path / "other")["ego"])
    try:
        time.sleep(0.5)
        assert list(rogue.info.peers_zid()) == [] and len(list(world.info.peers_zid())) == 1  # the ego only
        for key in ("cosim/r/road", "cosim/r/ego", "cosim/r/v2x/step"):
            rogue.put(key, b"rogue")
        ego.put("cosim/r/ego", b"state")  # the control: the link itself works
        assert at_world.wait_for("cosim/r/ego")
        time.sleep(0.3)
        assert at_world.keys == ["cosim/r/ego"] and at_ego.keys == ["cosim/r/ego"]  # the ego's own put only
    finally:
        rogue.close()
    with pytest.raises(zenoh.ZError):  # as a client it has nowhere to go: the open itself fails
        rogue_session(endpoint, make_tls_files(tmp_path / "other2")["world"], mode="client")


@pytest.mark.parametrize("mode", ["peer", "client"])
def test_a_peer_with_the_egos_certificate_cannot_put_world_keys(pair, mode):
    files, endpoint, world, ego = pair
    at_world, at_ego = Seen(world), Seen(ego)
    rogue = rogue_session(endpoint, files["ego"], mode)
    try:
        time.sleep(0.5)
        assert len(list(rogue.info.peers_zid()) + list(rogue.info.routers_zid())) == 1  # it is connected ...
        for key in ("cosim/r/road", "cosim/r/v2x/step", "cosim/r/v2x/denm/rsu_curve"):
            rogue.put(key, b"forged")
        rogue.put("cosim/r/ego", b"allowed")  # ... and may say what the ego may say
        assert at_world.wait_for("cosim/r/ego")
        time.sleep(0.3)
        assert at_world.keys == ["cosim/r/ego"] and at_ego.keys == []  # none of its world keys, anywhere
    finally:
        rogue.close()


def test_a_peer_with_the_worlds_certificate_cannot_put_ego_keys(pair):
    files, endpoint, world, ego = pair
    at_world = Seen(world)
    rogue = rogue_session(endpoint, files["world"], "client")
    try:
        time.sleep(0.5)
        rogue.put("cosim/r/ego", b"forged state")
        rogue.put("cosim/r/ack", b"forged ack")
        rogue.put("cosim/r/road", b"allowed")  # the world's own key: it reaches the world's subscriber
        assert at_world.wait_for("cosim/r/road")
        time.sleep(0.3)
        assert at_world.keys == ["cosim/r/road"]
    finally:
        rogue.close()
