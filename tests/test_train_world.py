"""`cosim train --env world`: a smoke run through the real code path (SB3 SAC in World-v0), resumed, exported, used."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers.sac.train import TrainConfig
from controllers.sac.world_features import LAYOUT
from cosim.cli import main
from tests.conftest import ROOT

WET = str(ROOT / "scenarios" / "wet_curve.yaml")


@pytest.mark.slow
def test_world_training_checkpoints_resumes_exports_and_drives_as_sac(tmp_path, monkeypatch):
    import tempfile

    from cosim.train_world import train_world, world_env_config

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger would make its folders

    out, wdir = tmp_path / "train", tmp_path / "weights"
    env_config = world_env_config([WET], ["duration_s=3.0"])
    small = dict(learning_starts=200, batch_size=64, buffer_size=5_000, checkpoint_every=300, log_every=100)
    first = train_world(0, env_config, out, TrainConfig(total_timesteps=400, **small), wdir, command="test")
    assert first["num_timesteps"] == 400 and not first["resumed"]
    assert json.loads((out / "seed_0" / "checkpoint.json").read_text())["num_timesteps"] == 400  # the last one
    again = train_world(0, env_config, out, TrainConfig(total_timesteps=400, **small), wdir, command="test")
    assert again == first  # finished with this config: skipped
    assert not list(tmp_path.glob("SB3-*"))  # training leaves no logger folders in the temp dir
    second = train_world(0, env_config, out, TrainConfig(total_timesteps=500, **small), wdir, command="test")
    assert second["resumed"] and second["num_timesteps"] == 500  # from the checkpoint at 400
    assert second["env_id"] == "cosim/World-v0" and second["config"]["env_config"] == env_config
    (ev,) = second["final_evaluation_world"]
    assert ev["scenario"] == "wet_curve" and ev["steps"] > 0 and np.isfinite(ev["rmse_ey"])
    with np.load(wdir / "seed_0.npz") as d:
        assert str(d["layout"]) == LAYOUT and d["w0"].shape == (256, 11)

    # the exported actor drives the engine as controller.kind sac (it reads the world features)
    run = tmp_path / "run"
    assert main(["run", WET, "--out", str(run), "--set", "duration_s=2.0", "--set", "controller.kind=sac",
                 "--set", f"controller.sac.weights_dir={wdir}"]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert np.isfinite(metrics["episodes"][0]["rmse_ey"])


def test_train_world_needs_a_scenario(capsys):
    assert main(["train", "--env", "world"]) == 2
    assert "--scenario" in capsys.readouterr().err
    assert main(["train", "--scenario", WET]) == 2  # the paper's env takes no scenario
