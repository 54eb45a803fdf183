"""Study files: validation (one line, exit 2), grid x draws, common random numbers; interval statistics."""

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
    (("pid: {controller.kind: pid}", "pid: {plant.stiffness_scale: 1.0}"), "also varied"),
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
