"""Study files: validation (one line, exit 2), grid x draws, common random numbers; interval statistics."""

import re
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.stats import bootstrap_mean, paired_difference, wilson
from cosim.study import load_study

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper" / "nominal.yaml"

BASE = f"""name: t
seed: 3
scenarios: [{NOMINAL}]
set: {{steps: 20}}
variants:
  mpc: {{controller.kind: mpc}}
  pid: {{controller.kind: pid}}
grid:
  plant.stiffness_scale: [0.8, 1.0]
sample:
  n: 4
  params:
    initial_state.e_y: {{uniform: [-0.4, 0.4]}}
    initial_state.e_psi: {{normal: [0.0, 0.05], clip: [-0.1, 0.1]}}
    road.mu: {{log_uniform: [0.2, 1.0]}}
    repeats: {{choice: [1, 2]}}
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.yaml"
    p.write_text(text)
    return p


def test_grid_times_draws_times_variants_with_common_random_numbers(tmp_path):
    study = load_study(write(tmp_path, BASE))
    assert len(study.cells) == 2 * 4 * 2
    assert study.varied == ("plant.stiffness_scale", "initial_state.e_y", "initial_state.e_psi", "road.mu", "repeats")
    by_point: dict[int, list] = {}
    for cell in study.cells:
        by_point.setdefault(cell.label["point"], []).append(cell)
    for cells in by_point.values():  # every variant of a point sees the same draw
        assert [c.label["variant"] for c in cells] == ["mpc", "pid"]
        a, b = (c.scenario for c in cells)
        assert a.initial_state == b.initial_state and a.road == b.road and a.repeats == b.repeats
        assert a.controller.kind == "mpc" and b.controller.kind == "pid"
    eys = [c.label["initial_state.e_y"] for c in study.cells]
    assert all(-0.4 <= v <= 0.4 for v in eys) and len(set(eys)) == 4
    assert all(-0.1 <= c.label["initial_state.e_psi"] <= 0.1 for c in study.cells)
    assert all(0.2 <= c.label["road.mu"] <= 1.0 for c in study.cells)
    assert study.cells[0].scenario.n_steps == 20 and not study.cells[0].scenario.outputs.trace
    # the same file gives the same draws; another seed other draws; a new parameter leaves the others alone
    assert [c.label for c in load_study(write(tmp_path, BASE)).cells] == [c.label for c in study.cells]
    other = load_study(write(tmp_path, BASE.replace("seed: 3", "seed: 4")))
    assert [c.label["initial_state.e_y"] for c in other.cells] != eys
    more = load_study(write(tmp_path, BASE + "    plant.process_noise_std: {choice: [[0, 0, 0, 0]]}\n"))
    assert [c.label["initial_state.e_y"] for c in more.cells] == eys
    assert more.study_hash != study.study_hash


@pytest.mark.parametrize(("edit", "expected"), [
    (("seed: 3", "seed: 3\nwhatever: 1"), "field whatever: unknown key"),
    (("variants:", "variantz:"), "unknown key"),
    (("uniform: [-0.4, 0.4]", "uniform: [0.4, -0.4]"), "low < high"),
    (("log_uniform: [0.2, 1.0]", "log_uniform: [0.0, 1.0]"), "0 < low"),
    (("normal: [0.0, 0.05]", "normal: [0.0, -1]"), "std > 0"),
    (("uniform: [-0.4, 0.4]", "triangular: [0, 1]"), "unknown key"),
    (("n: 4", "n: 0"), "sample.n"),
    (("plant.stiffness_scale: [0.8, 1.0]", "plant.stiffnes_scale: [0.8, 1.0]"),
     "grid.plant.stiffnes_scale: " + str(NOMINAL) + ": field plant.stiffnes_scale: unknown key"),
    (("plant.stiffness_scale: [0.8, 1.0]", "plant.stiffness_scale: [-1.0]"), "greater than 0"),
    (("road.mu: {log_uniform: [0.2, 1.0]}", "road.mu: {uniform: [1.0, 9.0]}"), "road.mu"),
    (("pid: {controller.kind: pid}", "pid: {controller.kind: psychic}"), "variants.pid: "),
    (("pid: {controller.kind: pid}", "pid: {initial_state.e_y: 0.1}"), "also varied by sample"),
    (("pid: {controller.kind: pid}", "pid: {plant.stiffness_scale: 0.9}"), "pinned to that value; expected one of"),
    (("scenarios: [", "scenarios: [missing.yaml, "), "missing.yaml: scenario file not found"),
])
def test_bad_study_files_are_one_line_and_exit_2(tmp_path, capsys, edit, expected):
    path = write(tmp_path, BASE.replace(*edit))
    with pytest.raises(CosimError) as exc:
        load_study(path)
    assert expected in str(exc.value) and "\n" not in str(exc.value)
    assert main(["batch", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and err.count("\n") == 1 and expected in err
    assert not (tmp_path / "out").exists()


def test_wilson_bootstrap_and_paired_intervals():
    w = wilson(0, 20)
    assert w.value == 0 and w.low == 0 and w.high == pytest.approx(0.16113, abs=1e-5)
    w = wilson(5, 10)
    assert (round(w.low, 4), round(w.high, 4)) == (0.2366, 0.7634)
    x = np.random.default_rng(1).normal(0.02, 0.005, 200)
    b = bootstrap_mean(x)
    se = x.std(ddof=1) / np.sqrt(len(x))
    assert b.value == pytest.approx(x.mean()) and b.low < b.value < b.high
    assert b.high - b.low == pytest.approx(2 * 1.96 * se, rel=0.15)  # close to the normal interval
    assert bootstrap_mean(x) == b  # deterministic
    same = paired_difference(x, x.copy())
    assert (same.value, same.low, same.high, same.n) == (0.0, 0.0, 0.0, 200)
    shifted = paired_difference(x + 0.001 + np.random.default_rng(2).normal(0, 1e-4, 200), x)
    assert 0.00098 < shifted.low < 0.001 < shifted.high < 0.00102  # pairing removes the between-draw spread


PINNED = f"""name: pinned
scenarios: [{NOMINAL}]
set: {{steps: 10}}
variants:
  sac: {{controller.kind: sac}}
  mpc: {{controller.kind: mpc, controller.sac.seed: 0}}
  mpc_every_seed: {{controller.kind: mpc}}
reference: sac
grid:
  controller.sac.seed: [0, 1]
  vehicle.vx_mps: [10.0, 20.0]
  road.mu: [0.5, 1.0]
heatmap:
  axes: [vehicle.vx_mps, road.mu]
  limit: {{speed: vehicle.vx_mps, radius: 60.0, mu: road.mu}}
"""


def test_a_variant_setting_a_grid_key_is_pinned_to_that_value(tmp_path):
    study = load_study(write(tmp_path, PINNED))
    by = {}
    for c in study.cells:
        by.setdefault(c.label["variant"], []).append(c)
    assert [len(by[v]) for v in ("sac", "mpc", "mpc_every_seed")] == [8, 4, 8]
    assert {c.label["controller.sac.seed"] for c in by["mpc"]} == {0}
    assert [c.label["point"] for c in by["mpc"]] == [0, 1, 2, 3]  # seed first: the seed-0 points
    assert {c.scenario.controller.sac.seed for c in by["sac"]} == {0, 1}
    assert study.spec.heatmap_axes() == ("vehicle.vx_mps", "road.mu")


@pytest.mark.parametrize(("edit", "expected"), [
    (("controller.sac.seed: 0}", "controller.sac.seed: 2}"), "pinned to that value; expected one of [0, 1], got 2"),
    (("axes: [vehicle.vx_mps, road.mu]", "axes: [vehicle.vx_mps, road.muu]"), "heatmap.axes: expected two"),
    (("axes: [vehicle.vx_mps, road.mu]", "axes: [road.mu, road.mu]"), "heatmap.axes: expected two"),
    (("  axes: [vehicle.vx_mps, road.mu]\n", ""), "heatmap.limit: expected a 2-D grid or heatmap.axes"),
    (("axes: [vehicle.vx_mps, road.mu]", "axes: [controller.sac.seed, road.mu]"),
     "heatmap.limit.speed: expected a number or a drawn grid key"),
])
def test_pins_and_heatmap_axes_are_validated(tmp_path, capsys, edit, expected):
    path = write(tmp_path, PINNED.replace(*edit))
    with pytest.raises(CosimError, match=re.escape(expected)):
        load_study(path)
    assert main(["batch", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1


def test_a_three_key_grid_draws_pooled_heatmaps_and_the_pinned_mpc_loses_nothing(tmp_path):
    from cosim.results_store import read_table
    from cosim.study_report import Frame, heatmap_grid

    path = write(tmp_path, PINNED)
    out = tmp_path / "out"
    assert main(["batch", str(path), "--out", str(out), "--workers", "1", "--heatmap", "failed,max_abs_ey"]) == 0
    for metric in ("failed", "max_abs_ey"):
        assert (out / f"heatmap_nominal_{metric}.png").stat().st_size > 5000
    f = Frame.from_table(read_table(out))
    assert f.n == 20
    # the MPC runs no SAC policy: at every point its episode is the same at seed 0 and seed 1
    every = f.where(variant="mpc_every_seed")
    for key in ("rmse_ey", "max_abs_ey", "mean_abs_delta"):
        by_seed = [every.where(**{"controller.sac.seed": s})[key].tolist() for s in (0, 1)]
        assert by_seed[0] == by_seed[1] == f.where(variant="mpc")[key].tolist()
    # the heatmap of sac pools its two seeds: the mean of the two seeds' max|e_y| at each (v, μ)
    _, _, z = heatmap_grid(f, ("vehicle.vx_mps", "road.mu"), "max_abs_ey")
    sac = f.where(variant="sac", **{"vehicle.vx_mps": 20.0, "road.mu": 1.0})
    assert sac.n == 2 and z["sac"][1, 1] == pytest.approx(np.mean([float(v) for v in sac["max_abs_ey"]]))
