"""Each bad input the hardening review found: one line, exit 2, before any work (and never a wrong success)."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = str(ROOT / "scenarios/paper/nominal.yaml")
WET = str(ROOT / "scenarios/wet_curve.yaml")


def one_line(capsys, argv, *needles):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, (code, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


@pytest.mark.parametrize("item, needle", [
    ("dt_s=.inf", "dt_s"), ("dt_s=1e308", "dt_s"), ("controller.mpc.r=1e308", "controller.mpc.r"),
    ("controller.mpc.q_diag=[1e308, 5, 1, 2]", "q_diag"), ("vehicle.mass_kg=1e308", "vehicle.mass_kg"),
    ("vehicle.vx_mps=1e308", "vehicle.vx_mps"), ("duration_s=.inf", "duration_s"),
    ("initial_state.e_y=.nan", "initial_state.e_y"), ("initial_state.r=.inf", "initial_state.r"),
    ("controller.pid.kp=.nan", "controller.pid.kp"), ("plant.process_noise_std=[0, .nan, 0, 0]", "process_noise_std"),
    ("plant.stiffness_scale=.inf", "stiffness_scale"), ("steps=true", "boolean"), ("steps=1000000000000", "steps"),
    ("repeats=1000000000", "repeats"), ("duration_s=1e-9", "duration_s"),
])
def test_absurd_numbers_are_one_line(capsys, tmp_path, item, needle):
    sets = ["--set", "steps=null"] if item.startswith("duration_s") else []
    one_line(capsys, ["run", NOMINAL, "--out", str(tmp_path / "o"), *sets, "--set", item], needle)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_rain_intensity_must_be_finite_and_bounded(capsys, tmp_path):
    one_line(capsys, ["run", WET, "--out", str(tmp_path / "o"), "--set",
                      "road.weather.events=[{kind: rain, t_s: 0, intensity_mm_h: .inf}]"], "intensity_mm_h")


def test_an_alias_bomb_is_refused_at_once(capsys, tmp_path):
    lines = ["name: bomb", "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, "
              f"*a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 9)]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\ninitial_state: {e_y: *a8}\n")
    one_line(capsys, ["run", str(path)], "expands to more than")


def test_a_file_that_is_not_utf8(capsys, tmp_path):
    path = tmp_path / "latin.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    one_line(capsys, ["run", str(path)], "not UTF-8")


def test_out_that_is_a_file_or_unwritable_fails_before_the_run(capsys, tmp_path):
    afile = tmp_path / "f"
    afile.write_text("x")
    one_line(capsys, ["run", NOMINAL, "--out", str(afile)], "is a file")
    one_line(capsys, ["run", NOMINAL, "--out", str(tmp_path / ("n" * 300))], "cannot write")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        one_line(capsys, ["run", NOMINAL, "--out", str(ro / "x")], "cannot write")


def test_world_on_a_busy_or_malformed_endpoint(capsys, tmp_path):
    from cosim.v2x_tls import make_tls_files

    make_tls_files(tmp_path / "tls")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        err = one_line(capsys, ["world", WET, "--listen", f"tls/127.0.0.1:{port}", "--tls", str(tmp_path / "tls")],
                       "--listen", "Address already in use")
        assert ".rs:" not in err  # Zenoh's own source locations are left out
        one_line(capsys, ["world", WET, "--listen", f"tcp/127.0.0.1:{port}", "--insecure"], "--listen")
    one_line(capsys, ["world", WET, "--listen", "nonsense"], "--listen")


def test_split_endpoints_without_authentication_are_refused_before_any_work(capsys, tmp_path):
    one_line(capsys, ["world", WET, "--listen", "tcp/127.0.0.1:7447"], "--insecure")
    one_line(capsys, ["world", WET, "--listen", "tls/127.0.0.1:7447"], "needs --tls DIR")
    one_line(capsys, ["world", WET, "--listen", "tls/127.0.0.1:7447", "--tls", str(tmp_path)], "no ca.pem")
    one_line(capsys, ["run", WET, "--connect", "tcp/127.0.0.1:7447", "--out", str(tmp_path / "r")], "--insecure")
    one_line(capsys, ["run", WET, "--tls", str(tmp_path), "--out", str(tmp_path / "r")], "only with --connect")


def test_ablate_with_no_controllers(capsys, tmp_path):
    one_line(capsys, ["ablate", NOMINAL, "--controllers", "", "--out", str(tmp_path)], "at least one")


def test_gui_through_set_checks_the_display_at_once(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    one_line(capsys, ["run", WET, "--set", "road.gui=true"], "DISPLAY")


def test_set_reaches_list_items(tmp_path):
    from cosim.scenario import load_scenario

    sc = load_scenario(WET, ["v2x.rsus.0.rate_hz=5"])
    assert sc.v2x.rsus[0].rate_hz == 5.0


def test_a_reused_out_folder_keeps_no_file_of_the_last_run(tmp_path):
    out = tmp_path / "o"
    assert main(["run", NOMINAL, "--out", str(out), "--set", "steps=5"]) == 0
    assert (out / "fig1.png").exists()
    (out / "notes.txt").write_text("mine")  # a file the user put there stays
    assert main(["run", NOMINAL, "--out", str(out), "--set", "steps=5", "--set", "outputs.plot=false"]) == 0
    assert not (out / "fig1.png").exists() and (out / "notes.txt").read_text() == "mine"


def test_source_rates_are_bounded(capsys):
    one_line(capsys, ["run", WET, "--set", "v2x.spoofers=[{s_range_m: [0, 10], rate_hz: 10000000}]"], "rate_hz")


def test_every_output_is_strict_json(tmp_path):
    import json

    out = tmp_path / "o"
    assert main(["run", NOMINAL, "--out", str(out), "--set", "steps=5", "--set", "initial_state.e_y=40"]) == 0

    def refuse(name):
        raise ValueError(name)
    json.loads((out / "metrics.json").read_text(), parse_constant=refuse)


def test_yaml_nested_too_deep_is_one_line(capsys, tmp_path):
    """3 000 levels of brackets overflowed PyYAML's recursive composer (a RecursionError traceback)."""
    path = tmp_path / "deep.yaml"
    path.write_text("name: deep\nsteps: " + "[" * 3000 + "]" * 3000 + "\n")
    one_line(capsys, ["run", str(path)], "nests deeper than")


def test_a_roadside_unit_out_of_range_of_its_lanes_is_one_line(capsys, tmp_path):
    """Found by the fuzz test: an RSU moved to s = 0 watches a lane 659 m away; pydantic's text ran over 3 lines."""
    one_line(capsys, ["run", str(ROOT / "scenarios/blackout.yaml"), "--out", str(tmp_path / "o"),
                      "--set", "v2x.rsus.0.at_s_m=-0.0", "--set", "duration_s=1"],
             "v2x.rsus.rsu_bend: watched lane 'bend_wide_0' is 659 m away, beyond range_m=500.0", "at_s_m=0")


def test_a_friction_preview_of_any_length_is_a_clean_run(tmp_path):
    """Found by the fuzz test: v2x.preview_m=1e20 walked 1e19 empty bins a step (the run never ended); the world
    model now walks only the bins it holds once the preview spans more."""
    out = tmp_path / "o"
    assert main(["run", WET, "--out", str(out), "--set", "v2x.preview_m=99999999999999999999",
                 "--set", "duration_s=null", "--set", "steps=40"]) == 0
    assert (out / "metrics.json").is_file()


@pytest.mark.parametrize("field", ["road.net", "road.routes", "v2x.keys"])
def test_a_file_name_the_file_system_refuses_is_one_line(capsys, tmp_path, field):
    """Found by the fuzz test: a 300-character name made `Path.is_file` raise (ENAMETOOLONG) in the run."""
    one_line(capsys, ["run", WET, "--out", str(tmp_path / "o"), "--set", f"{field}={'x' * 300}"], field)
