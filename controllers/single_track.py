"""Nonlinear single-track (bicycle) model in road-frame coordinates, brush tyres, RK4 (pure functions).

The validation plant of the paper's Limitations (L2) and Path forward: tyre-curve
saturation and friction effects, which the linear bicycle of Eq. (linmodel) omits.
The state is the linear model's x = (e_y [m], e_psi [rad], v_y [m/s], r [rad/s]);
the longitudinal speed v_x is held constant (the ego's speed controller: SUMO moves
the ego at v_x), so the force component F_yf sin(delta) along the body axis is
absorbed by the drive and does not enter.

Slip angles from the full kinematics (no small-angle approximation)::

    alpha_f = delta - atan((v_y + l_f r) / v_x),    alpha_r = -atan((v_y - l_r r) / v_x)

Brush (Fiala) axle forces, `controllers.tyre.brush_force`, axle stiffness 2 C (the
paper's C_f, C_r are per tyre), saturating at mu F_z with the static axle loads::

    F_zf = m g l_r / L,   F_zr = m g l_f / L,   L = l_f + l_r
    F_yf = brush(alpha_f; 2 C_f, mu_f, F_zf),   F_yr = brush(alpha_r; 2 C_r, mu_r, F_zr)

Body dynamics and road-frame kinematics (kappa > 0 a left bend, e_y > 0 left of the
path, e_psi the heading relative to the path tangent)::

    v_y' = (F_yf cos(delta) + F_yr) / m - v_x r
    r'   = (l_f F_yf cos(delta) - l_r F_yr) / I_z
    s'   = (v_x cos(e_psi) - v_y sin(e_psi)) / (1 - kappa e_y)
    e_y' = v_y cos(e_psi) + v_x sin(e_psi)
    e_psi' = r - kappa s'

Linearised at x = 0, delta = 0, kappa = 0 with unsaturated tyres these are exactly the
continuous A_c, B_c, E_c of `controllers.vehicle` (the paper's model before its
forward-Euler step). Over one control step dt the steering delta, the curvature kappa
and the axle frictions are held (zero-order hold) and the state is integrated with
``substeps`` classical RK4 steps of h = dt / substeps. The arc length s is not a state
here: the route position is the road's (the ego moves along it at v_x); s' enters only
through kappa s' in e_psi'. Plain floats and `math` throughout: one 0.05 s step with two
sub-steps costs about 10 µs of CPU (benchmarks/bench_plant.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.tyre import GRAVITY_MPS2, brush_force
from controllers.vehicle import VehicleParams

DEFAULT_SUBSTEPS = 2  # h = 25 ms: RK4 with h |lambda| <= 0.45 on the fastest mode at 15 m/s


@dataclass(frozen=True)
class SingleTrack:
    """Constants of the single-track model of one vehicle (Table 1), precomputed once.

    Parameters
    ----------
    params
        The vehicle (its ``dt_s`` is the control step; its ``vx_mps`` the held speed).
    substeps
        RK4 sub-steps per control step (>= 1).
    """

    params: VehicleParams
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self) -> None:
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps}")
        p = self.params
        fzf, fzr = self.axle_loads_n
        consts = (p.vx_mps, p.lf_m, p.lr_m, 2.0 * p.cf_n_per_rad, 2.0 * p.cr_n_per_rad, fzf, fzr,
                  1.0 / p.mass_kg, 1.0 / p.yaw_inertia_kgm2)
        object.__setattr__(self, "_consts", consts)  # frozen: the constants of every derivative call

    @property
    def axle_loads_n(self) -> tuple[float, float]:
        """Static (F_zf, F_zr) in N."""
        p = self.params
        wheelbase = p.lf_m + p.lr_m
        weight = p.mass_kg * GRAVITY_MPS2
        return weight * p.lr_m / wheelbase, weight * p.lf_m / wheelbase

    def derivative(
        self, x: tuple[float, float, float, float], delta: float, kappa: float, mu_f: float, mu_r: float
    ) -> tuple[float, float, float, float]:
        """(e_y', e_psi', v_y', r') of the equations in the module docstring."""
        return _derivative(x[0], x[1], x[2], x[3], delta, kappa, math.cos(delta), mu_f, mu_r, *self._consts)

    def step(
        self, x: tuple[float, float, float, float], delta: float, kappa: float = 0.0,
        mu_f: float = 1.0, mu_r: float = 1.0,
    ) -> tuple[float, float, float, float]:
        """x(t + dt) from x(t) with delta, kappa, mu_f, mu_r held over the step (RK4 sub-steps)."""
        n = self.substeps
        h = self.params.dt_s / n
        args = (delta, kappa, math.cos(delta), mu_f, mu_r, *self._consts)
        ey, ep, vy, r = x
        for _ in range(n):
            k1 = _derivative(ey, ep, vy, r, *args)
            k2 = _derivative(ey + 0.5 * h * k1[0], ep + 0.5 * h * k1[1], vy + 0.5 * h * k1[2], r + 0.5 * h * k1[3],
                             *args)
            k3 = _derivative(ey + 0.5 * h * k2[0], ep + 0.5 * h * k2[1], vy + 0.5 * h * k2[2], r + 0.5 * h * k2[3],
                             *args)
            k4 = _derivative(ey + h * k3[0], ep + h * k3[1], vy + h * k3[2], r + h * k3[3], *args)
            w = h / 6.0
            ey += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            ep += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            vy += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            r += w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        return ey, ep, vy, r


def _derivative(
    ey: float, ep: float, vy: float, r: float, delta: float, kappa: float, cos_delta: float, mu_f: float,
    mu_r: float, vx: float, lf: float, lr: float, cf_axle: float, cr_axle: float, fzf: float, fzr: float,
    inv_m: float, inv_iz: float,
) -> tuple[float, float, float, float]:
    alpha_f = delta - math.atan((vy + lf * r) / vx)
    alpha_r = -math.atan((vy - lr * r) / vx)
    fyf = brush_force(alpha_f, cf_axle, mu_f, fzf) * cos_delta
    fyr = brush_force(alpha_r, cr_axle, mu_r, fzr)
    sin_ep, cos_ep = math.sin(ep), math.cos(ep)
    s_dot = (vx * cos_ep - vy * sin_ep) / (1.0 - kappa * ey)
    return (vy * cos_ep + vx * sin_ep, r - kappa * s_dot, (fyf + fyr) * inv_m - vx * r,
            (lf * fyf - lr * fyr) * inv_iz)


def understeer_gradient(p: VehicleParams) -> float:
    """K = m / L (l_r / C_f,axle - l_f / C_r,axle) in rad / (m/s^2), axle stiffness 2 C (textbook, e.g. Rajamani)."""
    wheelbase = p.lf_m + p.lr_m
    return p.mass_kg / wheelbase * (p.lr_m / (2.0 * p.cf_n_per_rad) - p.lf_m / (2.0 * p.cr_n_per_rad))


def steady_yaw_rate(p: VehicleParams, delta: float) -> float:
    """Steady-state yaw rate of a step steer, r = v_x delta / (L + K v_x^2) (linear tyres)."""
    return p.vx_mps * delta / (p.lf_m + p.lr_m + understeer_gradient(p) * p.vx_mps**2)
