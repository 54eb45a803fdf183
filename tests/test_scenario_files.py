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


def test_the_suite_and_the_seed_study_name_exactly_the_stress_picks():
    """`stress_report.py --write-suite` writes the picks to stress/suite/; the suite and the seed study must run
    those and no others (a pick left out, or a stale one kept, would report a selection the rule did not make)."""
    stress = SCENARIOS / "stress"
    picks = {p.resolve() for p in (stress / "suite").glob("stress_*.yaml")}
    in_suite = {p.resolve() for p in suite_files(SCENARIOS / "suite.yaml") if "stress" in p.parts}
    in_study = {(stress / s).resolve() for s in yaml.safe_load((stress / "suite_seeds.yaml").read_text())["scenarios"]}
    assert picks and in_suite == picks and in_study == picks
