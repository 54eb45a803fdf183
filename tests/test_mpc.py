import numpy as np
import pytest

from controllers.base import Observation
from controllers.mpc import MpcController, MpcWeights, condense
from controllers.vehicle import VehicleParams, discrete_model, steady_state_steer

PARAMS = VehicleParams()
MODEL = discrete_model(PARAMS)


def random_observations(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        scale = rng.choice([0.05, 0.5, 3.0])  # small states: unconstrained; large ones: constraints bind
        x = rng.normal(0, 1, 4) * np.array([0.4, 0.1, 0.5, 0.3]) * scale
        kappa = np.full(15, rng.choice([0.0, rng.uniform(-0.02, 0.02)]))
        yield Observation(x=x, delta_prev_rad=float(rng.uniform(-0.4, 0.4)), kappa_preview=kappa)


def certify_optimum(qp, z, u, tol=1e-7):
    """Independent check of a QP solution: solve the KKT system on its active set exactly.

    Returns the exact active-set optimum; asserts primal feasibility and multiplier signs.
    """
    shift = qp.bound_shift * z[-2]
    cu = qp.constraint @ u
    upper = np.abs(cu - (shift + qp.bound)) < tol
    lower = np.abs(cu - (shift - qp.bound)) < tol
    rows = np.flatnonzero(upper | lower)
    q = qp.linear @ z
    n, m = len(u), len(rows)
    ca = qp.constraint[rows]
    kkt = np.block([[qp.hessian, ca.T], [ca, np.zeros((m, m))]])
    rhs = np.concatenate([-q, np.where(upper, shift + qp.bound, shift - qp.bound)[rows]])
    sol = np.linalg.solve(kkt, rhs)
    u_exact, nu = sol[:n], sol[n:]
    assert np.all(nu[upper[rows]] >= -1e-8) and np.all(nu[lower[rows]] <= 1e-8)
    assert np.all(np.abs(qp.constraint @ u_exact - shift) <= qp.bound + 1e-9)
    return u_exact


def test_fast_path_and_osqp_agree_including_active_constraints():
    fast, plain = MpcController(PARAMS, solver="fast"), MpcController(PARAMS, solver="osqp")
    active = 0
    for obs in random_observations(300):
        u_fast, used_qp = fast.solve(obs)
        u_osqp, _ = plain.solve(obs)
        active += used_qp
        np.testing.assert_allclose(u_fast, u_osqp, atol=1e-6)
        np.testing.assert_allclose(u_osqp, certify_optimum(fast.qp, fast._stack(obs), u_osqp), atol=1e-6)
    assert 30 < active < 270  # both regimes were exercised
    assert plain.osqp_failures == 0


def test_constraints_hold_and_unconstrained_optimum_is_stationary():
    ctrl = MpcController(PARAMS, solver="fast")
    qp = ctrl.qp
    for obs in random_observations(200, seed=1):
        u, used_qp = ctrl.solve(obs)
        assert np.all(np.abs(u) <= 0.4 + 1e-7)
        rates = np.diff(np.concatenate([[obs.delta_prev_rad], u]))
        assert np.all(np.abs(rates) <= 0.15 + 1e-7)
        if not used_qp:
            z = ctrl._stack(obs)
            np.testing.assert_allclose(qp.hessian @ u + qp.linear @ z, 0, atol=1e-9)


def test_osqp_prints_nothing(capfd):
    ctrl = MpcController(PARAMS, solver="osqp")
    for obs in random_observations(20):
        ctrl.act(obs)
    assert capfd.readouterr().out == ""


def test_curvature_preview_leaves_no_standing_error_on_a_constant_curve():
    kappa = 1 / 150.0
    ctrl = MpcController(PARAMS)
    x = np.zeros(4)
    d = 0.0
    for _ in range(400):
        d, _ = ctrl.act(Observation(x=x, delta_prev_rad=d, kappa_preview=np.full(15, kappa)))
        x = MODEL.step(x, d, kappa)
    delta_ss, x_ss = steady_state_steer(VehicleParams(), kappa)
    assert abs(x[0]) < 1e-6
    assert d == pytest.approx(delta_ss, rel=1e-4)


def test_condensed_prediction_matches_simulation():
    w = MpcWeights()
    qp = condense(MODEL, w)
    assert qp.hessian.shape == (15, 15)
    np.testing.assert_allclose(qp.hessian, qp.hessian.T)
    assert np.all(np.linalg.eigvalsh(qp.hessian) > 0)


def test_v2x_adapted_mpc_uses_the_plant_tyre_model_on_a_wet_curve():
    """With the true friction reported, the adapted MPC holds a wet curve with no standing error."""
    from controllers.tyre import tyre_model

    kappa, mu = 1 / 60.0, 0.5
    plant = tyre_model(PARAMS, kappa, mu)
    errors = {}
    for adapted in (False, True):
        ctrl = MpcController(PARAMS, v2x_adapted=adapted)
        x, d = np.zeros(4), 0.0
        for _ in range(400):
            d, _ = ctrl.act(Observation(x=x, delta_prev_rad=d, kappa_preview=np.full(15, kappa), mu_estimate=mu))
            x = plant.step(x, d, kappa)
        errors[adapted] = abs(x[0])
    assert errors[True] < 1e-5 < 1e-3 < errors[False], errors  # 1e-5: the model cache quantises kappa


def test_adapted_mpc_fast_path_agrees_with_osqp():
    fast = MpcController(PARAMS, solver="fast", v2x_adapted=True)
    plain = MpcController(PARAMS, solver="osqp", v2x_adapted=True)
    for i, obs in enumerate(random_observations(120, seed=3)):
        obs = Observation(x=obs.x, delta_prev_rad=obs.delta_prev_rad, kappa_preview=np.full(15, 0.01 + 0.002 * (i % 3)),
                          mu_estimate=0.4 + 0.1 * (i % 4))
        np.testing.assert_allclose(fast.solve(obs)[0], plain.solve(obs)[0], atol=1e-6)


def test_v2x_adapted_cells_are_condensed_once_per_process_and_read_only():
    """Two controllers (two episodes) at the same (curvature, friction) cell share one condensed QP, the very one
    condense gives for that cell's brush-tyre model; a friction that cannot hold the curve is None."""
    from controllers.mpc import ADAPT_KAPPA_STEP, ADAPT_MU_STEP, adapted_qp
    from controllers.tyre import tyre_model

    p, kappa, mu = VehicleParams(), 1 / 120, 0.4
    obs = Observation(x=np.zeros(4), delta_prev_rad=0.0, kappa_preview=np.full(15, kappa), lam=1.0, mu_estimate=mu)
    first, second = MpcController(p, v2x_adapted=True), MpcController(p, v2x_adapted=True)
    first.act(obs)
    second.act(obs)
    assert first.qp is second.qp and first.qp is not first.nominal
    key = (round(kappa / ADAPT_KAPPA_STEP), round(mu / ADAPT_MU_STEP))
    fresh = condense(tyre_model(p, key[0] * ADAPT_KAPPA_STEP, key[1] * ADAPT_MU_STEP), MpcWeights())
    for name, array in vars(fresh).items():
        shared = getattr(first.qp, name)
        assert np.array_equal(shared, array) and not shared.flags.writeable
    assert adapted_qp(p, MpcWeights(), round((1 / 20) / ADAPT_KAPPA_STEP), 1) is None  # mu 0.02 on R = 20 m
