"""The run's V2X key material: one secret Ed25519 key per source, never derivable from the scenario.

Embedded runs draw fresh keys from the operating system (`secrets`) for every run in the
process: nothing a reader of the scenario knows can sign as a source. A run split over
processes needs both sides to agree: `cosim run --split` writes a key file readable by its
own user only and hands it to the world process; across hosts the scenario names one
(`v2x.keys`, made by `cosim keys`). Signatures are not in any output, so the keys change no
byte of a trace.

The ego trusts each legitimate source only for what it may say (as IEEE 1609.2 certificates
carry permissions): its message kind, and the station ids it speaks for (a roadside unit and
the weather service their own; vehicles any, as many vehicles share the reporter's key).
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from nacl.signing import SigningKey

from controllers.files import atomic_write
from cosim.errors import CosimError
from cosim.v2x_config import V2XConfig
from cosim.v2x_sources import declared_sources
from v2x.security import Signer, TrustEntry, TrustList

KEY_FILE_FORMAT = "cosim-v2x-keys/1"


@dataclass(frozen=True)
class Keyring:
    """Source name -> 32-byte Ed25519 seed (private key material)."""

    secrets: dict[str, bytes]

    @classmethod
    def generate(cls, config: V2XConfig) -> Keyring:
        """Fresh keys from the OS for every source the scenario declares."""
        return cls({d.name: secrets.token_bytes(32) for d in declared_sources(config)})

    @classmethod
    def load(cls, path: Path, config: V2XConfig) -> Keyring:
        """The key file ``path``; every source the scenario declares must have its key there."""
        try:
            doc = json.loads(path.read_text())
            if doc.get("format") != KEY_FILE_FORMAT:
                raise ValueError(f"expected format {KEY_FILE_FORMAT!r}")
            keys = {name: bytes.fromhex(value) for name, value in doc["sources"].items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise CosimError(f"v2x.keys: {path}: not a cosim key file ({exc})") from None
        missing = [d.name for d in declared_sources(config) if len(keys.get(d.name, b"")) != 32]
        if missing:
            raise CosimError(f"v2x.keys: {path} has no key for sources {missing} (make it with `cosim keys`)")
        return cls(keys)

    @classmethod
    def for_run(cls, config: V2XConfig) -> Keyring:
        """The scenario's key file if it names one, else fresh keys."""
        return cls.load(config.keys, config) if config.keys is not None else cls.generate(config)

    def save(self, path: Path) -> None:
        """Write the key file, readable and writable by its owner only (created so, never widened)."""
        doc = {"format": KEY_FILE_FORMAT, "sources": {n: k.hex() for n, k in sorted(self.secrets.items())}}
        def write(tmp: Path) -> None:
            with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as fh:
                fh.write(json.dumps(doc, indent=1) + "\n")

        atomic_write(path, write)

    def signers(self, config: V2XConfig) -> dict[str, Signer]:
        """The world side: one signer per declared source, trusted or not."""
        return {d.name: Signer(d.name, SigningKey(self.secrets[d.name])) for d in declared_sources(config)}

    def trust_list(self, config: V2XConfig) -> TrustList:
        """The ego side: the legitimate sources' public keys, each bound to its kind and station ids."""
        return TrustList.from_entries(
            TrustEntry(name=d.name, public_key=bytes(SigningKey(self.secrets[d.name]).verify_key),
                       station_ids=d.station_ids, kinds=frozenset({d.kind}))
            for d in declared_sources(config) if d.trusted)


def require_key_file(config: V2XConfig) -> Path:
    """Split mode: both processes must hold the same keys, so the scenario must name them."""
    if config.keys is None:
        raise CosimError("v2x.keys: split mode needs the run's key file on both sides "
                         "(make one with `cosim keys SCENARIO FILE`; `cosim run --split` makes its own)")
    return config.keys
