"""Friction -> tyre: a brush (Fiala) axle linearised at the slip the curve demands.

Friction does not change cornering stiffness at small slip; it caps the force.
For an axle of cornering stiffness C (both tyres) and load F_z the brush model with
a parabolic pressure distribution gives, below full sliding,

    F_y(alpha) = mu F_z (1 - (1 - u)^3),   u = C |alpha| / (3 mu F_z) < 1,
    dF_y/dalpha = C (1 - u)^2,

and F_y = mu F_z sign(alpha) once u >= 1. A steady curve of curvature kappa at
speed v_x demands F_req = m v_x^2 kappa l_r / L at the front axle and
m v_x^2 kappa l_f / L at the rear; with phi = |F_req| / (mu F_z),

    1 - u = (1 - phi)^(1/3),   C_tan = C (1 - phi)^(2/3).

The plant (and the V2X-adapted MPC's prediction model) use the affine
linearisation F_y ~ F_ss + C_tan (alpha - alpha_ss): the perturbation dynamics
see the tangent stiffness C_tan, the steady state sees the true brush force.
On a straight road (phi = 0) C_tan = C for any mu: the paper's
model exactly. When phi >= 1 the curve cannot be held: the axle saturates
(C_tan = 0, F_y = mu F_z).
"""

from __future__ import annotations

import math
from functools import lru_cache

import msgspec
import numpy as np

from controllers.vehicle import DiscreteModel, VehicleParams, discrete_model

GRAVITY_MPS2 = 9.81


class AxleLinearisation(msgspec.Struct, frozen=True):
    """F_y ~ c_tan * alpha + force_offset_n, valid around the steady-state slip."""

    c_tan_n_per_rad: float
    force_offset_n: float
    saturated: bool


def brush_force(alpha_rad: float, c_n_per_rad: float, mu: float, fz_n: float) -> float:
    """Lateral force of a brush axle at slip alpha (positive force for positive slip)."""
    if mu <= 0.0:
        return 0.0
    cap = mu * fz_n
    u = c_n_per_rad * abs(alpha_rad) / (3.0 * cap)
    f = cap if u >= 1.0 else cap * (1.0 - (1.0 - u) ** 3)
    return math.copysign(f, alpha_rad)


def linearise_axle(force_req_n: float, c_n_per_rad: float, mu: float, fz_n: float) -> AxleLinearisation:
    """Tangent stiffness and force offset of a brush axle carrying the steady force `force_req_n`."""
    if force_req_n == 0.0:
        return AxleLinearisation(c_n_per_rad, 0.0, False)
    cap = mu * fz_n
    phi = abs(force_req_n) / cap if cap > 0 else math.inf
    if phi >= 1.0:
        return AxleLinearisation(0.0, math.copysign(cap, force_req_n), True)
    one_minus_u = (1.0 - phi) ** (1.0 / 3.0)
    alpha_ss = math.copysign(3.0 * cap * (1.0 - one_minus_u) / c_n_per_rad, force_req_n)
    c_tan = c_n_per_rad * one_minus_u**2
    return AxleLinearisation(c_tan, force_req_n - c_tan * alpha_ss, False)


@lru_cache(maxsize=8192)
def tyre_model(p: VehicleParams, kappa: float, mu: float) -> DiscreteModel:
    """The bicycle model with brush axles linearised at the cornering steady state of curvature kappa.

    A, B use the tangent stiffnesses; d carries the force offsets, dt (0, 0, (F_f + F_r)/m,
    (l_f F_f - l_r F_r)/I_z), so that the model's steady state is the brush tyre's.
    """
    wheelbase = p.lf_m + p.lr_m
    lateral_force = p.mass_kg * p.vx_mps**2 * kappa
    fz_front = p.mass_kg * GRAVITY_MPS2 * p.lr_m / wheelbase
    fz_rear = p.mass_kg * GRAVITY_MPS2 * p.lf_m / wheelbase
    # the paper's C_f, C_r are per tyre: an axle has 2 C
    front = linearise_axle(lateral_force * p.lr_m / wheelbase, 2 * p.cf_n_per_rad, mu, fz_front)
    rear = linearise_axle(lateral_force * p.lf_m / wheelbase, 2 * p.cr_n_per_rad, mu, fz_rear)
    f_f, f_r = front.force_offset_n, rear.force_offset_n
    d = p.dt_s * np.array([0.0, 0.0, (f_f + f_r) / p.mass_kg, (p.lf_m * f_f - p.lr_m * f_r) / p.yaw_inertia_kgm2])
    return discrete_model(p, front.c_tan_n_per_rad / 2, rear.c_tan_n_per_rad / 2, d)
