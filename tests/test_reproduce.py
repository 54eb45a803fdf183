"""A reduced `cosim reproduce` (2 SAC seeds, lambda in {1, 12}, 2 noise seeds) through the real batch runner."""

import json

import pytest

from cosim.reproduce import ReproduceOptions, reproduce


@pytest.mark.slow
def test_reduced_reproduce_writes_report_and_resumes(tmp_path, sac_weights_dir):
    opts = ReproduceOptions(seeds=(0, 1), lams=(1.0, 12.0), case_c_repeats=2, workers=2,
                            weights_dir=sac_weights_dir)
    res = reproduce(tmp_path, opts)
    t2 = res["table2"]
    assert round(t2["mpc"]["rmse_ey"][0], 4) == 0.0283
    assert t2["pid"]["rmse_ey"][0] == pytest.approx(0.0319, rel=0.05)
    assert round(res["table4"]["mpc"]["case_a"][0], 4) == 0.0502
    assert res["table5"]["mpc"]["divergent"] == 0 and res["table5"]["mpc"]["pairs"] == 50
    assert res["table5"]["sac"]["pairs"] == 50
    assert set(res["table3"]) == {1.0, 12.0}
    report = (tmp_path / "report.md").read_text()
    assert "0.0283 (0.0283)" in report and "Table 5" in report
    assert (tmp_path / "fig1.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "results.json").read_text())["table2"]["mpc"]
    # resume: every cell is on disk, so a rerun computes and rewrites nothing
    cells = sorted((tmp_path / "store" / "cells").glob("*.json"))
    stamps = {p: p.stat().st_mtime_ns for p in cells}
    reproduce(tmp_path, opts)
    assert {p: p.stat().st_mtime_ns for p in cells} == stamps
    assert sorted((tmp_path / "store" / "cells").glob("*.json")) == cells
