"""Deterministic SAC action in numpy from the exported actor.

delta = low + (tanh(mu_theta(s)) + 1) (high - low) / 2, with mu_theta the
actor's mean path (two ReLU layers of 256, linear head), as SB3's
`predict(obs, deterministic=True)` computes it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.sac.checkpoints import load_actor_arrays, weights_path


class SacActor:
    """Numpy forward pass of the deterministic SAC policy."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        # float64 copies: one matvec per layer, no dtype conversions in the hot path
        self._w = [np.ascontiguousarray(arrays[f"w{i}"], dtype=np.float64) for i in range(3)]
        self._b = [np.asarray(arrays[f"b{i}"], dtype=np.float64) for i in range(3)]
        # the bounds are stored as float32 (-0.4 -> -0.4000000059...): take the value they stand for
        self.low = float(np.format_float_positional(np.float32(arrays["action_low"][0])))
        self.high = float(np.format_float_positional(np.float32(arrays["action_high"][0])))

    @classmethod
    def from_file(cls, path: Path) -> SacActor:
        return cls(load_actor_arrays(path))

    @classmethod
    def for_seed(cls, seed: int, weights_dir: Path | None = None) -> SacActor:
        return cls.from_file(weights_path(seed, weights_dir))

    def act(self, obs: np.ndarray) -> float:
        """Deterministic steering [rad] for the observation (e_y, e_psi, v_y, r)."""
        # SB3 feeds float32 observations: round the same way before the float64 pass
        h = np.asarray(obs, dtype=np.float32).astype(np.float64)
        w, b = self._w, self._b
        h = np.maximum(np.dot(w[0], h) + b[0], 0.0)  # np.dot: @'s BLAS call without the gufunc set-up
        h = np.maximum(np.dot(w[1], h) + b[1], 0.0)
        u = float(np.tanh(np.dot(w[2], h) + b[2])[0])  # the rest in python floats: the same IEEE operations
        delta = self.low + (u + 1.0) * (self.high - self.low) / 2.0
        return min(max(delta, self.low), self.high)
