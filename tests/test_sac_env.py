import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from controllers.sac.env import ENV_ID, LateralBicycleEnv, register_env, reward
from cosim.episode import run_episode
from cosim.scenario import load_scenario


def test_registered_once_and_passes_the_env_checker():
    register_env()
    register_env()
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == 400
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.low[0] == pytest.approx(-0.4) and env.action_space.high[0] == pytest.approx(0.4)


def test_reset_distribution_is_the_paper_box():
    env = LateralBicycleEnv()
    x0 = np.array([env.reset(seed=s)[1]["state"] for s in range(300)])
    assert np.all(np.abs(x0[:, 0]) <= 0.4) and np.all(np.abs(x0[:, 1]) <= 0.10)
    assert np.all(x0[:, 2:] == 0)
    assert x0[:, 0].min() < -0.3 and x0[:, 0].max() > 0.3  # uniform over the whole box


def test_reward_formula():
    x = np.array([0.1, -0.02, 0.5, 0.1])
    assert reward(x, 0.2, 0.05) == pytest.approx(-2.0 * 0.01 - 0.0004 - 0.05 * 0.04 - 0.1 * 0.0225)


def test_terminates_beyond_two_metres_and_truncates_at_400():
    env = gym.make(ENV_ID)
    env.reset(seed=0, options={"x0": [1.99, 0.1, 0.0, 0.0]})
    _, _, terminated, _, info = env.step(np.array([0.0]))
    assert terminated and abs(info["state"][0]) > 2.0
    env.reset(seed=0, options={"x0": [0.0, 0.0, 0.0, 0.0]})
    for _ in range(400):
        _, _, terminated, truncated, _ = env.step(np.array([0.0]))
    assert truncated and not terminated


def test_env_and_engine_give_identical_trajectories(paper_dir, sac_weights_dir):
    scenario = load_scenario(paper_dir / "nominal.yaml",
                             ["controller.kind=sac", f"controller.sac.weights_dir={sac_weights_dir}", "steps=120"])
    trace = run_episode(scenario, scenario.episodes()[0]).trace
    env = LateralBicycleEnv()
    env.reset(options={"x0": trace_state(trace, 0)})
    for k in range(120):
        _, _, _, _, info = env.step(np.array([trace["delta"][k]]))
        np.testing.assert_array_equal(info["state"], trace_state(trace, k + 1))


def trace_state(trace, k):
    return np.array([trace[c][k] for c in ("e_y", "e_psi", "v_y", "r")])
