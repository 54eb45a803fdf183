"""A small SB3 SAC model (untrained, seeded) and its exported actor, for tests that need real weights."""

from __future__ import annotations

from pathlib import Path


def make_model(seed: int = 0):
    import gymnasium as gym
    from stable_baselines3 import SAC

    from controllers.sac.env import ENV_ID, register_env

    register_env()
    return SAC("MlpPolicy", gym.make(ENV_ID), policy_kwargs={"net_arch": [256, 256]}, seed=seed, device="cpu")


def export(model, weights_dir: Path, seed: int = 0) -> Path:
    from controllers.sac.checkpoints import save_actor, weights_path

    path = weights_path(seed, weights_dir)
    save_actor(model, path)
    return path
