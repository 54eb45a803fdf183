"""Every class of bad input gives one error line naming the field or file, exit 2, no traceback."""

from pathlib import Path

import pytest

from cosim.cli import main
from cosim.scenario import load_scenario

NOMINAL = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "nominal.yaml"


def run_cli(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.err.strip()


def check_one_line(code, err, *needles):
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)


def write(tmp_path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("name: x\nbogus: 1\n", ["field bogus", "unknown key"]),
        ("name: x\nplant: {stiffness_scle: 0.8}\n", ["plant.stiffness_scle", "unknown key"]),
        ("name: x\nsteps: many\n", ["field steps", "integer"]),
        ("name: x\ndt_s: 0\n", ["field dt_s", "greater than or equal to 0.0001"]),
        ("name: x\ndt_s: -0.05\n", ["field dt_s", "greater than or equal to 0.0001"]),
        ("name: x\nplant: {process_noise_std: [0.001, -1, 0, 0]}\n",
         ["plant.process_noise_std.1", "greater than or equal to 0"]),
        ("name: x\ncontroller: {kind: lqr}\n", ["controller.kind", "expected one of", "'lqr'"]),
        ("name: x\nroad: {kind: mud}\n", ["field road", "mud"]),
        ("name: x\nsteps: [1, 2\n", ["malformed YAML", "line"]),
        ("- just\n- a list\n", ["expected a mapping"]),
        ("name: x\nsteps: 10\nduration_s: 2\n", ["steps or duration_s"]),
    ],
)
def test_bad_scenario_file(tmp_path, capsys, text, needles):
    path = write(tmp_path, text)
    code, err = run_cli(["run", str(path), "--out", str(tmp_path / "out")], capsys)
    check_one_line(code, err, str(path), *needles)
    assert not (tmp_path / "out").exists()


def test_missing_file(tmp_path, capsys):
    code, err = run_cli(["run", str(tmp_path / "nope.yaml")], capsys)
    check_one_line(code, err, "nope.yaml", "not found")


@pytest.mark.parametrize(
    ("override", "needles"),
    [
        ("controller.kind=foo", ["controller.kind", "'foo'"]),
        ("dt_s=-1", ["dt_s", "greater than or equal to 0.0001"]),
        ("vehicle.mass_kg=heavy", ["vehicle.mass_kg", "number"]),
        ("no_equals_sign", ["expected dotted.key=value"]),
        ("controller.mpc.horizn=3", ["controller.mpc.horizn", "unknown key"]),
    ],
)
def test_bad_override(tmp_path, capsys, override, needles):
    code, err = run_cli(["run", str(NOMINAL), "--set", override, "--out", str(tmp_path / "o")], capsys)
    check_one_line(code, err, *needles)


def test_override_applies_and_validates():
    s = load_scenario(NOMINAL, ["controller.kind=pid", "plant.stiffness_scale=0.8", "steps=10"])
    assert s.controller.kind == "pid"
    assert s.plant.stiffness_scale == 0.8
    assert s.n_steps == 10


def test_duration_sets_steps(tmp_path):
    s = load_scenario(write(tmp_path, "name: x\nduration_s: 20\ndt_s: 0.05\n"))
    assert s.n_steps == 400
