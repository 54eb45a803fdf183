"""`cosim/World-v0`: a gymnasium environment over the whole world (SUMO road, traffic, weather, V2X).

Made from scenario files plus highway-env-style configuration::

    env = gymnasium.make("cosim/World-v0", config={"scenario": ["scenarios/wet_curve.yaml"],
                                                  "overrides": {"road.traffic.vehicles_ahead": 2}})
    env.unwrapped.configure({"initial_state": "scenario"})  # applied at the next reset

Each episode is one scenario draw: a scenario file, one of its episodes (initial-state grid x
repeats) and a seed offset in [0, ``draws``) for SUMO's traffic, the channel and the sensors,
all drawn from the env's `np_random`, so `reset(seed=...)` fixes the whole episode. The world is
the engine's own: `cosim.world.embedded_world` (road + V2X world side + the ego's receiver),
`plant.Plant` (the true plant), stepped in the episode loop's order (advance, V2X, act, plant,
write-back).

Observation: `controllers.sac.world_features` (the paper's four errors, curvature preview, the
V2X world model's friction ahead). Action: steering delta in [-0.4, 0.4] rad. Reward: the paper's
Eq. (reward) on the state the action leads to (`controllers.sac.env.reward`); terminated when
|e_y| > 2.0 m (the paper's training bound), truncated after the scenario's steps (or
``max_episode_steps``). At the end of an episode the road is not advanced: the last observation
takes the curvature one step ahead from the route and the friction of the last V2X step.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from controllers.sac.env import EPSI0_RANGE_RAD, EY0_RANGE_M, TERMINATE_EY_M, reward
from controllers.sac.world_features import N_PREVIEW, OBS_DIM, world_features
from controllers.vehicle import DELTA_MAX_RAD
from cosim.errors import CosimError
from cosim.plant import Plant
from cosim.scenario import EpisodeSpec, Scenario, episode_rng, load_scenario, validate_scenario
from cosim.world import embedded_world

ENV_ID = "cosim/World-v0"


class WorldEnv(gym.Env):
    """Steer the ego through one scenario draw per episode; the world is SUMO + weather + V2X."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, config: dict[str, Any] | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise CosimError(f"render_mode: expected one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = self.default_config()
        self.configure(config or {})
        self.action_space = spaces.Box(-DELTA_MAX_RAD, DELTA_MAX_RAD, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float32)
        self._stack: contextlib.ExitStack | None = None
        self._renderer = None
        self.scenario: Scenario | None = None

    # -- configuration (highway-env style) ------------------------------------------------------
    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """scenario: a file, a list of files, or a scenario mapping; overrides: dotted field -> value."""
        return {
            "scenario": "scenarios/wet_curve.yaml",
            "overrides": {},
            "initial_state": "uniform",  # the paper's training box, or "scenario": the scenario's own x0s
            "draws": 1000,  # seed offsets an episode is drawn from
            "max_episode_steps": None,  # None: the scenario's steps
        }

    def configure(self, config: dict[str, Any]) -> None:
        """Update the configuration (unknown keys are an error); loaded again at the next reset."""
        unknown = set(config) - set(self.default_config())
        if unknown:
            raise CosimError(f"World-v0 config: unknown keys {sorted(unknown)} (expected {sorted(self.config)})")
        if config.get("initial_state", "uniform") not in ("uniform", "scenario"):
            raise CosimError(f"World-v0 config initial_state: expected 'uniform' or 'scenario', "
                             f"got {config['initial_state']!r}")
        self.config.update(config)
        self._scenarios = self._load()

    def _load(self) -> list[Scenario]:
        src = self.config["scenario"]
        sources = src if isinstance(src, list | tuple) else [src]
        sets = [f"{k}={json.dumps(v)}" for k, v in dict(self.config["overrides"]).items()]
        out = []
        for item in sources:
            if isinstance(item, dict):
                data = dict(item)
                data.setdefault("name", "world")
                from cosim.scenario import apply_override

                for s in sets:
                    apply_override(data, s)
                out.append(validate_scenario(data, source="World-v0 config scenario"))
            else:
                out.append(load_scenario(Path(item), sets))
        if not out:
            raise CosimError("World-v0 config scenario: expected at least one scenario")
        return out

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """options: ``x0`` (4 floats), ``scenario`` (index), ``episode`` (index), ``draw`` (seed offset)."""
        super().reset(seed=seed)
        self._close_episode()
        options = options or {}
        rng = self.np_random
        i = int(options.get("scenario", rng.integers(len(self._scenarios))))
        scenario = self.scenario = self._scenarios[i]
        specs = scenario.episodes()
        base = specs[int(options.get("episode", rng.integers(len(specs))))]
        draw = int(options.get("draw", rng.integers(self.config["draws"])))
        if "x0" in options:
            x0 = tuple(float(v) for v in options["x0"])
        elif self.config["initial_state"] == "uniform":
            x0 = (rng.uniform(-EY0_RANGE_M, EY0_RANGE_M), rng.uniform(-EPSI0_RANGE_RAD, EPSI0_RANGE_RAD), 0.0, 0.0)
        else:
            x0 = base.x0
        self.episode_spec = EpisodeSpec(base.index, x0, base.seed + draw)
        self._steps = int(self.config["max_episode_steps"] or scenario.n_steps)
        self._ds_m = scenario.vehicle.vx_mps * scenario.dt_s
        self._start(scenario)
        self._x = np.array(x0, dtype=float)
        self._delta_prev = 0.0
        self._k = 0
        self._advance()
        self.last_delta = 0.0
        obs = world_features(self._x, self._preview, self._friction)
        return obs, self._info()

    def step(self, action):
        if self._stack is None:
            raise CosimError("World-v0: call reset() before step()")
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        delta = DELTA_MAX_RAD if a > DELTA_MAX_RAD else -DELTA_MAX_RAD if a < -DELTA_MAX_RAD else a
        sample = self._sample
        x = self._x = self._plant.step(self._x, delta, sample.kappa, sample.mu_true, sample.s_m)
        r = reward(x, delta, self._delta_prev)
        self._delta_prev = self.last_delta = delta
        self._road.write_back(x)
        self._k += 1
        terminated = bool(abs(x[0]) > TERMINATE_EY_M)
        truncated = self._k >= self._steps
        if terminated or truncated:
            self._preview = self._road.preview(sample.s_m + self._ds_m, N_PREVIEW)
        else:
            self._advance()
        obs = world_features(x, self._preview, self._friction)
        return obs, r, terminated, bool(truncated and not terminated), self._info()

    def render(self):
        if self.render_mode != "rgb_array" or self._stack is None:
            return None
        if self._renderer is None:
            from cosim.render import renderer_for_env

            self._renderer = renderer_for_env(self)
        return self._renderer.env_frame(self)

    def close(self) -> None:
        self._close_episode()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- the world, from the engine's pieces ------------------------------------------------------
    def _start(self, scenario: Scenario) -> None:
        stack = contextlib.ExitStack()
        try:
            world = embedded_world(scenario, self.episode_spec, stack)
        except BaseException:
            stack.close()
            raise
        self._stack, self._road, self._link = stack, world.road, world.v2x
        self._plant = Plant(scenario.params(), scenario.plant, episode_rng(self.episode_spec),
                            getattr(world.road, "mu_at", None))
        self._renderer_route_reset()

    def _renderer_route_reset(self) -> None:
        if self._renderer is not None:  # a new episode may be another road
            self._renderer.close()
            self._renderer = None

    def _advance(self) -> None:
        sample = self._sample = self._road.advance(self._k)
        self._v2x = self._link.step(self._k, sample.t_s, sample.s_m) if self._link is not None else None
        self._friction = self._v2x.friction_ahead if self._v2x is not None else None
        self._preview = self._road.preview(sample.s_m, N_PREVIEW)

    def _info(self) -> dict[str, Any]:
        s = self._sample
        info = {"t_s": self._k * self.scenario.dt_s, "s_m": s.s_m, "kappa": s.kappa, "mu_true": s.mu_true,
                "state": self._x.copy(), "scenario": self.scenario.name, "seed": self.episode_spec.seed}
        if self._v2x is not None:
            info.update({k: v for k, v in self._v2x.trace.items() if v == v})  # NaN (no estimate): left out
        return info

    def _close_episode(self) -> None:
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()


def register_env() -> None:
    """Register `cosim/World-v0` once (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=WorldEnv)
