"""Nothing applied silently: each fallback and solver failure is provoked and found in the trace and metrics.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from controllers.base import Observation
from controllers.kinds import CONTROLLERS, ControllerKind
from controllers.mpc import MpcConfig, MpcController, OsqpSettings
from controllers.schedulers.variants import SIGNALS, VARIANTS, Signal
from controllers.vehicle import VehicleParams
from cosim.episode import run_episode
from cosim.runs import write_run
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios/paper/nominal.yaml"
STARVED = OsqpSettings(max_iter=1)  # OSQP cannot converge in one iteration: every solve fails


def test_osqp_failures_are_counted_flagged_and_reset():
    mpc = MpcController(VehicleParams(), MpcConfig(), solver="osqp", osqp_settings=STARVED)
    for _ in range(3):
        delta, info = mpc.act(Observation(x=np.array([0.3, 0.05, 0.0, 0.0]), delta_prev_rad=0.1))
        assert info["mpc_osqp_failed"] and delta == 0.1  # the hold fallback, within the rate bound
    assert mpc.counters == {"mpc_osqp_solves": 3, "mpc_osqp_failures": 3, "mpc_adapt_fallbacks": 0}
    mpc.reset()
    assert set(mpc.counters.values()) == {0}


def test_every_step_on_the_adapted_fallback_counts_and_reset_zeroes_it():
    mpc = MpcController(VehicleParams(), MpcConfig(), v2x_adapted=True)
    # 15 m/s on R = 20 m needs 11 m/s^2; at mu = 0.1 the axles saturate: no adapted model exists
    obs = Observation(x=np.zeros(4), kappa_preview=np.full(15, 1 / 20.0), mu_estimate=0.1)
    flags = [mpc.act(obs)[1]["mpc_adapt_fallback"] for _ in range(4)]
    assert flags == [True] * 4 and mpc.counters["mpc_adapt_fallbacks"] == 4  # cached model, still counted
    mpc.reset()
    assert mpc.counters["mpc_adapt_fallbacks"] == 0
    assert mpc.act(obs)[1]["mpc_adapt_fallback"] and mpc.counters["mpc_adapt_fallbacks"] == 1
    ok = Observation(x=np.zeros(4), kappa_preview=np.full(15, 1 / 200.0), mu_estimate=0.9)
    assert not mpc.act(ok)[1]["mpc_adapt_fallback"]


def test_solver_failures_reach_trace_and_metrics_json(monkeypatch, tmp_path):
    def starved(params, config):
        return MpcController(params, config.mpc, solver="osqp", osqp_settings=STARVED)

    monkeypatch.setitem(CONTROLLERS, "mpc", ControllerKind(starved, preview=lambda c: c.mpc.horizon))
    scenario = load_scenario(NOMINAL, ["steps=30"])
    res = run_episode(scenario, scenario.episodes()[0])
    failed = int(np.nansum(res.trace["mpc_osqp_failed"]))
    assert failed == 30 and res.counters["mpc_osqp_failures"] == 30
    write_run(scenario, [res], tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text())["episodes"][0]["counters"]["mpc_osqp_failures"] == 30


def test_a_broken_scheduler_signal_is_counted(monkeypatch, tmp_path):
    monkeypatch.setitem(SIGNALS, "broken", lambda config, model: Signal(lambda inputs: math.nan))
    monkeypatch.setitem(VARIANTS, "broken", ("broken",))
    scenario = load_scenario(NOMINAL, ["steps=25", "controller.kind=hybrid", "scheduler.kind=broken"])
    res = run_episode(scenario, scenario.episodes()[0])
    assert np.all(res.trace["lambda"][:-1] == scenario.scheduler.lam_nom)  # read as nominal ...
    assert res.counters["scheduler_broken_signals"] == 25  # ... and never silently
    write_run(scenario, [res], tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text())["episodes"][0]["counters"][
        "scheduler_broken_signals"] == 25
