"""Split mode's TLS material: a private CA and one certificate per role (world, ego), for mutual TLS.

The world process listens on a ``tls/`` endpoint, the ego process connects; each presents its
role's certificate and accepts only a peer whose certificate the run's CA signed (Zenoh's
``enable_mtls``). The certificate's common name is the role (:data:`WORLD_CN`, :data:`EGO_CN`);
Zenoh's access control (`cosim.split.split_access_control`) matches it, so only the world may
put world keys and only the ego ego keys.

``cosim run --split`` makes a throw-away CA and both certificates per run in a folder only its
user can read (the CA's private key never touches the disk); ``cosim keys ... --tls DIR`` makes
them for two hosts: copy ``ca.pem`` to both, ``world.*`` to the world host, ``ego.*`` to the ego
host. Keys are ECDSA P-256, files PEM (keys PKCS#8), every file owner-only.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from collections.abc import Sequence
from pathlib import Path

from cosim.errors import CosimError
from v2x.sessions import TlsFiles

WORLD_CN = "cosim-world"
EGO_CN = "cosim-ego"
ROLES = {"world": WORLD_CN, "ego": EGO_CN}
LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")  # the names a loopback endpoint can use


def _write_private(path: Path, data: bytes) -> None:
    """Create ``path`` owner-only (never widened) and write ``data``."""
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _san(names: Sequence[str]):
    from cryptography import x509

    entries = []
    for name in dict.fromkeys(names):
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            entries.append(x509.DNSName(name))
    return x509.SubjectAlternativeName(entries)


def make_tls_files(folder: Path, hosts: Sequence[str] = (), days: float = 1.0) -> dict[str, TlsFiles]:
    """A fresh CA and a certificate per role in ``folder``; returns ``{role: TlsFiles}``.

    ``hosts``: extra DNS names or IP addresses the world may be reached at (the loopback names
    always); every certificate carries them, as either role may be the TLS server of a link.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    if days <= 0:
        raise CosimError(f"--days: certificates must be valid for a positive time, got {days}")
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as exc:
        raise CosimError(f"--tls {folder}: cannot make the folder ({exc.strerror or exc})") from None
    now = dt.datetime.now(dt.UTC)
    start, end = now - dt.timedelta(minutes=5), now + dt.timedelta(days=days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "cosim-run-ca")])
    ca_ski = x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key())
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                       crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
          .add_extension(ca_ski, critical=False)
          .sign(ca_key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    try:
        _write_private(folder / "ca.pem", ca.public_bytes(pem))
        out = {}
        for role, cn in ROLES.items():
            key = ec.generate_private_key(ec.SECP256R1())
            cert = (x509.CertificateBuilder()
                    .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])).issuer_name(ca_name)
                    .public_key(key.public_key()).serial_number(x509.random_serial_number())
                    .not_valid_before(start).not_valid_after(end)
                    .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                    .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                                 key_encipherment=False, data_encipherment=False,
                                                 key_agreement=False, key_cert_sign=False, crl_sign=False,
                                                 encipher_only=False, decipher_only=False), critical=True)
                    .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                          ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                    .add_extension(_san([*LOCAL_NAMES, *hosts]), critical=False)
                    .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski),
                                   critical=False)
                    .sign(ca_key, hashes.SHA256()))
            _write_private(folder / f"{role}.key", key.private_bytes(
                pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
            _write_private(folder / f"{role}.pem", cert.public_bytes(pem))
            out[role] = TlsFiles(ca=folder / "ca.pem", cert=folder / f"{role}.pem", key=folder / f"{role}.key")
    except OSError as exc:
        raise CosimError(f"--tls {folder}: cannot write the certificates ({exc.strerror or exc})") from None
    return out


def role_files(folder: Path, role: str) -> TlsFiles:
    """The CA and ``role``'s certificate and key in ``folder`` (as `make_tls_files` names them); each must exist."""
    files = TlsFiles(ca=folder / "ca.pem", cert=folder / f"{role}.pem", key=folder / f"{role}.key")
    missing = [p.name for p in (files.ca, files.cert, files.key) if not p.is_file()]
    if missing:
        raise CosimError(f"--tls {folder}: no {', '.join(missing)} there (make them with "
                         f"`cosim keys SCENARIO FILE --tls {folder}`)")
    return files
