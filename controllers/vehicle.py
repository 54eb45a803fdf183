"""The paper's linear lateral bicycle model, Eq. (linmodel), as pure functions.

This is the one copy of the lateral dynamics in the project: the engine's plant
(`cosim.plant`), the MPC's prediction model and the SAC training environment
all step these matrices.

State x = (e_y [m], e_psi [rad], v_y [m/s], r [rad/s]); input delta [rad];
known disturbance: road curvature kappa [1/m], entering e_psi' = r - v_x kappa.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

STATE_NAMES = ("e_y", "e_psi", "v_y", "r")
DELTA_MAX_RAD = 0.4
DELTA_RATE_MAX_RAD = 0.15  # per step, i.e. 3 rad/s at dt = 0.05 s


@dataclass(frozen=True)
class VehicleParams:
    """Table 1 of the paper (SI units)."""

    mass_kg: float = 1600.0
    yaw_inertia_kgm2: float = 2500.0
    lf_m: float = 1.2
    lr_m: float = 1.6
    cf_n_per_rad: float = 80000.0
    cr_n_per_rad: float = 80000.0
    vx_mps: float = 15.0
    dt_s: float = 0.05

    def scaled_stiffness(self, front: float, rear: float | None = None) -> VehicleParams:
        """Same vehicle with cornering stiffnesses scaled (Case D uses 0.8)."""
        rear = front if rear is None else rear
        return replace(self, cf_n_per_rad=self.cf_n_per_rad * front, cr_n_per_rad=self.cr_n_per_rad * rear)


@dataclass(frozen=True)
class DiscreteModel:
    """x_{k+1} = A x_k + B delta_k + E kappa_k + d (forward Euler; d = 0 but for a linearised tyre).

    The system carries its own sample time ``dt_s`` (as python-control's ``sample_system`` does):
    whoever steps it, filters with it or rate-limits against it reads the step from here.
    """

    A: np.ndarray
    B: np.ndarray  # shape (4,)
    E: np.ndarray  # shape (4,)
    dt_s: float
    d: np.ndarray | None = None  # shape (4,): constant force-offset term of an affine tyre linearisation

    def step(self, x: np.ndarray, delta: float, kappa: float = 0.0) -> np.ndarray:
        """One step of Eq. (linmodel) with the curvature disturbance."""
        x_next = np.dot(self.A, x) + self.B * delta  # np.dot: @'s BLAS call without the gufunc set-up
        if kappa:
            x_next += self.E * kappa
        if self.d is not None:
            x_next += self.d
        return x_next


def continuous_matrices(p: VehicleParams, cf_n_per_rad: float | None = None,
                        cr_n_per_rad: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A_c, B_c of the paper and E_c = d(x')/d(kappa) = (0, -v_x, 0, 0).

    ``cf_n_per_rad`` / ``cr_n_per_rad``: stiffnesses in place of ``p``'s (a linearised tyre's), without
    building a second VehicleParams.
    """
    m, iz, lf, lr, vx = p.mass_kg, p.yaw_inertia_kgm2, p.lf_m, p.lr_m, p.vx_mps
    cf = p.cf_n_per_rad if cf_n_per_rad is None else cf_n_per_rad
    cr = p.cr_n_per_rad if cr_n_per_rad is None else cr_n_per_rad
    a_c = np.array(
        [
            [0.0, vx, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, -(2 * cf + 2 * cr) / (m * vx), -vx - (2 * cf * lf - 2 * cr * lr) / (m * vx)],
            [0.0, 0.0, -(2 * cf * lf - 2 * cr * lr) / (iz * vx), -(2 * cf * lf**2 + 2 * cr * lr**2) / (iz * vx)],
        ]
    )
    b_c = np.array([0.0, 0.0, 2 * cf / m, 2 * cf * lf / iz])
    e_c = np.array([0.0, -vx, 0.0, 0.0])
    return a_c, b_c, e_c


def discrete_model(p: VehicleParams, cf_n_per_rad: float | None = None, cr_n_per_rad: float | None = None,
                   d: np.ndarray | None = None) -> DiscreteModel:
    """Forward-Euler discretisation A = I + dt A_c, B = dt B_c, E = dt E_c (Eq. linmodel).

    ``cf_n_per_rad`` / ``cr_n_per_rad`` replace ``p``'s stiffnesses (see :func:`continuous_matrices`);
    ``d`` is the model's constant term.
    """
    a_c, b_c, e_c = continuous_matrices(p, cf_n_per_rad, cr_n_per_rad)
    return DiscreteModel(A=np.eye(4) + p.dt_s * a_c, B=p.dt_s * b_c, E=p.dt_s * e_c, dt_s=p.dt_s, d=d)


def steady_state(model: DiscreteModel, kappa: float) -> tuple[float, np.ndarray]:
    """Steering and state that hold a constant-curvature road with e_y = 0.

    Solves x = A x + B delta + E kappa + d for (e_psi, v_y, r, delta) with e_y = 0
    (for forward Euler this is the continuous-time equilibrium); returns
    (delta_ss, x_ss) with x_ss = (0, e_psi_ss, v_y_ss, r_ss).
    """
    rhs = model.E * kappa + (0.0 if model.d is None else model.d)
    if not np.any(rhs):
        return 0.0, np.zeros(4)
    lhs = np.column_stack([(np.eye(4) - model.A)[:, 1:], -model.B])
    z = np.linalg.solve(lhs, rhs)
    return float(z[3]), np.array([0.0, z[0], z[1], z[2]])


def steady_state_steer(p: VehicleParams, kappa: float) -> tuple[float, np.ndarray]:
    """`steady_state` of the nominal model: the curvature feedforward of the non-predictive controllers."""
    if kappa == 0.0:
        return 0.0, np.zeros(4)
    return CurvatureFeedforward(p)(kappa)


class CurvatureFeedforward:
    """delta_ss(kappa), x_ss(kappa) of the nominal model; both are linear in kappa, so solved once."""

    def __init__(self, p: VehicleParams) -> None:
        self.delta_unit, self.x_unit = steady_state(discrete_model(p), 1.0)

    def __call__(self, kappa: float) -> tuple[float, np.ndarray]:
        return kappa * self.delta_unit, kappa * self.x_unit
