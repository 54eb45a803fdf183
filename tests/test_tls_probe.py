"""`cosim run --connect` checks the world's certificate first: a mismatch is one line at once, not 30 s of silence.

Every world here is a real Zenoh session listening on ``tls/`` with certificates of `cosim keys`.
127.0.0.2 is a loopback address no certificate names unless asked (they name localhost, 127.0.0.1
and ::1), so connecting there is connecting to a host the certificate does not cover.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.split import open_split_session
from cosim.tls_probe import check_world_certificate, endpoint_host_port
from cosim.v2x_tls import make_tls_files
from v2x.sessions import free_tcp_endpoint

ROOT = Path(__file__).resolve().parents[1]
WET = str(ROOT / "scenarios/wet_curve.yaml")


def world_at(host: str, files) -> tuple[object, str]:
    """A world-role session listening on a free tls/ port of ``host``."""
    endpoint = free_tcp_endpoint(host=host, protocol="tls")
    return open_split_session(listen=[endpoint], tls=files["world"]), endpoint


def test_endpoints_split_into_host_and_port():
    assert endpoint_host_port("tls/10.0.0.2:7447") == ("10.0.0.2", 7447)
    assert endpoint_host_port("tls/[::1]:7447") == ("::1", 7447)
    assert endpoint_host_port("tls/world.example:1") == ("world.example", 1)
    for bad in ("tls/10.0.0.2", "tls/:7447", "tls/10.0.0.2:99999", "tls/10.0.0.2:0", "tls/h:-1"):
        with pytest.raises(CosimError, match="expected tls/HOST:PORT"):
            endpoint_host_port(bad)


def test_a_world_whose_certificate_names_the_host_takes_the_ego(tmp_path):
    files = make_tls_files(tmp_path / "tls", hosts=["127.0.0.2"])
    world, endpoint = world_at("127.0.0.2", files)
    try:
        check_world_certificate(endpoint, files["ego"])  # no error
        ego = open_split_session(connect=[endpoint], tls=files["ego"])  # and Zenoh links after the probe
        try:
            deadline = time.monotonic() + 5.0
            while not list(ego.info.peers_zid()) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert list(ego.info.peers_zid()), "the ego never linked to the world after the probe"
        finally:
            ego.close()
    finally:
        world.close()


def test_a_certificate_that_does_not_name_the_host_is_one_line_naming_the_fix(tmp_path):
    files = make_tls_files(tmp_path / "tls")  # loopback names only
    world, endpoint = world_at("127.0.0.2", files)
    try:
        with pytest.raises(CosimError) as err:
            check_world_certificate(endpoint, files["ego"])
    finally:
        world.close()
    text = str(err.value)
    assert "does not name 127.0.0.2" in text and "--host 127.0.0.2" in text, text
    assert "localhost" in text and "127.0.0.1" in text  # what it does name


def test_a_world_of_another_ca_is_named_as_such(tmp_path):
    theirs, ours = make_tls_files(tmp_path / "theirs"), make_tls_files(tmp_path / "ours")
    world, endpoint = world_at("127.0.0.1", theirs)
    try:
        with pytest.raises(CosimError, match="not signed by this ego's CA"):
            check_world_certificate(endpoint, ours["ego"])
    finally:
        world.close()


def test_an_expired_world_certificate_is_named_as_such(tmp_path):
    files = make_tls_files(tmp_path / "tls", days=2e-5)  # 1.7 s (and 5 min back, for clock skew)
    world, endpoint = world_at("127.0.0.1", files)
    try:
        time.sleep(2.0)
        with pytest.raises(CosimError, match=r"the world's certificate \(or its CA\) has expired; .*--days N"):
            check_world_certificate(endpoint, files["ego"])
    finally:
        world.close()


def test_a_world_that_refuses_the_egos_certificate_says_so(tmp_path):
    world_files, other = make_tls_files(tmp_path / "world"), make_tls_files(tmp_path / "other")
    mixed = tmp_path / "mixed"  # the world's CA, but an ego certificate another CA signed
    mixed.mkdir()
    shutil.copy(world_files["ego"].ca, mixed / "ca.pem")
    for name in ("ego.pem", "ego.key"):
        shutil.copy(other["ego"].cert.parent / name, mixed / name)
    from cosim.v2x_tls import role_files

    world, endpoint = world_at("127.0.0.1", world_files)
    try:
        with pytest.raises(CosimError, match="the world refused the ego's certificate"):
            check_world_certificate(endpoint, role_files(mixed, "ego"))
    finally:
        world.close()


def test_an_ipv6_address_zenohs_tls_link_cannot_reach_is_refused_with_what_works(tmp_path):
    files = make_tls_files(tmp_path / "tls")  # its certificates name ::1, but Zenoh reads "[::1]" as a DNS name
    with pytest.raises(CosimError, match="cannot connect to an IPv6 address; .*DNS name .* IPv4"):
        check_world_certificate("tls/[::1]:7447", files["ego"])


def test_zenohs_tls_link_still_cannot_reach_an_ipv6_address(tmp_path):
    """Why the refusal above: over IPv4 the same pair links in ~0.05 s. When a Zenoh release links here, this
    fails: then lift the refusal in `check_world_certificate`."""
    import socket

    files = make_tls_files(tmp_path / "tls")
    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
            endpoint = f"tls/[::1]:{probe.getsockname()[1]}"
    except OSError as exc:
        pytest.skip(f"no IPv6 loopback here: {exc}")
    world = open_split_session(listen=[endpoint], tls=files["world"])
    ego = open_split_session(connect=[endpoint], tls=files["ego"])
    try:
        time.sleep(3.0)  # Zenoh retries after 1 s and 2 s: both fail at once ("invalid dns name")
        assert not list(ego.info.peers_zid())
    finally:
        ego.close()
        world.close()


def test_nothing_listening_is_left_to_zenohs_wait(tmp_path):
    files = make_tls_files(tmp_path / "tls")
    check_world_certificate(free_tcp_endpoint(protocol="tls"), files["ego"])  # no error: the world may come later


def test_a_plain_tcp_world_is_not_mistaken_for_a_certificate_problem(tmp_path):
    files = make_tls_files(tmp_path / "tls")
    endpoint = free_tcp_endpoint()
    world = open_split_session(listen=[endpoint])  # --insecure world
    try:
        with pytest.raises(CosimError, match="did not answer the TLS handshake in 1 s: .*tls/ endpoint"):
            check_world_certificate("tls/" + endpoint.split("/", 1)[1], files["ego"], handshake_s=1.0)
    finally:
        world.close()


def test_cosim_run_connect_to_a_wrongly_named_world_exits_2_at_once(tmp_path, capsys):
    main(["keys", WET, str(tmp_path / "keys.json"), "--tls", str(tmp_path / "tls")])
    from cosim.v2x_tls import role_files

    world = open_split_session(listen=[endpoint := free_tcp_endpoint(host="127.0.0.2", protocol="tls")],
                               tls=role_files(tmp_path / "tls", "world"))
    try:
        t0 = time.monotonic()
        rc = main(["run", WET, "--connect", endpoint, "--tls", str(tmp_path / "tls"),
                   "--set", f"v2x.keys={tmp_path / 'keys.json'}", "--out", str(tmp_path / "run")])
        took = time.monotonic() - t0
    finally:
        world.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--host 127.0.0.2" in err[0], err
    assert took < 10.0  # not Zenoh's 30 s wait for a peer


@pytest.mark.parametrize("command", ["run", "world"])
def test_an_expired_certificate_of_ones_own_is_one_line_before_any_link(tmp_path, capsys, command):
    make_tls_files(tmp_path / "tls", days=2e-5)
    time.sleep(2.0)
    argv = (["run", WET, "--connect", free_tcp_endpoint(protocol="tls"), "--out", str(tmp_path / "run")]
            if command == "run" else ["world", WET, "--listen", free_tcp_endpoint(protocol="tls")])
    assert main([*argv, "--tls", str(tmp_path / "tls")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expired on" in err[0] and "--days N" in err[0], err
