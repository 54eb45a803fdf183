"""Smoke training through the same code path as `cosim train` (a few thousand steps, never the full run)."""

import json

import pytest

from controllers.sac.checkpoints import WEIGHTS_DIR, provenance_path, weights_path
from controllers.sac.inference import SacActor
from controllers.sac.train import TrainConfig, evaluate_nominal, train_seeds
from cosim.cli import main


@pytest.mark.slow
def test_smoke_training_checkpoints_resumes_and_exports(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger would make its folders
    out, wdir = tmp_path / "train", tmp_path / "weights"
    config = TrainConfig(total_timesteps=1600, checkpoint_every=800, log_every=400)
    (prov,) = train_seeds([0], out, config, workers=1, weights_dir=wdir, command="test")
    assert prov["num_timesteps"] == 1600 and prov["config"]["buffer_size"] == 50_000
    assert weights_path(0, wdir).stat().st_size < 1_000_000
    assert (out / "seed_0" / "checkpoint.zip").is_file() and (out / "seed_0" / "replay.pkl").is_file()
    returns = (out / "seed_0" / "monitor.csv").read_text().splitlines()[2:]
    assert len(returns) >= 4  # episode returns are logged
    assert "seed 0:" in (out / "seed_0" / "progress.log").read_text()
    # finished seeds are skipped, unfinished ones resume from the last checkpoint
    provenance_path(0, wdir).unlink()
    (prov2,) = train_seeds([0], out, config, workers=1, weights_dir=wdir, command="test")
    assert prov2["resumed"] is True and prov2["num_timesteps"] == 1600
    assert not list(tmp_path.glob("SB3-*"))  # training leaves no logger folders in the temp dir


def test_train_cli_rejects_bad_seeds(capsys):
    assert main(["train", "--seeds", "a-b"]) == 2
    assert "--seeds" in capsys.readouterr().err


COMMITTED = sorted(WEIGHTS_DIR.glob("seed_*.npz"))


@pytest.mark.skipif(not COMMITTED, reason="no committed SAC actors")
@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_committed_actor_matches_its_provenance(path):
    seed = int(path.stem.split("_")[1])
    prov = json.loads(provenance_path(seed).read_text())
    assert prov["config"]["total_timesteps"] == 150_000 and prov["num_timesteps"] == 150_000
    assert {"torch", "stable-baselines3", "gymnasium", "numpy", "python"} <= set(prov["versions"])
    assert path.stat().st_size < 1_000_000
    got = evaluate_nominal(SacActor.from_file(path).act)
    for key, value in prov["final_evaluation_nominal"].items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
