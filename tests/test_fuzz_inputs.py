"""Property: whatever a user hands `cosim run` (a mutated bundled scenario, a mutated --set), the answer is a
clean run (exit 0, strictly valid JSON, no NaN in its metrics) or one line on stderr and exit 2: never a
traceback, never a wrong success."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = sorted(p for p in (ROOT / "scenarios").rglob("*.yaml") if p.name != "suite.yaml" and "ci" not in p.parts
                 and "variants" not in yaml.safe_load(p.read_text()))  # a study file (`cosim batch`) is no scenario
SHORT = ["--set", "duration_s=null", "--set", "steps=3", "--set", "repeats=1"]

NASTY = [".nan", ".inf", "-.inf", "1e308", "-1e308", "-1", "0", "1e-300", "true", "null", "[]", "{}", "'x'",
         "99999999999999999999", "[1, 2, 3]", "{a: 1}", "-0.0", "3.5", "'" + "x" * 300 + "'"]


def leaf_keys(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaf_keys(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaf_keys(v, f"{prefix}{i}.")
    else:
        yield prefix[:-1]


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


@st.composite
def mutated_runs(draw):
    path = draw(st.sampled_from(BUNDLED))
    text = path.read_text()
    data = yaml.safe_load(text) or {}
    keys = sorted(set(leaf_keys(data)) | {"dt_s", "seed", "steps", "vehicle.vx_mps", "vehicle.mass_kg",
                                          "controller.pid.kp", "controller.mpc.r", "plant.process_noise_std.2",
                                          "initial_state.e_y", "controller.kind", "scheduler.kind"})
    kind = draw(st.sampled_from(["set", "set", "set", "unknown_key", "text"]))
    sets = []
    if kind == "set":
        for _ in range(draw(st.integers(1, 3))):
            sets += ["--set", f"{draw(st.sampled_from(keys))}={draw(st.sampled_from(NASTY))}"]
    elif kind == "unknown_key":
        sets += ["--set", f"{draw(st.sampled_from(keys))}.bogus=1"]
    else:
        cut = draw(st.integers(0, len(text)))
        junk = draw(st.sampled_from(["", "\x00", ":\n  - [", "\xff\xfe", "&a [*a]", "\t- x"]))
        text = text[:cut] + junk + text[cut:]
    return path, text, sets


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated_runs())
def test_every_input_is_a_clean_run_or_one_line_and_exit_2(case, tmp_path_factory, capsys):
    path, text, sets = case
    work = tmp_path_factory.mktemp("fuzz")
    scenario = path if text == path.read_text() else work / path.name
    if scenario != path:
        scenario.write_bytes(text.encode("utf-8", errors="surrogateescape") if "\xff" not in text
                             else text.encode("latin-1", errors="replace"))
    code = main(["run", str(scenario), "--out", str(work / "out"), *SHORT, *sets])
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    if code == 0:
        doc = strict_json((work / "out" / "metrics.json").read_text())
        assert all("error" not in e for e in doc["episodes"])
    else:
        assert code == 2, (code, err)
        assert len(err.splitlines()) == 1 and err.startswith("cosim: error:"), err
