"""The true plant: the paper's bicycle model (Eq. linmodel) stepped with the road and the surface.

x_{k+1} = A(p_k) x_k + B(p_k) delta_k + E kappa_k + d(p_k) + w_k, where p_k are the
true tyre parameters at the ego's position (brush linearisation of `controllers.tyre`, or
a declared stiffness scale), d the brush force offset (zero on straight roads) and
w_k ~ N(0, diag(sigma^2)) the process noise of the paper's Case C.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from controllers.tyre import tyre_model
from controllers.vehicle import DiscreteModel, VehicleParams, discrete_model
from cosim.scenario import PlantConfig


@lru_cache(maxsize=4096)
def _model(params: VehicleParams) -> DiscreteModel:
    return discrete_model(params)


class Plant:
    """Steps the lateral error state of the ego on the true road."""

    def __init__(self, params: VehicleParams, config: PlantConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.params = params.scaled_stiffness(config.stiffness_scale) if config.stiffness_scale != 1.0 else params
        self._base = _model(self.params)
        self._sigma = np.asarray(config.process_noise_std, dtype=float)
        self._noisy = bool(np.any(self._sigma > 0))
        self._rng = rng

    def model_at(self, kappa: float, mu: float) -> DiscreteModel:
        """True local model at curvature kappa and friction mu."""
        if kappa == 0.0 or self.config.tyre == "linear":
            return self._base
        return tyre_model(self.params, kappa, mu)

    def step(self, x: np.ndarray, delta: float, kappa: float = 0.0, mu: float = 1.0) -> np.ndarray:
        x_next = self.model_at(kappa, mu).step(x, delta, kappa)
        if self._noisy:
            x_next = x_next + self._rng.standard_normal(4) * self._sigma
        return x_next
