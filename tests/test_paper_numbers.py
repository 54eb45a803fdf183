"""The paper's fixed-lambda experiments as degenerate scenarios reproduce its tables (PID and MPC)."""

import numpy as np
import pytest

from cosim.episode import run_episode
from cosim.scenario import load_scenario


def run(paper_dir, name, *overrides):
    scenario = load_scenario(paper_dir / f"{name}.yaml", list(overrides))
    return [run_episode(scenario, spec).metrics for spec in scenario.episodes()]


def test_mpc_nominal_table2(paper_dir):
    (m,) = run(paper_dir, "nominal", "controller.kind=mpc")
    assert round(m["rmse_ey"], 4) == 0.0283
    assert round(m["max_abs_ey"], 4) == 0.2375
    assert round(m["mean_abs_delta"], 5) == 0.00155
    assert abs(m["final_ey"]) < 1e-30


@pytest.mark.parametrize(("case", "rmse"), [("case_a", 0.0502), ("case_b", 0.0402), ("case_d", 0.0300)])
def test_mpc_cases_table4(paper_dir, case, rmse):
    (m,) = run(paper_dir, case, "controller.kind=mpc")
    assert round(m["rmse_ey"], 4) == rmse


def test_mpc_case_c_over_noise_seeds(paper_dir):
    ms = run(paper_dir, "case_c", "controller.kind=mpc")
    assert len(ms) >= 20
    assert np.mean([m["rmse_ey"] for m in ms]) == pytest.approx(0.0282, abs=0.0010)


@pytest.mark.parametrize("kind", ["pid", "mpc"])
def test_multi_ic_grid_table5(paper_dir, kind):
    ms = run(paper_dir, "multi_ic", f"controller.kind={kind}")
    assert len(ms) == 25
    assert sum(m["diverged"] for m in ms) == 0
    if kind == "mpc":
        assert np.mean([m["rmse_ey"] for m in ms]) == pytest.approx(0.0276, abs=0.0005)


def test_pid_within_5_percent_of_table2(paper_dir):
    (m,) = run(paper_dir, "nominal", "controller.kind=pid")
    for key, paper in (("rmse_ey", 0.0319), ("max_abs_ey", 0.250), ("mean_abs_delta", 0.00279)):
        assert m[key] == pytest.approx(paper, rel=0.05), key
