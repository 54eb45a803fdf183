"""cosim/World-v0: gymnasium's checker, seeding, highway-env-style config, the engine's world underneath."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from controllers.sac.world_features import OBS_DIM, world_features
from cosim.errors import CosimError
from cosim.world_env import ENV_ID, WorldEnv, register_env
from tests.conftest import ROOT

WET = str(ROOT / "scenarios" / "wet_curve.yaml")
SHORT = {"duration_s": 4.0}


def rollout(env, seed: int, steps: int = 80) -> tuple[np.ndarray, list[float]]:
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for _ in range(steps):
        a = np.array([-(0.3 * obs[0] + 1.0 * obs[1]) + 2.7 * obs[4] / 50.0], dtype=np.float32)
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(out), rewards


@pytest.mark.slow
def test_passes_gymnasium_env_checker_with_v2x():
    env = WorldEnv({"scenario": WET, "overrides": SHORT})
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_registered_once_and_made_with_a_config():
    register_env()
    register_env()
    env = gym.make(ENV_ID, config={"scenario": {"road": {"kind": "straight"}}, "max_episode_steps": 5})
    try:
        obs, info = env.reset(seed=0)
        assert obs.shape == (OBS_DIM,) and env.observation_space.contains(obs)
        for _ in range(4):
            assert not env.step(np.zeros(1, dtype=np.float32))[3]
        assert env.step(np.zeros(1, dtype=np.float32))[3]  # truncated after max_episode_steps
    finally:
        env.close()


def test_straight_road_is_the_paper_task():
    """On the analytic straight road the first four entries follow the paper's plant and reward."""
    from controllers.sac.env import LateralBicycleEnv

    world = WorldEnv({"scenario": {"road": {"kind": "straight"}}})
    paper = LateralBicycleEnv()
    x0 = [0.2, 0.05, 0.0, 0.0]
    ow, _ = world.reset(seed=0, options={"x0": x0})
    op, _ = paper.reset(seed=0, options={"x0": x0})
    for a in (0.1, -0.05, 0.02, 0.0):
        ow, rw, *_ = world.step(np.array([a], dtype=np.float32))
        op, rp, *_ = paper.step(np.array([a], dtype=np.float32))
        assert np.array_equal(ow[:4], op) and rw == rp
    assert list(ow[4:]) == [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]  # no curvature, no V2X estimate
    world.close()


@pytest.mark.slow
def test_same_seed_same_episode_and_v2x_features_appear():
    env = WorldEnv({"scenario": WET, "overrides": {"duration_s": 15.0}})
    try:
        a, ra = rollout(env, seed=3, steps=300)
        b, rb = rollout(env, seed=3, steps=300)
        c, _ = rollout(env, seed=4, steps=300)
    finally:
        env.close()
    assert np.array_equal(a, b) and ra == rb
    assert not np.array_equal(a[0], c[0])  # another seed, another draw
    assert np.any(a[:, 10] > 0.0)  # the world model's confidence in a friction report ahead
    assert np.any(a[:, 4:7] != 0.0)  # the curve enters the preview


def test_configure_applies_dotted_overrides_and_rejects_unknown_keys():
    env = WorldEnv({"scenario": WET})
    env.configure({"overrides": {"duration_s": 2.0, "v2x.enabled": False}})
    assert env._scenarios[0].n_steps == 40 and not env._scenarios[0].v2x.enabled
    with pytest.raises(CosimError, match="unknown keys"):
        env.configure({"scenery": WET})
    with pytest.raises(CosimError, match="v2x"):
        env.configure({"overrides": {"v2x.enabeld": True}})


def test_features_scale_the_world_block():
    from controllers.schedulers.base import FrictionAhead

    f = world_features(np.zeros(4), np.full(15, 0.02), FrictionAhead(mu=0.5, age_s=120.0, confidence=0.9,
                                                                     distance_m=50.0))
    assert np.allclose(f[4:], [1.0, 1.0, 1.0, 0.5, 0.5, 6.0, 0.9])
