"""`cosim/World-v0` step rate with V2X off and on, against the engine's own episode loop in this process.

Run: `python benchmarks/bench_world_env.py [scenario.yaml]` (default scenarios/wet_curve.yaml).
The env is stepped through `gymnasium.make` (checker and order wrappers included) with a fixed
linear feedback action, so every episode runs to its end; `env steps/s` counts `step()` only,
`incl. reset` adds the resets (SUMO start, V2X bus). The baseline is `run_episode` of the same
scenario with the PID controller (the engine's loop: the same world plus a controller and a
scheduler), so the ratio says what the env costs beyond the world itself.
"""

from __future__ import annotations

import sys
import time

import numpy as np


def feedback(obs: np.ndarray) -> np.ndarray:
    """delta = -(0.3 e_y + 1.0 e_psi) + L kappa: keeps the ego on the road over a whole episode."""
    return np.array([-(0.3 * obs[0] + 1.0 * obs[1]) + 2.7 * obs[4] / 50.0], dtype=np.float32)


def env_rate(scenario: str, v2x: bool, episodes: int) -> tuple[float, float, int]:
    import gymnasium as gym

    from cosim.world_env import ENV_ID, register_env

    register_env()
    env = gym.make(ENV_ID, config={"scenario": scenario, "overrides": {"v2x.enabled": v2x}})
    steps, t_step, t_total = 0, 0.0, time.perf_counter()
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        done = False
        t0 = time.perf_counter()
        while not done:
            obs, _, terminated, truncated, _ = env.step(feedback(obs))
            done = terminated or truncated
            steps += 1
        t_step += time.perf_counter() - t0
    t_total = time.perf_counter() - t_total
    env.close()
    return steps / t_step, steps / t_total, steps


def engine_rate(scenario: str, v2x: bool, episodes: int) -> float:
    from cosim.episode import run_episode
    from cosim.scenario import load_scenario

    sc = load_scenario(scenario, [f"v2x.enabled={str(v2x).lower()}", "controller.kind=pid", "scheduler.kind=fixed"])
    steps = loop = 0.0
    for spec in sc.episodes() * episodes:
        res = run_episode(sc, spec)
        steps += len(res.trace["t"]) - 1
        loop += res.loop_s
    return steps / loop


def main() -> None:
    scenario = sys.argv[1] if len(sys.argv) > 1 else "scenarios/wet_curve.yaml"
    print(f"{scenario}, 3 episodes each")
    print("| V2X | env steps/s | incl. reset | engine loop (PID) steps/s | env / engine |")
    print("|---|---|---|---|---|")
    for v2x in (False, True):
        rate, with_reset, _ = env_rate(scenario, v2x, 3)
        base = engine_rate(scenario, v2x, 3)
        print(f"| {'on' if v2x else 'off'} | {rate:,.0f} | {with_reset:,.0f} | {base:,.0f} | {rate / base:.2f} |")


if __name__ == "__main__":
    main()
