"""`cosim train --env world`: SB3 SAC in `cosim/World-v0`, with the paper's SAC configuration, resumable.

The algorithm, hyperparameters, checkpointing (model + replay buffer, atomically, every
`checkpoint_every` steps; a rerun resumes from the last one) and progress lines are
`controllers.sac.train`'s; only the environment differs: each episode is a draw over the
given scenarios (`cosim.world_env`). The exported actor (`seed_<n>.npz`) carries the
observation layout it was trained on, so `controller.kind: sac` (alone or inside the hybrid)
feeds it the world features (`controllers.sac.world_policy`). Lives in `cosim` because the
environment does: `controllers` never imports the engine.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from controllers.files import atomic_write
from controllers.sac.checkpoints import actor_arrays, provenance_path, weights_path, write_json
from controllers.sac.train import TrainConfig, _config_dict, _Progress, package_versions, save_checkpoint, silent_logger
from controllers.sac.world_features import LAYOUT
from cosim.world_env import ENV_ID, WorldEnv, register_env

WORLD_WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "controllers" / "sac" / "weights_world"


def save_world_actor(model: Any, path: Path) -> None:
    """The actor's mean path plus the observation layout it reads (see checkpoints.actor_arrays)."""
    arrays = actor_arrays(model)
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays, layout=np.array(LAYOUT)))


def evaluate_in_world(actor_act, env_config: dict[str, Any]) -> list[dict[str, Any]]:
    """Deterministic episode of each scenario (its own x0, draw 0): the paper's metrics in the world."""
    env = WorldEnv({**env_config, "initial_state": "scenario"})
    out = []
    try:
        for i, scenario in enumerate(env._scenarios):
            obs, _ = env.reset(seed=0, options={"scenario": i, "episode": 0, "draw": 0})
            e_y, deltas, done, terminated = [], [], False, False
            while not done:
                delta = actor_act(obs)
                obs, _, terminated, truncated, info = env.step(np.array([delta], dtype=np.float32))
                e_y.append(info["state"][0])
                deltas.append(abs(delta))
                done = terminated or truncated
            e = np.asarray(e_y)
            out.append({"scenario": scenario.name, "steps": len(e), "terminated": bool(terminated),
                        "rmse_ey": float(np.sqrt(np.mean(e**2))), "max_abs_ey": float(np.max(np.abs(e))),
                        "mean_abs_delta": float(np.mean(deltas))})
    finally:
        env.close()
    return out


def train_world(seed: int, env_config: dict[str, Any], out_root: Path, config: TrainConfig = TrainConfig(),
                weights_dir: Path | None = None, command: str | None = None) -> dict[str, Any]:
    """Train (or resume, or skip if finished) one seed in World-v0; export the actor; return its provenance."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.monitor import Monitor

    from controllers.sac.inference import SacActor

    weights_dir = weights_dir or WORLD_WEIGHTS_DIR
    torch.set_num_threads(config.torch_threads)
    run_dir = out_root / f"seed_{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    full_config = _config_dict(config) | {"env": ENV_ID, "env_config": env_config}
    prov_file = provenance_path(seed, weights_dir)
    if prov_file.is_file() and json.loads(prov_file.read_text()).get("config") == full_config:
        print(f"seed {seed}: already trained ({prov_file}), skipping", flush=True)
        return json.loads(prov_file.read_text())

    register_env()
    ckpt = run_dir / "checkpoint.zip"
    resume = ckpt.is_file() and (run_dir / "checkpoint.json").is_file()
    env = Monitor(gym.make(ENV_ID, config=env_config), str(run_dir / "monitor.csv"), override_existing=not resume)
    wall_before = 0.0
    if resume:
        wall_before = float(json.loads((run_dir / "checkpoint.json").read_text())["wall_s"])
        model = SAC.load(ckpt, env=env, device="cpu")
        model.load_replay_buffer(run_dir / "replay.pkl")
        print(f"seed {seed}: resuming at step {model.num_timesteps}", flush=True)
    else:
        model = SAC("MlpPolicy", env, buffer_size=config.buffer_size, learning_starts=config.learning_starts,
                    batch_size=config.batch_size, policy_kwargs={"net_arch": list(config.net_arch)}, seed=seed,
                    device="cpu", verbose=0)
    model.set_logger(silent_logger())
    callback = _Progress(seed, run_dir, config, wall_before)
    remaining = config.total_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=False)
    wall_s = callback.wall_s()
    save_checkpoint(model, run_dir, wall_s)  # also at the end: a longer run later continues from here
    env.close()

    out = weights_path(seed, weights_dir)
    save_world_actor(model, out)
    shutil.copyfile(run_dir / "monitor.csv", out.with_name(f"seed_{seed}.returns.csv"))
    actor = SacActor.from_file(out)
    provenance = {
        "seed": seed,
        "command": command or " ".join(sys.argv),
        "config": full_config,
        "algorithm": "stable_baselines3.SAC MlpPolicy, SB3 defaults except the config above",
        "env_id": ENV_ID,
        "observation_layout": LAYOUT,
        "versions": package_versions(),
        "num_timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall_s, 1),
        "resumed": resume,
        "final_evaluation_world": evaluate_in_world(actor.act, env_config),
        "weights_file": out.name,
        "weights_bytes": out.stat().st_size,
    }
    write_json(prov_file, provenance)
    print(f"seed {seed}: done in {wall_s / 60:.1f} min: {provenance['final_evaluation_world']}", flush=True)
    return provenance


def world_env_config(scenarios: list[str], sets: list[str]) -> dict[str, Any]:
    """The World-v0 config of `cosim train --env world --scenario F ... --set k=v ...` (validated here)."""
    import yaml

    from cosim.errors import CosimError

    if not scenarios:
        raise CosimError("--scenario: --env world needs at least one scenario file")
    overrides: dict[str, Any] = {}
    for item in sets:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise CosimError(f"--set {item!r}: expected dotted.key=value")
        overrides[key] = yaml.safe_load(raw) if raw else ""
    config = {"scenario": list(scenarios), "overrides": overrides}
    WorldEnv(config).close()  # every file loads and validates before any training starts
    return config
