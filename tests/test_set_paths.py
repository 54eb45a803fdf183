"""A file path given with `--set` is relative to the working directory; in a scenario file, to the file's folder."""

from __future__ import annotations

from pathlib import Path

from cosim.scenario import load_scenario
from cosim.v2x_keys import Keyring

ROOT = Path(__file__).resolve().parents[1]
WET = ROOT / "scenarios" / "wet_curve.yaml"


def test_a_key_file_named_on_the_command_line_is_found_where_the_user_is(tmp_path, monkeypatch):
    Keyring.generate(load_scenario(WET).v2x).save(tmp_path / "keys.json")
    monkeypatch.chdir(tmp_path)  # as in the README: `cosim keys ... keys.json`, then `--set v2x.keys=keys.json`
    assert load_scenario(WET, ["v2x.keys=keys.json"]).v2x.keys == (tmp_path / "keys.json").resolve()
    assert load_scenario(WET, ["v2x.keys=./keys.json"]).v2x.keys == (tmp_path / "keys.json").resolve()


def test_a_relative_path_not_under_the_working_directory_resolves_as_in_the_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no sumo_nets/ here: the scenario's folder, then the bundled nets
    sc = load_scenario(WET, ["road.net=sumo_nets/wet_curve.net.xml"])
    assert sc.road.net_path().resolve() == (ROOT / "sumo_nets" / "wet_curve.net.xml").resolve()
    assert load_scenario(WET, ["v2x.keys=k.json"]).v2x.keys == (WET.parent / "k.json").resolve()


def test_only_path_fields_are_read_as_paths(tmp_path, monkeypatch):
    (tmp_path / "mpc").write_text("")  # a file that happens to be called like a controller kind
    monkeypatch.chdir(tmp_path)
    assert load_scenario(WET, ["controller.kind=mpc"]).controller.kind == "mpc"
    assert load_scenario(WET, ["name=mpc"]).name == "mpc"


def test_a_path_in_the_scenario_file_stays_relative_to_the_file(tmp_path, monkeypatch):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "s.yaml").write_text(WET.read_text().replace("v2x:\n", "v2x:\n  keys: k.json\n", 1))
    (tmp_path / "k.json").write_text("{}")  # in the working directory, not beside the file: not taken
    monkeypatch.chdir(tmp_path)
    assert load_scenario(folder / "s.yaml").v2x.keys == (folder / "k.json").resolve()
