"""The run's V2X keys: secret (nothing in the scenario derives them), bound to what each source may say."""

from __future__ import annotations

import stat
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.scenario import load_scenario
from cosim.v2x_keys import Keyring
from v2x.messages import (
    ActionId,
    CauseCode,
    MessageKind,
    Position,
    RoadConditionWarning,
    encode,
)
from v2x.security import Signer, Verifier

ROOT = Path(__file__).resolve().parents[1]
WET = ROOT / "scenarios/wet_curve.yaml"


def denm(station_id: int, mu: float = 1.0) -> bytes:
    """A DENM of ``station_id`` claiming friction ``mu`` on the wet curve."""
    return encode(RoadConditionWarning(station_id, ActionId(station_id, 0), 1.0, 1.0, Position(300.0, 0.0), 500.0,
                                       600.0, 500, CauseCode.ADVERSE_WEATHER_ADHESION, 5, mu, 0.8))


def test_a_key_derived_from_the_scenario_text_is_not_trusted():
    """The old keys were sha256('cosim-<name>'): anyone who read the scenario could sign as the RSU."""
    cfg = load_scenario(WET).v2x
    verifier = Verifier(Keyring.for_run(cfg).trust_list(cfg))
    forged = Signer.from_seed("rsu_curve", "cosim-rsu_curve").sign(MessageKind.DENM, denm(101), 1.0)
    assert verifier.verify(forged, 1.0) is None and verifier.counts["untrusted_key"] == 1


def test_two_runs_draw_different_keys_and_the_trace_does_not_change():
    from cosim.episode import run_episode

    cfg = load_scenario(WET).v2x
    a, b = Keyring.generate(cfg), Keyring.generate(cfg)
    assert set(a.secrets) == set(b.secrets) and all(a.secrets[n] != b.secrets[n] for n in a.secrets)
    sc = load_scenario(WET, ["duration_s=3"])
    t1, t2 = (run_episode(sc, sc.episodes()[0]).trace for _ in range(2))
    for col in t1:
        np.testing.assert_array_equal(t1[col], t2[col], err_msg=col)


def test_a_key_says_only_what_its_source_may_say():
    """The weather service's key cannot sign a DENM for RSU 101; an RSU's key cannot speak for another station."""
    cfg = load_scenario(WET).v2x
    keys = Keyring.generate(cfg)
    signers, verifier = keys.signers(cfg), Verifier(keys.trust_list(cfg))
    assert verifier.verify(signers["weather"].sign(MessageKind.DENM, denm(101), 1.0), 1.0) is None
    assert verifier.verify(signers["rsu_curve"].sign(MessageKind.DENM, denm(555), 1.0), 1.0) is None
    assert verifier.counts["not_authorized"] == 2
    assert verifier.verify(signers["rsu_curve"].sign(MessageKind.DENM, denm(101), 1.0), 1.0) is not None


def test_key_files_are_owner_only_and_complete(tmp_path, capsys):
    out = tmp_path / "keys.json"
    assert main(["keys", str(WET), str(out)]) == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    cfg = load_scenario(WET, [f"v2x.keys={out}"]).v2x
    assert set(Keyring.for_run(cfg).secrets) == {"rsu_curve", "vehicles", "weather"}
    assert main(["keys", str(WET), str(out)]) == 2  # never overwritten by accident
    with pytest.raises(CosimError, match="no key for sources"):
        Keyring.load(out, load_scenario(WET, ["v2x.spoofers=[{s_range_m: [0, 10]}]"]).v2x)


def test_split_across_hosts_needs_the_key_file(tmp_path):
    from cosim.v2x_keys import require_key_file

    with pytest.raises(CosimError, match="split mode needs the run's key file"):
        require_key_file(load_scenario(WET).v2x)
