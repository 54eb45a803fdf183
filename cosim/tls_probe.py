"""Before `cosim run --connect` opens its Zenoh session: will the world at that endpoint take this ego?

Zenoh retries a link whose TLS handshake fails and does not say why. So if the world's certificate
does not name the host, comes from another CA, or refuses the ego's certificate, all the user sees
is "no peer after 30 s". :func:`check_world_certificate` does one TLS handshake of its own, with the
ego's certificate and the same checks Zenoh makes: the CA, the name (Zenoh's
``verify_name_on_connect``), and the world's verdict on the ego's certificate. On a definite
mismatch it stops at once with the fix.

:func:`check_own_certificates` checks this side's CA and certificate dates before anything is opened
(`cosim world` and `cosim run --connect` both call it).

Nothing listening yet is not an error: the world may start after the ego, and Zenoh keeps trying
(the 30 s wait then tells). A world that accepts the probe sees one TLS connection that closes
before Zenoh's own handshake; the run's bytes do not change (`tests/test_split_two_hosts.py`).
"""

from __future__ import annotations

import socket
import ssl

from cosim.errors import CosimError
from v2x.sessions import TlsFiles

_NAME_MISMATCH = (62, 64)  # OpenSSL's X509_V_ERR_HOSTNAME_MISMATCH, X509_V_ERR_IP_ADDRESS_MISMATCH
_OUT_OF_DATE = (9, 10)  # X509_V_ERR_CERT_NOT_YET_VALID, X509_V_ERR_CERT_HAS_EXPIRED (the certificate or its CA)


def endpoint_host_port(endpoint: str) -> tuple[str, int]:
    """``tls/HOST:PORT`` (IPv6 in brackets) -> (host, port)."""
    address = endpoint.split("/", 1)[1] if "/" in endpoint else endpoint
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CosimError(f"--connect {endpoint!r}: expected tls/HOST:PORT, PORT in 1-65535")
    return host.strip("[]"), int(port)


def _certificate_names(host: str, port: int, timeout_s: float) -> list[str]:
    """The DNS names and IP addresses the certificate at host:port names (read without verifying it)."""
    from cryptography import x509

    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as raw, \
                ctx.wrap_socket(raw, server_hostname=host) as tls:
            der = tls.getpeercert(binary_form=True)
    except (OSError, ssl.SSLError):
        return []
    if der is None:
        return []
    try:
        san = x509.load_der_x509_certificate(der).extensions.get_extension_for_class(x509.SubjectAlternativeName)
    except x509.ExtensionNotFound:
        return []
    return [str(v) for v in san.value.get_values_for_type(x509.DNSName)] + \
        [str(v) for v in san.value.get_values_for_type(x509.IPAddress)]


def check_own_certificates(tls: TlsFiles, role: str) -> None:
    """Raise :class:`CosimError` if this side's CA or certificate is out of date (the peer would refuse it)."""
    import datetime as dt

    from cryptography import x509

    now = dt.datetime.now(dt.UTC)
    for what, path in (("CA", tls.ca), (f"{role}'s certificate", tls.cert)):
        try:
            cert = x509.load_pem_x509_certificate(path.read_bytes())
        except (OSError, ValueError) as exc:
            raise CosimError(f"--tls: {path} is not a PEM certificate ({exc})") from None
        start, end = cert.not_valid_before_utc, cert.not_valid_after_utc
        if not start <= now <= end:
            state = f"expired on {end:%Y-%m-%d %H:%M} UTC" if now > end else \
                f"is valid only from {start:%Y-%m-%d %H:%M} UTC"
            raise CosimError(f"--tls: the {what} ({path}) {state}; make new certificates for both hosts with "
                             "`cosim keys SCENARIO FILE --tls DIR [--days N]` (and check this host's clock)")


def check_world_certificate(endpoint: str, tls: TlsFiles, timeout_s: float = 2.0, handshake_s: float = 5.0,
                            alert_wait_s: float = 0.3) -> None:
    """Raise :class:`CosimError` if the world at ``endpoint`` (``tls/HOST:PORT``) would not take this ego.

    ``tls``: the ego's files. Returns quietly if the world takes the ego, and also if nothing accepts
    a connection at the endpoint within ``timeout_s``. A listener that does not finish the TLS
    handshake within ``handshake_s`` is not a TLS world (a plain ``tcp/`` one, say). A world that
    refuses the ego's certificate says so with a TLS alert just after the handshake;
    ``alert_wait_s`` is how long this waits for one.
    """
    host, port = endpoint_host_port(endpoint)
    if ":" in host:  # Zenoh 1.10's TLS link passes "[::1]" on as a DNS name: "invalid dns name", retried forever
        raise CosimError(f"--connect {endpoint}: Zenoh's TLS link cannot connect to an IPv6 address; give the "
                         "world's host by a DNS name (and that name to `cosim keys ... --host NAME`) or by IPv4")
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)  # verifies the chain and the name, as Zenoh does
    try:
        ctx.load_verify_locations(cafile=str(tls.ca))
        ctx.load_cert_chain(str(tls.cert), str(tls.key))
    except (OSError, ssl.SSLError) as exc:
        raise CosimError(f"--tls: cannot load the ego's certificate files ({tls.ca}, {tls.cert}): {exc}") from None
    try:
        raw = socket.create_connection((host, port), timeout=timeout_s)
    except OSError:
        return  # not up (yet): Zenoh keeps trying
    with raw:
        raw.settimeout(handshake_s)
        try:
            link = ctx.wrap_socket(raw, server_hostname=host)
        except TimeoutError:  # a TLS server answers a ClientHello within milliseconds
            raise CosimError(f"--connect {endpoint}: something listens there but did not answer the TLS handshake "
                             f"in {handshake_s:.0f} s: is the world listening on a tls/ endpoint, with "
                             "`--tls DIR`?") from None
        except ssl.SSLCertVerificationError as exc:
            if exc.verify_code in _NAME_MISMATCH:
                names = ", ".join(_certificate_names(host, port, timeout_s)) or "no names"
                raise CosimError(f"--connect {endpoint}: the world's certificate does not name {host} (it names "
                                 f"{names}); make the certificates with `cosim keys SCENARIO FILE --tls DIR --host "
                                 f"{host}` and give the world its new world.pem and world.key") from None
            if exc.verify_code in _OUT_OF_DATE:  # "certificate has expired", "certificate is not yet valid"
                state = exc.verify_message.removeprefix("certificate ")
                raise CosimError(f"--connect {endpoint}: the world's certificate (or its CA) {state}; make new "
                                 "certificates for both hosts with `cosim keys SCENARIO FILE --tls DIR [--days N]` "
                                 "(and check both hosts' clocks)") from None
            raise CosimError(f"--connect {endpoint}: the world's certificate is not signed by this ego's CA "
                             f"({tls.ca}: {exc.verify_message}); both hosts need the ca.pem of one "
                             "`cosim keys ... --tls DIR`") from None
        except ssl.SSLError as exc:
            raise _handshake_error(endpoint, tls, exc) from None
        except OSError:
            return  # the world closed the link or went away: no verdict to give, Zenoh will tell
        with link:
            link.settimeout(alert_wait_s)
            try:
                link.recv(1)  # the world sends nothing before the ego's Zenoh handshake, unless it refuses
            except ssl.SSLError as exc:
                raise _handshake_error(endpoint, tls, exc) from None
            except OSError:  # TimeoutError included: no alert, the world took the ego's certificate
                return


def _handshake_error(endpoint: str, tls: TlsFiles, exc: ssl.SSLError) -> CosimError:
    """A TLS alert from the world is its verdict on the ego's certificate; anything else: no TLS there."""
    reason = exc.reason or str(exc)
    if "ALERT" in reason:
        return CosimError(f"--connect {endpoint}: the world refused the ego's certificate ({tls.cert}: {reason}); "
                          "give the ego the ego.pem and ego.key of the world's `cosim keys ... --tls DIR`")
    return CosimError(f"--connect {endpoint}: the TLS handshake failed ({reason}): is the world listening on a "
                      "tls/ endpoint, with `--tls DIR`?")
