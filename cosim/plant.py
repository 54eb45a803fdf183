"""The true plant: the paper's bicycle model (Eq. linmodel) stepped with the road and the surface.

x_{k+1} = A(p_k) x_k + B(p_k) delta_k + E kappa_k + d(p_k) + w_k, where p_k are the
true tyre parameters at the ego's position (brush linearisation of `cosim.tyre`, or
a declared stiffness scale), d the brush force offset (zero on straight roads) and
w_k ~ N(0, diag(sigma^2)) the process noise of the paper's Case C.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from controllers.vehicle import DiscreteModel, VehicleParams, discrete_model
from cosim.scenario import PlantConfig
from cosim.tyre import GRAVITY_MPS2, linearise_axle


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

    def model_at(self, kappa: float, mu: float) -> tuple[DiscreteModel, np.ndarray | None]:
        """True local model and force-offset step term at curvature kappa and friction mu."""
        if kappa == 0.0 or self.config.tyre == "linear":
            return self._base, None
        return tyre_model(self.params, kappa, mu)

    def step(self, x: np.ndarray, delta: float, kappa: float = 0.0, mu: float = 1.0) -> np.ndarray:
        model, offset = self.model_at(kappa, mu)
        x_next = model.step(x, delta, kappa)
        if offset is not None:
            x_next = x_next + offset
        if self._noisy:
            x_next = x_next + self._rng.standard_normal(4) * self._sigma
        return x_next


def tyre_model(p: VehicleParams, kappa: float, mu: float) -> tuple[DiscreteModel, np.ndarray]:
    """Brush-axle linearisation at the cornering steady state of curvature kappa (see cosim.tyre)."""
    wheelbase = p.lf_m + p.lr_m
    lateral_force = p.mass_kg * p.vx_mps**2 * kappa
    fz_front = p.mass_kg * GRAVITY_MPS2 * p.lr_m / wheelbase
    fz_rear = p.mass_kg * GRAVITY_MPS2 * p.lf_m / wheelbase
    # the paper's C_f, C_r are per tyre: an axle has 2 C
    front = linearise_axle(lateral_force * p.lr_m / wheelbase, 2 * p.cf_n_per_rad, mu, fz_front)
    rear = linearise_axle(lateral_force * p.lf_m / wheelbase, 2 * p.cr_n_per_rad, mu, fz_rear)
    local = replace(p, cf_n_per_rad=front.c_tan_n_per_rad / 2, cr_n_per_rad=rear.c_tan_n_per_rad / 2)
    model = discrete_model(local)
    f_f, f_r = front.force_offset_n, rear.force_offset_n
    offset = p.dt_s * np.array([0.0, 0.0, (f_f + f_r) / p.mass_kg, (p.lf_m * f_f - p.lr_m * f_r) / p.yaw_inertia_kgm2])
    return model, offset
