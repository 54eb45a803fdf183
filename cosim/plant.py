"""The true plant: the paper's bicycle model (Eq. linmodel) stepped with the road and the surface.

x_{k+1} = A(p_k) x_k + B(p_k) delta_k + E kappa_k + d(p_k) + w_k, where p_k are the
true tyre parameters at the ego's position (brush linearisation of `controllers.tyre`, or
a declared stiffness scale), d the brush force offset (zero on straight roads) and
w_k ~ N(0, diag(sigma^2)) the process noise of the paper's Case C.

`plant.model: nonlinear` steps `controllers.single_track` instead (brush axles saturating at
mu F_z, full slip kinematics, road-frame kinematics, RK4 sub-steps), with the friction of the
lane under each axle, mu_f = mu(s + l_f) and mu_r = mu(s - l_r), from the road's `mu_at`;
a road without it (split mode's remote road) gives both axles the friction under the ego.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from controllers.single_track import SingleTrack
from controllers.tyre import tyre_model
from controllers.vehicle import DiscreteModel, VehicleParams, discrete_model
from cosim.scenario import PlantConfig


@lru_cache(maxsize=4096)
def _model(params: VehicleParams) -> DiscreteModel:
    return discrete_model(params)


class Plant:
    """Steps the lateral error state of the ego on the true road."""

    def __init__(self, params: VehicleParams, config: PlantConfig, rng: np.random.Generator,
                 mu_at: Callable[[float], float] | None = None) -> None:
        self.config = config
        self.params = params.scaled_stiffness(config.stiffness_scale) if config.stiffness_scale != 1.0 else params
        self._base = _model(self.params)
        self._track = SingleTrack(self.params, config.substeps) if config.model == "nonlinear" else None
        self._mu_at = mu_at  # the road's friction at a route position (nonlinear model only)
        self._sigma = np.asarray(config.process_noise_std, dtype=float)
        self._noisy = bool(np.any(self._sigma > 0))
        self._rng = rng

    def model_at(self, kappa: float, mu: float) -> DiscreteModel:
        """True local model at curvature kappa and friction mu."""
        if kappa == 0.0 or self.config.tyre == "linear":
            return self._base
        return tyre_model(self.params, kappa, mu)

    def step(self, x: np.ndarray, delta: float, kappa: float = 0.0, mu: float = 1.0, s_m: float = 0.0) -> np.ndarray:
        """x_{k+1}; `mu` is the friction under the ego, `s_m` its route position (the nonlinear model's axles)."""
        if self._track is not None:
            p, mu_at = self.params, self._mu_at
            mu_f, mu_r = (mu, mu) if mu_at is None else (mu_at(s_m + p.lf_m), mu_at(s_m - p.lr_m))
            x_next = np.array(self._track.step((float(x[0]), float(x[1]), float(x[2]), float(x[3])),
                                               float(delta), float(kappa), mu_f, mu_r))
        else:
            x_next = self.model_at(kappa, mu).step(x, delta, kappa)
        if self._noisy:
            x_next = x_next + self._rng.standard_normal(4) * self._sigma
        return x_next
