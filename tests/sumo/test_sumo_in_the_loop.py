"""The engine with SUMO in the loop: degenerate check, determinism, faults through `cosim run`."""

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.episode import run_episode
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
STRAIGHT = ROOT / "scenarios" / "sumo" / "nominal_straight.yaml"
PAPER = ROOT / "scenarios" / "paper" / "nominal.yaml"
WET = ROOT / "scenarios" / "wet_curve.yaml"


@pytest.mark.parametrize("kind", ["pid", "mpc", "sac", "hybrid"])
def test_nominal_on_the_sumo_straight_net_equals_the_analytic_road(kind, sac_weights_dir):
    sets = [f"controller.kind={kind}", f"controller.sac.weights_dir={sac_weights_dir}"]
    sumo = load_scenario(STRAIGHT, sets)
    analytic = load_scenario(PAPER, sets)
    a = run_episode(sumo, sumo.episodes()[0])
    b = run_episode(analytic, analytic.episodes()[0])
    assert a.error is None
    for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey"):
        assert a.metrics[key] == pytest.approx(b.metrics[key], abs=1e-9, rel=0), key
    assert a.trace["mu_true"][0] == 1.0 and np.nanmax(np.abs(a.trace["kappa"])) == 0.0


@pytest.mark.slow
def test_wet_curve_end_to_end_is_byte_identical(tmp_path, sac_weights_dir):
    outs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert main(["run", str(WET), "--out", str(out), "--set", f"controller.sac.weights_dir={sac_weights_dir}",
                     "--set", "duration_s=12"]) == 0
        outs.append(out)
    for f in ("trace.csv", "metrics.json", "fig1.png", "route_map.png"):
        assert (outs[0] / f).read_bytes() == (outs[1] / f).read_bytes(), f
    header = (outs[0] / "trace.csv").read_text().splitlines()[0].split(",")
    assert {"s", "kappa", "mu_true", "x", "y", "vehicles_ahead", "delta_mpc", "delta_sac", "lambda"} <= set(header)


def test_wet_curve_sees_the_curve_and_the_rain(tmp_path):
    sc = load_scenario(WET, ["controller.kind=mpc"])
    res = run_episode(sc, sc.episodes()[0])
    tr = res.trace
    assert res.error is None
    assert np.nanmax(tr["kappa"]) == pytest.approx(1 / 60.0, rel=0.02)
    assert 0.5 < np.nanmin(tr["mu_true"]) < 0.6 and tr["mu_true"][0] == 1.0
    assert res.metrics["max_abs_ey"] < 0.2 and not res.metrics["diverged"]


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["road.net=sumo_nets/nope.net.xml"], "nope.net.xml"),
        (["road.route_id=no_such_route"], "no_such_route"),
        (["duration_s=200", "road.traffic.enabled=false"], "left"),
    ],
)
def test_faults_give_one_error_line_exit_2_and_keep_the_partial_trace(tmp_path, capsys, overrides, needle):
    sets = ["controller.kind=mpc", *overrides]
    argv = ["run", str(WET), "--out", str(tmp_path)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert "error" in doc["episodes"][0]
    assert (tmp_path / "trace.csv").is_file()
    if "duration_s=200" in sets:  # the ego ran out of road mid-run: everything up to there is on disk
        rows = (tmp_path / "trace.csv").read_text().splitlines()
        assert len(rows) > 1000


def test_sumo_failing_mid_run_is_reported_and_the_partial_trace_kept(tmp_path, capsys, monkeypatch):
    import libsumo

    from cosim.sumo.road import SumoRoad

    original = SumoRoad.write_back
    calls = {"n": 0}

    def write_back_then_crash(self, x):
        calls["n"] += 1
        if calls["n"] == 50:
            libsumo.close()  # SUMO goes away underneath the bridge
        return original(self, x)

    monkeypatch.setattr(SumoRoad, "write_back", write_back_then_crash)
    assert main(["run", str(WET), "--out", str(tmp_path), "--set", "controller.kind=mpc"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "SUMO" in err and "partial trace kept" in err
    rows = (tmp_path / "trace.csv").read_text().splitlines()
    assert 45 <= len(rows) - 1 <= 52
    assert not libsumo.simulation.isLoaded()
