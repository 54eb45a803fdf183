import numpy as np
import pytest

from controllers.tyre import brush_force, linearise_axle, tyre_model
from controllers.vehicle import (
    VehicleParams,
    continuous_matrices,
    discrete_model,
    steady_state,
    steady_state_steer,
)
from cosim.plant import Plant
from cosim.scenario import PlantConfig

P = VehicleParams()


def test_discrete_matrices_match_the_paper():
    m = discrete_model(P)
    cf = cr = 80000.0
    vx, mass, iz, lf, lr, dt = 15.0, 1600.0, 2500.0, 1.2, 1.6, 0.05
    assert m.A[0, 1] == pytest.approx(dt * vx)
    assert m.A[0, 2] == pytest.approx(dt)
    assert m.A[1, 3] == pytest.approx(dt)
    assert m.A[2, 2] == pytest.approx(1 - dt * (2 * cf + 2 * cr) / (mass * vx))
    assert m.A[2, 3] == pytest.approx(-dt * (vx + (2 * cf * lf - 2 * cr * lr) / (mass * vx)))
    assert m.A[3, 2] == pytest.approx(-dt * (2 * cf * lf - 2 * cr * lr) / (iz * vx))
    assert m.A[3, 3] == pytest.approx(1 - dt * (2 * cf * lf**2 + 2 * cr * lr**2) / (iz * vx))
    np.testing.assert_allclose(m.B, [0, 0, dt * 2 * cf / mass, dt * 2 * cf * lf / iz])
    np.testing.assert_allclose(m.E, [0, -dt * vx, 0, 0])


def test_steady_state_steer_holds_a_curve_in_the_nominal_model():
    kappa = 1 / 100.0
    delta, x_ss = steady_state_steer(P, kappa)
    a_c, b_c, e_c = continuous_matrices(P)
    np.testing.assert_allclose(a_c @ x_ss + b_c * delta + e_c * kappa, 0, atol=1e-12)
    assert delta > 0 and x_ss[0] == 0


def test_brush_tangent_is_the_derivative_and_force_is_consistent():
    c, mu, fz = 160000.0, 0.6, 8000.0
    f_req = 3000.0
    lin = linearise_axle(f_req, c, mu, fz)
    # alpha_ss from the offset: F = c_tan alpha + offset
    alpha_ss = (f_req - lin.force_offset_n) / lin.c_tan_n_per_rad
    assert brush_force(alpha_ss, c, mu, fz) == pytest.approx(f_req, rel=1e-9)
    h = 1e-7
    deriv = (brush_force(alpha_ss + h, c, mu, fz) - brush_force(alpha_ss - h, c, mu, fz)) / (2 * h)
    assert lin.c_tan_n_per_rad == pytest.approx(deriv, rel=1e-5)
    assert lin.c_tan_n_per_rad < c


def test_brush_saturates_beyond_mu_fz():
    lin = linearise_axle(9000.0, 160000.0, 1.0, 8000.0)
    assert lin.saturated and lin.c_tan_n_per_rad == 0 and lin.force_offset_n == 8000.0


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_straight_road_is_the_paper_model_for_any_mu(mu):
    plant = Plant(P, PlantConfig(), np.random.default_rng(0))
    x = np.array([0.2, 0.05, 0.1, -0.02])
    np.testing.assert_array_equal(plant.step(x, 0.03, 0.0, mu), discrete_model(P).step(x, 0.03))


def test_friction_matters_on_a_curve_and_holds_steady_state_force():
    kappa = 1 / 60.0
    dry, wet = tyre_model(P, kappa, 1.0), tyre_model(P, kappa, 0.5)
    assert wet.B[2] < dry.B[2] < discrete_model(P).B[2]
    # at the brush steady state the axle forces are exactly those the curve demands
    for mu, model in ((1.0, dry), (0.5, wet)):
        delta, x_ss = steady_state(model, kappa)
        np.testing.assert_allclose(model.step(x_ss, delta, kappa), x_ss, atol=1e-12)
        alpha_f = delta - (x_ss[2] + P.lf_m * x_ss[3]) / P.vx_mps
        wheelbase = P.lf_m + P.lr_m
        f_req = P.mass_kg * P.vx_mps**2 * kappa * P.lr_m / wheelbase
        fz = P.mass_kg * 9.81 * P.lr_m / wheelbase
        assert brush_force(alpha_f, 2 * P.cf_n_per_rad, mu, fz) == pytest.approx(f_req, rel=1e-6)
    # more steering is needed on the wet curve than the nominal model says
    assert steady_state(wet, kappa)[0] > steady_state(dry, kappa)[0] > steady_state_steer(P, kappa)[0]


def test_stiffness_scale_and_noise():
    rng = np.random.default_rng(1)
    plant = Plant(P, PlantConfig(stiffness_scale=0.8, process_noise_std=(1e-3, 0, 0, 0)), rng)
    x = np.zeros(4)
    x1 = plant.step(x, 0.0)
    assert x1[0] != 0 and np.all(x1[1:] == 0)
    np.testing.assert_allclose(plant.params.cf_n_per_rad, 64000.0)
