"""SAC pieces: numpy actor vs SB3 predict (µs per action), and the env's raw step rate vs highway-env.

Both comparisons run in this one process. Run: `python benchmarks/bench_sac.py`.
Both actors are the same freshly initialised SB3 model (the timing does not depend on the weights).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np


def per_call_us(fn, inputs) -> np.ndarray:
    out = np.empty(len(inputs))
    for i, x in enumerate(inputs):
        t0 = time.perf_counter_ns()
        fn(x)
        out[i] = (time.perf_counter_ns() - t0) / 1e3
    return out


def steps_per_s(env, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(env.action_space.low, env.action_space.high, (steps, *env.action_space.shape)).astype(
        env.action_space.dtype)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main() -> None:
    import gymnasium as gym
    from stable_baselines3 import SAC

    from controllers.sac.checkpoints import save_actor, weights_path
    from controllers.sac.env import ENV_ID, register_env
    from controllers.sac.inference import SacActor

    register_env()
    env = gym.make(ENV_ID)
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256]}, seed=0, device="cpu")
    tmp = Path(tempfile.mkdtemp())
    save_actor(model, weights_path(0, tmp))
    actor = SacActor.for_seed(0, tmp)
    states = np.random.default_rng(0).normal(0, 1, (5000, 4)) * np.array([0.4, 0.1, 0.5, 0.3])
    t_np = per_call_us(actor.act, states)
    t_sb3 = per_call_us(lambda x: model.predict(x.astype(np.float32), deterministic=True), states[:1000])
    print(f"numpy actor      median {np.median(t_np):6.1f} us  p99 {np.percentile(t_np, 99):6.1f} us")
    print(f"SB3 predict      median {np.median(t_sb3):6.1f} us  p99 {np.percentile(t_sb3, 99):6.1f} us  "
          f"({np.median(t_sb3) / np.median(t_np):.0f}x slower)")

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import highway_env  # noqa: F401  (registers lane-keeping-v0)

    ours = steps_per_s(env, 100_000)
    hw = gym.make("lane-keeping-v0")
    theirs = steps_per_s(hw, 3_000)
    print(f"cosim/LateralBicycle-v0 {ours:10.0f} steps/s")
    print(f"lane-keeping-v0         {theirs:10.0f} steps/s")
    print(f"ratio                   {ours / theirs:10.1f}x")


if __name__ == "__main__":
    main()
