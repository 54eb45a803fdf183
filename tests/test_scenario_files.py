"""Every committed scenario file validates, and the suite lists existing scenarios."""

from pathlib import Path

import pytest
import yaml

from cosim.ablate import suite_files
from cosim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
# scenarios/ci/ holds a study and its gates, not scenarios (tests/test_gates.py loads them); a study file
# (`cosim batch`, top-level `variants`) is no scenario either (tests/test_stress_maps.py loads the stress ones)
FILES = sorted(p for p in SCENARIOS.rglob("*.yaml") if p.name != "suite.yaml" and p.parent.name != "ci"
               and "variants" not in yaml.safe_load(p.read_text()))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SCENARIOS)))
def test_scenario_file_validates(path):
    scenario = load_scenario(path)
    assert scenario.n_steps > 0 and scenario.episodes()


def test_suite_has_the_issue_scenarios():
    names = {load_scenario(p).name for p in suite_files(SCENARIOS / "suite.yaml")}
    assert {"nominal", "corner_ics", "wet_curve", "icy_curve", "rain_onset", "blackout", "spoofed"} <= names
