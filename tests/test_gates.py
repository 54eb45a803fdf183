"""Gates on a real small study: each kind passes on the real result and fails on a doctored one."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from cosim.cli import main
from cosim.gates import parse_check
from cosim.study import load_study
from cosim.study_run import run_study

ROOT = Path(__file__).resolve().parents[1]
STUDY = f"""name: gates_t
seed: 1
scenarios: [{ROOT / "scenarios" / "paper" / "nominal.yaml"}]
set: {{steps: 100}}
variants:
  mpc: {{controller.kind: mpc}}
  pid: {{controller.kind: pid}}
grid:
  plant.stiffness_scale: [0.8, 1.0]
  initial_state.e_y: [0.1, 0.3]
sample:
  n: 2
  params:
    initial_state.e_psi: {{uniform: [-0.05, 0.05]}}
"""


@pytest.fixture(scope="module")
def study_out(tmp_path_factory):
    d = tmp_path_factory.mktemp("gates")
    (d / "study.yaml").write_text(STUDY)
    out = d / "out"
    outcome = run_study(load_study(d / "study.yaml"), out, workers=1)
    assert outcome.frame.n == 16 and not outcome.batch.failed
    return out


def rows_of(out: Path) -> list[dict]:
    return pq.read_table(out / "episodes.parquet").to_pylist()


def doctored(src: Path, dst: Path, edit) -> Path:
    table = pq.read_table(src / "episodes.parquet")
    rows = table.to_pylist()
    for i, row in enumerate(rows):
        edit(i, row)
    dst.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=table.schema), dst / "episodes.parquet")
    return dst


def check(tmp_path, out: Path, gate: str, where: str = "{}") -> int:
    gates = tmp_path / "gates.yaml"
    gates.write_text(f"gates:\n  - name: g\n    where: {where}\n    check: '{gate}'\n")
    return main(["results", str(out), "--check", str(gates)])


def test_study_outputs_parquet_report_heatmaps(study_out):
    rows = rows_of(study_out)
    assert len(rows) == 16 and {r["variant"] for r in rows} == {"mpc", "pid"}
    r = rows[0]
    for col in ("plant.stiffness_scale", "initial_state.e_y", "initial_state.e_psi", "cell_hash", "study_hash",
                "git_commit", "packages", "rmse_ey", "diverged", "solver_fallbacks", "error", "ok", "point"):
        assert col in r
    assert json.loads(r["packages"])["numpy"] and r["error"] is None and r["ok"]
    rep = json.loads((study_out / "report.json").read_text())
    assert [(g["variant"], g["episodes"]) for g in rep["groups"]] == [("mpc", 8), ("pid", 8)]
    pair = rep["paired"][0]
    assert pair["a"] == "pid" and pair["b"] == "mpc" and pair["rmse_ey"]["n"] == 8
    assert 0 < pair["rmse_ey"]["low"] <= pair["rmse_ey"]["value"] <= pair["rmse_ey"]["high"]
    assert "Paired differences" in (study_out / "report.md").read_text()
    assert (study_out / "heatmap_nominal_failed.png").stat().st_size > 5000
    assert (study_out / "chart.png").stat().st_size > 5000


CASES = [  # (gate, where, doctoring that must make it fail)
    ("mean(rmse_ey) <= 0.06", "{variant: mpc}", lambda i, r: r.update(rmse_ey=r["rmse_ey"] * 100) if i == 0 else 0),
    ("upper95(mean(rmse_ey)) <= 0.06", "{variant: mpc}", lambda i, r: r.update(rmse_ey=r["rmse_ey"] + 0.05)),
    ("lower95(mean(mean_abs_delta)) >= 0.001", "{}", lambda i, r: r.update(mean_abs_delta=0.0)),
    ("max(max_abs_ey) <= 0.32", "{}", lambda i, r: r.update(max_abs_ey=0.9) if i == 3 else 0),
    ("min(rmse_ey) >= 0.001", "{}", lambda i, r: r.update(rmse_ey=0.0) if i == 3 else 0),
    ("rate(diverged) <= 0", "{}", lambda i, r: r.update(diverged=True) if i == 5 else 0),
    ("upper95(rate(failed)) <= 0.2", "{}", lambda i, r: r.update(diverged=True) if i < 3 else 0),
    ("rate(solver_fallback) <= 0", "{}", lambda i, r: r.update(solver_fallbacks=2) if i == 1 else 0),
    ("rate(error) <= 0", "{}", lambda i, r: r.update(ok=False, error="boom") if i == 2 else 0),
    ("upper95(paired(rmse_ey, pid - mpc)) <= 0.03", "{}",
     lambda i, r: r.update(rmse_ey=r["rmse_ey"] + 0.05) if r["variant"] == "pid" else 0),
    ("lower95(paired(rmse_ey, pid - mpc)) >= 0", "{}",
     lambda i, r: r.update(rmse_ey=r["rmse_ey"] - 0.05) if r["variant"] == "pid" else 0),
    ("mean(rmse_ey) <= 0.06", "{variant: mpc}",  # an errored episode is never a success
     lambda i, r: r.update(ok=False, error="x", rmse_ey=None) if i == 0 else 0),
]


@pytest.mark.parametrize(("gate", "where", "edit"), CASES)
def test_each_gate_kind_passes_and_fails_on_a_doctored_result(tmp_path, study_out, gate, where, edit):
    assert check(tmp_path, study_out, gate, where) == 0
    bad = doctored(study_out, tmp_path / "bad", edit)
    assert check(tmp_path, bad, gate, where) == 1


def test_v2x_rejection_rate_gate(tmp_path, study_out):
    clean = doctored(study_out, tmp_path / "clean", lambda i, r: r.update(v2x_accepted=10, v2x_rejected=0))
    assert check(tmp_path, clean, "rate(v2x_rejected) <= 0") == 0
    spoofed = doctored(clean, tmp_path / "spoof", lambda i, r: r.update(v2x_rejected=1) if i == 4 else 0)
    assert check(tmp_path, spoofed, "rate(v2x_rejected) <= 0") == 1
    assert check(tmp_path, study_out, "rate(v2x_rejected) <= 0") == 1  # no V2X at all: no value, not a pass


def test_junit_summary_and_exit_codes(tmp_path, study_out, capsys):
    gates = tmp_path / "gates.yaml"
    gates.write_text("gates:\n  - {name: ok one, check: 'rate(diverged) <= 0'}\n"
                     "  - {name: bad one, check: 'mean(rmse_ey) <= 0.001', where: {variant: pid}}\n"
                     "  - {name: empty, check: 'mean(rmse_ey) <= 1', where: {variant: mpc, point: 99}}\n")
    junit, summary = tmp_path / "j.xml", tmp_path / "s.md"
    assert main(["results", str(study_out), "--check", str(gates), "--junit", str(junit),
                 "--summary", str(summary)]) == 1
    suite = ET.parse(junit).getroot().find("testsuite")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == ["ok one", "bad one", "empty"]
    assert suite.get("failures") == "2" and cases[0].find("failure") is None
    assert cases[2].find("failure").get("message") == "no episode matches `where`"
    text = summary.read_text()
    assert "| ok one | `rate(diverged) <= 0` | pass |" in text and "1 of 3 gates pass." in text
    assert text in capsys.readouterr().out


@pytest.mark.parametrize(("gate", "where", "msg"), [
    ("__import__(\"os\").system(\"true\") <= 1", "{}", "expected e.g."),
    ("mean(rmse_ey) <= 0.01 or 1", "{}", "expected e.g."),
    ("mean(nonsense) <= 1", "{}", "expected a metric"),
    ("rate(rmse_ey) <= 1", "{}", "rate(): expected one of"),
    ("upper95(max(rmse_ey)) <= 1", "{}", "applies to mean"),
    ("paired(rmse_ey, pid - psychic) <= 1", "{}", "expected two variants"),
    ("mean(rmse_ey) <= 1", "{nocolumn: 1}", "where.nocolumn"),
])
def test_bad_gates_exit_2(tmp_path, study_out, capsys, gate, where, msg):
    assert check(tmp_path, study_out, gate, where) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_parse_check():
    c = parse_check("upper95(paired(rmse_ey, hybrid/all - hybrid/fixed)) <= 0.001")
    assert (c.bound, c.func, c.arg, c.a, c.b, c.op, c.threshold) == (
        "upper95", "paired", "rmse_ey", "hybrid/all", "hybrid/fixed", "<=", 0.001)
    assert parse_check("rate(diverged)<=0").threshold == 0.0
    with pytest.raises(ValueError):
        parse_check("upper95(mean(rmse_ey) <= 1")  # unbalanced


def test_results_queries(study_out, capsys):
    assert main(["results", str(study_out), "--group-by", "variant,plant.stiffness_scale"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 2 + 4 and "| mpc | 0.8 | 4 | 0 |" in out
    assert main(["results", str(study_out), "--sql", "SELECT count(*) AS n FROM episodes WHERE ok"]) == 0
    assert "| 16 |" in capsys.readouterr().out
    assert main(["results", str(study_out), "--sql", "SELECT nope FROM episodes"]) == 2
    assert main(["results", str(study_out), "--group-by", "nope"]) == 2
    assert main(["results", str(study_out / "missing")]) == 2


def test_the_ci_study_and_its_gates_load():
    from cosim.gates import load_gates

    study = load_study(ROOT / "scenarios" / "ci" / "study.yaml")
    assert len(study.cells) == 4 * 5 * 3 and study.reference == "hybrid/fixed"
    gates = load_gates(ROOT / "scenarios" / "ci" / "gates.yaml")
    kinds = {parse_check(g.check).func for g in gates}
    assert kinds == {"mean", "max", "rate", "paired"} and len(gates) == 17


def test_batch_check_writes_junit_and_exits_1_on_a_failed_gate(study_out, tmp_path, capsys):
    study = study_out.parent / "study.yaml"
    gates = tmp_path / "g.yaml"
    gates.write_text("gates:\n  - {name: never diverges, check: 'rate(diverged) <= 0'}\n")
    junit = tmp_path / "j.xml"
    args = ["batch", str(study), "--out", str(study_out), "--workers", "1", "--check", str(gates)]
    assert main([*args, "--junit", str(junit), "--heatmap", "rmse_ey"]) == 0  # resumed: nothing computed
    assert "16 cells (0 computed now)" in capsys.readouterr().out
    assert ET.parse(junit).getroot().get("failures") == "0"
    assert (study_out / "heatmap_nominal_rmse_ey.png").stat().st_size > 5000
    gates.write_text("gates:\n  - {name: tight, check: 'mean(rmse_ey) <= 0.001', where: {variant: pid}}\n")
    assert main([*args, "--junit", str(junit)]) == 1
    assert ET.parse(junit).getroot().get("failures") == "1"
    assert main(["batch", str(study), "--out", str(study_out), "--junit", str(junit)]) == 2
    assert main(["batch", str(study), "--out", str(study_out), "--heatmap", "nonsense"]) == 2
    assert "--heatmap: expected" in capsys.readouterr().err
