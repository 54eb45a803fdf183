"""The nonlinear single-track plant (controllers.single_track, plant.model: nonlinear)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from controllers.base import Observation
from controllers.single_track import SingleTrack, steady_yaw_rate, understeer_gradient
from controllers.tyre import GRAVITY_MPS2
from controllers.vehicle import VehicleParams, continuous_matrices
from cosim.episode import build_controller, run_episode
from cosim.metrics import episode_metrics
from cosim.plant import Plant
from cosim.scenario import PlantConfig, validate_scenario

P = VehicleParams()


def _jacobian(track: SingleTrack, i: int, h: float = 1e-7) -> np.ndarray:
    """d(x')/d(z_i) at rest, z = (e_y, e_psi, v_y, r, delta, kappa), central differences."""
    def f(z):
        return np.array(track.derivative(tuple(z[:4]), z[4], z[5], 1.0, 1.0))
    dz = np.zeros(6)
    dz[i] = h
    return (f(dz) - f(-dz)) / (2 * h)


def test_linearisation_at_rest_is_the_papers_continuous_model():
    track = SingleTrack(P)
    a_c, b_c, e_c = continuous_matrices(P)
    jac = np.column_stack([_jacobian(track, i) for i in range(6)])
    np.testing.assert_allclose(jac[:, :4], a_c, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(jac[:, 4], b_c, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(jac[:, 5], e_c, rtol=1e-6, atol=1e-6)


def test_two_substeps_are_converged_on_a_saturating_transient():
    x0 = (0.2, 0.05, 0.0, 0.0)
    coarse, fine = SingleTrack(P, 2), SingleTrack(P, 32)
    xc = xf = x0
    for k in range(60):
        delta = 0.15 * np.sin(0.4 * k)  # front slip up to ~0.15 rad: the brush axle near full sliding
        xc, xf = coarse.step(xc, delta, 0.01, 1.0, 0.8), fine.step(xf, delta, 0.01, 1.0, 0.8)
    np.testing.assert_allclose(xc, xf, rtol=1e-4, atol=1e-5)


def test_substeps_must_be_a_positive_integer():
    with pytest.raises(ValueError, match="substeps"):
        SingleTrack(P, 0)


def _nominal_mpc_rmse(scale: float, step) -> float:
    """The nominal MPC episode (x0 scaled) on a plant `step(x, delta)`: RMSE over x_1..x_400."""
    scenario = validate_scenario({"name": "n", "controller": {"kind": "mpc"}})
    controller = build_controller(scenario)
    controller.reset()
    x, delta_prev, e_y, deltas = scale * np.array([0.2, 0.05, 0.0, 0.0]), 0.0, [], []
    for _ in range(scenario.n_steps):
        delta, _ = controller.act(Observation(x=x, delta_prev_rad=delta_prev, kappa_preview=np.zeros(15),
                                              lam=12.0, mu_estimate=None))
        x = step(x, delta)
        delta_prev = delta
        e_y.append(x[0])
        deltas.append(delta)
    return episode_metrics(np.array(e_y), np.array(deltas))["rmse_ey"]


def test_small_slip_nominal_episode_agrees_with_the_linear_model_within_1_percent():
    """x0 / 100 (front slip <= 2 mrad), dry straight road, through the engine.

    The reference is the paper's linear model sampled exactly (zero-order hold): the RK4 plant
    integrates the continuous equations, so the paper's forward-Euler A, B differ from both by
    their discretisation error (~11 % of this RMSE, measured below) whatever the slip.
    """
    scale = 0.01
    scenario = validate_scenario({"name": "n", "plant": {"model": "nonlinear"},
                                  "initial_state": {"e_y": 0.2 * scale, "e_psi": 0.05 * scale}})
    nonlinear = run_episode(scenario, scenario.episodes()[0]).metrics["rmse_ey"]
    a_c, b_c, _ = continuous_matrices(P)
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = a_c, b_c
    phi = expm(aug * P.dt_s)
    zoh = _nominal_mpc_rmse(scale, lambda x, d: phi[:4, :4] @ x + phi[:4, 4] * d)
    assert nonlinear == pytest.approx(zoh, rel=0.01)
    linear = run_episode(validate_scenario({**scenario.model_dump(mode="json"), "plant": {}}),
                         scenario.episodes()[0]).metrics["rmse_ey"]
    assert linear == pytest.approx(1.126 * zoh, rel=0.01)  # the forward-Euler plant's own error


@pytest.mark.parametrize("speed_mps", [10.0, 15.0, 25.0])
def test_step_steer_gives_the_textbook_understeer_yaw_rate(speed_mps):
    """r_ss = v delta / (L + K v^2), K = m/L (l_r/C_f - l_f/C_r) with axle stiffnesses (small slip)."""
    p = replace(P, vx_mps=speed_mps)
    track = SingleTrack(p)
    delta = 0.002
    x = (0.0, 0.0, 0.0, 0.0)
    for _ in range(200):  # 10 s: the yaw mode settles in < 1 s
        x = track.step(x, delta)
    assert understeer_gradient(P) == pytest.approx(1600 / 2.8 * (1.6 - 1.2) / 160000.0)
    assert understeer_gradient(P) > 0  # l_r > l_f with equal stiffness: an understeering car
    assert x[3] == pytest.approx(steady_yaw_rate(p, delta), rel=0.01)
    assert x[3] < speed_mps * delta / (P.lf_m + P.lr_m)  # less than neutral steer


def test_large_step_steer_understeers_more_and_saturates_at_mu_g():
    track = SingleTrack(P)
    yaw = {}
    for delta in (0.01, 0.05, 0.2):
        x = (0.0, 0.0, 0.0, 0.0)
        for _ in range(200):
            x = track.step(x, delta, 0.0, 0.3, 0.3)
        yaw[delta] = x[3]
    assert yaw[0.01] / steady_yaw_rate(P, 0.01) > yaw[0.05] / steady_yaw_rate(P, 0.05)  # brush: more understeer
    assert P.vx_mps * yaw[0.2] <= 0.3 * GRAVITY_MPS2 * (1 + 1e-9)  # lateral acceleration capped by mu g


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(ey=finite.filter(lambda v: abs(v) < 5), ep=finite.filter(lambda v: abs(v) < 1),
       vy=finite.filter(lambda v: abs(v) < 10), r=finite.filter(lambda v: abs(v) < 2),
       delta=st.floats(-0.4, 0.4), mu_f=st.floats(0.0, 1.2), mu_r=st.floats(0.0, 1.2))
def test_lateral_acceleration_never_exceeds_the_friction_of_the_axles(ey, ep, vy, r, delta, mu_f, mu_r):
    track = SingleTrack(P)
    d = track.derivative((ey, ep, vy, r), delta, 0.0, mu_f, mu_r)
    fzf, fzr = track.axle_loads_n
    lateral_acc = d[2] + P.vx_mps * r  # (F_yf cos delta + F_yr) / m
    assert abs(lateral_acc) <= (mu_f * fzf + mu_r * fzr) / P.mass_kg * (1 + 1e-12) + 1e-12


def test_a_curve_demanding_more_than_mu_g_cannot_be_held_by_any_constant_steer():
    """v^2 kappa = 3.75 m/s^2 > mu g = 2.94 m/s^2: whatever the steering, e_y grows past 1 m."""
    track = SingleTrack(P)
    kappa, mu = 1 / 60.0, 0.3
    assert P.vx_mps**2 * kappa > mu * GRAVITY_MPS2
    for delta in np.linspace(-0.4, 0.4, 81):
        x = (0.0, 0.0, 0.0, 0.0)
        for _ in range(200):
            x = track.step(x, float(delta), kappa, mu, mu)
        assert abs(x[0]) > 1.0, delta


def test_engine_plant_nonlinear_uses_the_road_friction_under_each_axle():
    frictions = []

    def mu_at(s_m: float) -> float:
        frictions.append(s_m)
        return 1.0 if s_m < 100.0 else 0.2

    plant = Plant(P, PlantConfig(model="nonlinear"), np.random.default_rng(0), mu_at)
    x = np.array([0.0, 0.0, 0.0, 0.0])
    x_split = plant.step(x, 0.1, 0.0, 1.0, 99.0)  # front axle (s + l_f) on the icy side, rear on the dry
    assert frictions == [99.0 + P.lf_m, 99.0 - P.lr_m]
    x_dry = Plant(P, PlantConfig(model="nonlinear"), np.random.default_rng(0), lambda s: 1.0).step(x, 0.1)
    expected = SingleTrack(P).step((0.0, 0.0, 0.0, 0.0), 0.1, 0.0, 0.2, 1.0)
    np.testing.assert_allclose(x_split, expected, rtol=1e-15)
    assert abs(x_split[3]) < abs(x_dry[3])  # less front grip: less yaw


def test_linear_stays_the_default_plant():
    assert PlantConfig().model == "linear"


@pytest.mark.parametrize(("field", "value"), [("model", "quadratic"), ("substeps", 0)])
def test_a_bad_plant_model_field_is_one_error_line_naming_it(field, value):
    from cosim.errors import CosimError

    with pytest.raises(CosimError, match=rf"field plant\.{field}"):
        validate_scenario({"name": "n", "plant": {field: value}})


def test_the_nonlinear_episode_is_deterministic():
    scenario = validate_scenario({"name": "n", "plant": {"model": "nonlinear"}, "controller": {"kind": "hybrid"}})
    a, b = (run_episode(scenario, scenario.episodes()[0]).trace for _ in range(2))
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
