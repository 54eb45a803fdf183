"""Gymnasium environment of the paper's SAC training setup (SAC section).

Observation: the full state x = (e_y, e_psi, v_y, r); action: delta in
[-0.4, 0.4] rad; reward Eq. (reward); episodes of at most 400 steps from
x0 = (U[-0.4, 0.4], U[-0.10, 0.10], 0, 0), terminated when |e_y| > 2.0 m.
The dynamics are `controllers.vehicle.discrete_model`, the engine's own plant.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from controllers.vehicle import DELTA_MAX_RAD, VehicleParams, discrete_model

ENV_ID = "cosim/LateralBicycle-v0"
MAX_EPISODE_STEPS = 400
EY0_RANGE_M = 0.4
EPSI0_RANGE_RAD = 0.10
TERMINATE_EY_M = 2.0


def reward(x_next: np.ndarray, delta: float, delta_prev: float) -> float:
    """Eq. (reward): -2 e_y^2 - e_psi^2 - 0.05 delta^2 - 0.1 (delta - delta_prev)^2.

    The paper writes the error terms at step k; we score the state the action
    leads to (x_{k+1}), which is what an agent can influence.
    """
    e_y, e_psi = float(x_next[0]), float(x_next[1])
    return -2.0 * e_y * e_y - 1.0 * e_psi * e_psi - 0.05 * delta**2 - 0.1 * (delta - delta_prev) ** 2


class LateralBicycleEnv(gym.Env):
    """The paper's straight-road lateral error task on the linear bicycle model."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, params: VehicleParams | None = None) -> None:
        self.params = params or VehicleParams()
        self._model = discrete_model(self.params)
        self.action_space = spaces.Box(-DELTA_MAX_RAD, DELTA_MAX_RAD, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)
        self._x = np.zeros(4)
        self._delta_prev = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options and "x0" in options:
            self._x = np.asarray(options["x0"], dtype=np.float64).copy()
        else:
            e_y0 = self.np_random.uniform(-EY0_RANGE_M, EY0_RANGE_M)
            e_psi0 = self.np_random.uniform(-EPSI0_RANGE_RAD, EPSI0_RANGE_RAD)
            self._x = np.array([e_y0, e_psi0, 0.0, 0.0])
        self._delta_prev = 0.0
        return self._x.astype(np.float32), {"state": self._x.copy()}

    def step(self, action):
        a = float(action[0]) if isinstance(action, np.ndarray) else float(np.asarray(action).reshape(-1)[0])
        delta = DELTA_MAX_RAD if a > DELTA_MAX_RAD else -DELTA_MAX_RAD if a < -DELTA_MAX_RAD else a
        x = self._x = self._model.step(self._x, delta)  # a new array each step: safe to hand out in info
        r = reward(x, delta, self._delta_prev)
        self._delta_prev = delta
        return x.astype(np.float32), r, bool(abs(x[0]) > TERMINATE_EY_M), False, {"state": x}


def register_env() -> None:
    """Register `cosim/LateralBicycle-v0` once (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=LateralBicycleEnv, max_episode_steps=MAX_EPISODE_STEPS)
