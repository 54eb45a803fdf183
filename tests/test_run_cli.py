import json

import numpy as np

from cosim.cli import main
from cosim.metrics import episode_metrics


def test_rmse_is_over_post_step_states():
    e_post = np.array([0.3, 0.4])
    m = episode_metrics(e_post, np.array([0.1, -0.3]))
    assert m["rmse_ey"] == np.sqrt((0.09 + 0.16) / 2)
    assert m["max_abs_ey"] == 0.4 and m["final_ey"] == 0.4 and m["mean_abs_delta"] == 0.2
    assert not m["diverged"] and episode_metrics(np.array([1.01]), np.zeros(1))["diverged"]


def test_run_writes_folder_and_same_bytes_twice(paper_dir, tmp_path, capsys):
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["run", str(paper_dir / "nominal.yaml"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "0.02830" in printed and "run folder" in printed
    for name in ("scenario.yaml", "metrics.json", "trace.csv", "fig1.png"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    doc = json.loads((outs[0] / "metrics.json").read_text())
    (ep,) = doc["episodes"]
    assert ep["controller"] == "mpc" and ep["x0"] == [0.2, 0.05, 0.0, 0.0] and ep["seed"] == 0
    for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta", "final_ey", "diverged"):
        assert key in ep
    header, *rows = (outs[0] / "trace.csv").read_text().splitlines()
    cols = header.split(",")
    assert {"t", "e_y", "e_psi", "v_y", "r", "delta", "delta_mpc", "qp_active"} <= set(cols)
    assert len(rows) == 401
    assert rows[0].split(",")[cols.index("qp_active")] == "1.0"  # the first move is rate-limited


def test_multi_ic_expands_to_25_episodes(paper_dir, tmp_path):
    assert main(["run", str(paper_dir / "multi_ic.yaml"), "--out", str(tmp_path), "--set", "controller.kind=pid"]) == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert len(doc["episodes"]) == 25
    assert {tuple(e["x0"][:2]) for e in doc["episodes"]} == {
        (ey, ep) for ey in (-0.4, -0.2, 0.0, 0.2, 0.4) for ep in (-0.1, -0.05, 0.0, 0.05, 0.1)
    }
    assert all(e["controller"] == "pid" for e in doc["episodes"])
