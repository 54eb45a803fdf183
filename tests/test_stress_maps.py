"""Stress maps: the parametric curve nets, list indices in study keys, the heatmap's friction-limit line,
the paired failure-rate difference and the suite's selection rule (on small doctored frames)."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.scenario import set_field
from cosim.stress_select import demand_ratio, discriminating, family_pairs, map_points, near_limit, point_scenario
from cosim.study import LimitLine, load_study, net_radius
from cosim.study_report import Frame, heatmap_grid, heatmaps, limit_curve, paired_failed

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "sumo_nets"))
from generate import STRESS_RADII_M, CurveSpec, profile_json, sample_net, stress_specs  # noqa: E402


@pytest.mark.parametrize("radius", [30.0, 60.0, 333.0])
def test_curve_spec_profile_has_the_radius_and_the_curve_edge(radius):
    spec = CurveSpec(radius)
    net = spec.net()
    prof = json.loads(profile_json(net, sample_net(net)))
    arcs = [p for p in prof["pieces"] if p["kind"] == "arc"]
    assert len(arcs) == 1 and arcs[0]["kappa0_per_m"] == pytest.approx(1.0 / radius)
    assert arcs[0]["s1_m"] - arcs[0]["s0_m"] == pytest.approx(spec.arc_m)
    curve = next(e for e in prof["edges"] if e["edge_id"] == "curve")
    assert (curve["s0_m"], curve["s1_m"]) == pytest.approx(spec.curve_s_m)
    assert net.name == f"curve_r{int(radius)}" and net.flows == ()
    # the sampled centre line turns through the bend's angle: clothoids (each L/2R) plus the arc
    pts = sample_net(net)[1].points
    end_heading = math.atan2(*(pts[-1] - pts[-2])[::-1])
    assert end_heading == pytest.approx((spec.arc_m + spec.clothoid_m) / radius, abs=1e-3)


def test_curve_spec_rejects_bad_radii():
    for bad in (5.0, 60.5):
        with pytest.raises(ValueError, match="radius_m"):
            CurveSpec(bad)
    with pytest.raises(ValueError, match="180"):
        CurveSpec(10.0, arc_m=40.0)


def test_committed_stress_nets_and_their_radius():
    assert [s.name for s in stress_specs()] == [f"curve_r{r}" for r in STRESS_RADII_M]
    for r in STRESS_RADII_M:
        assert net_radius(f"sumo_nets/curve_r{r}.net.xml", ROOT) == pytest.approx(r)
    with pytest.raises(CosimError, match="straight"):
        net_radius("sumo_nets/straight.net.xml", ROOT)
    with pytest.raises(CosimError, match="not found"):
        net_radius("sumo_nets/nope.net.xml", ROOT)


def test_set_field_indexes_lists():
    data = {"road": {"weather": {"events": [{"friction": 0.3}, {"friction": 0.5}]}}}
    set_field(data, "road.weather.events.1.friction", 0.1, "grid")
    assert data["road"]["weather"]["events"] == [{"friction": 0.3}, {"friction": 0.1}]
    with pytest.raises(CosimError, match="expected an index 0..1"):
        set_field(data, "road.weather.events.2.friction", 0.1, "grid")
    with pytest.raises(CosimError, match="expected an index"):
        set_field(data, "road.weather.events.x", 0.1, "grid")


def _frame(rows):
    keys = rows[0].keys()
    return Frame({k: np.array([r[k] for r in rows], dtype=object) for k in keys})


def test_limit_curve_lies_where_v2_over_r_is_mu_g():
    limit = LimitLine(speed=15.0, radius="r", mu="mu", margin=0.2)
    rs, mus = [40.0, 60.0, 120.0], [0.2, 0.4, 0.6]
    cx, cy = limit_curve(limit, ("r", "mu"), {}, (rs, mus))
    for j, r in enumerate(rs):  # at a column centre the curve's y index is the index of μ* = v²/(gR)
        mu_star = 15.0**2 / (9.81 * r)
        expected = np.interp(mu_star, mus, range(3)) if mus[0] <= mu_star <= mus[-1] else None
        y = np.interp(j, cx, cy)
        if expected is not None:
            assert y == pytest.approx(expected, abs=2e-2)
    _, dashed = limit_curve(limit, ("r", "mu"), {}, (rs, mus), factor=0.8)
    assert np.all(dashed > cy)  # the holdable-with-margin line needs more friction
    # speed on x, μ on y, a fixed radius: μ* = v²/(gR) rises with v
    lim2 = LimitLine(speed="v", radius=120.0, mu="mu")
    cx2, cy2 = limit_curve(lim2, ("v", "mu"), {}, ([12.0, 20.0, 28.0], mus))
    assert np.all(np.diff(cy2) > 0)
    # a role on neither axis' sweep: a vertical line where the x role meets the limit
    lim3 = LimitLine(speed=15.0, radius="r", mu=0.4)
    vx, vy = limit_curve(lim3, ("r", "other"), {}, (rs, [1.0, 2.0]))
    assert vx[0] == vx[1] == pytest.approx(np.interp(15.0**2 / (9.81 * 0.4), rs, range(3)))


def test_limit_line_validation(tmp_path):
    nominal = ROOT / "scenarios" / "paper" / "nominal.yaml"
    text = f"""name: t
scenarios: [{nominal}]
variants: {{mpc: {{controller.kind: mpc}}}}
grid: {{plant.stiffness_scale: [0.8, 1.0], road.mu: [0.5, 1.0]}}
heatmap: {{limit: {{speed: 15.0, radius: 60.0, mu: LIMIT_MU}}}}
"""
    path = tmp_path / "s.yaml"
    path.write_text(text.replace("LIMIT_MU", "road.mu"))
    assert load_study(path).axis_numbers() == {"road.mu": {0.5: 0.5, 1.0: 1.0}}
    path.write_text(text.replace("LIMIT_MU", "road.muu"))
    with pytest.raises(CosimError, match="heatmap.limit.mu: expected a number or a drawn grid key"):
        load_study(path)
    path.write_text(text.replace("LIMIT_MU", "0.5"))
    with pytest.raises(CosimError, match="at least one"):
        load_study(path)
    path.write_text(text.replace("LIMIT_MU", "road.mu").replace("speed: 15.0", "speed: -1.0"))
    with pytest.raises(CosimError, match="positive"):
        load_study(path)


def _rows():
    """Two variants on a 2 x 2 (radius, μ) grid at 15 m/s: `b` fails at (60, 0.7), `a` at (60, 0.2)."""
    rows = []
    point = 0
    for r in (60.0, 200.0):
        for mu in (0.2, 0.7):
            for v in ("hybrid/fixed", "hybrid/all"):
                fails_at = (60.0, 0.7) if v == "hybrid/fixed" else (60.0, 0.2)
                diverged = (r, mu) == fails_at
                rows.append({"scenario": "s", "variant": v, "point": point, "episode": 0, "r": r, "mu": mu,
                             "ok": True, "diverged": diverged, "rmse_ey": 5.0 if diverged else 0.01 + 0.001 * point,
                             "max_abs_ey": 9.0 if diverged else 0.1})
            point += 1
    return rows


def test_selection_rule_on_a_doctored_frame():
    f = _frame(_rows())
    limit = LimitLine(speed=15.0, radius="r", mu="mu", margin=0.2)
    assert demand_ratio(limit, {"r": 60.0, "mu": 0.7}, {}) == pytest.approx(225 / (60 * 0.7 * 9.81))
    picks = discriminating(f, limit, ["r", "mu"], {}, keep=5)
    # (60, 0.2) needs 1.9 μg: not holdable, its failure is physics; (60, 0.7) needs 0.56 μg and one fails there
    assert [(p.values, p.failing) for p in picks] == [({"r": 60.0, "mu": 0.7}, ("hybrid/fixed",))]
    assert discriminating(f, LimitLine(speed=15.0, radius="r", mu="mu", margin=0.5), ["r", "mu"], {}) == []
    # the pick as a suite scenario: the base with the study's set and the point's values
    base = {"name": "b", "road": {"weather": {"events": [{"friction": 0.3}]}}}
    sc = point_scenario(base, {"plant.model": "nonlinear"}, picks[0], "n")
    assert sc["plant"] == {"model": "nonlinear"} and sc["r"] == 60.0 and sc["name"] == "n"
    assert base["name"] == "b"


def test_paired_failure_rate_difference_counts_divergent_pairs():
    f = _frame(_rows())
    d = paired_failed(f, "hybrid/all", "hybrid/fixed")
    assert d.n == 4 and d.value == pytest.approx(0.0)  # one more failure each way
    d = paired_failed(f.where(r=60.0, mu=0.7), "hybrid/all", "hybrid/fixed")
    assert (d.n, d.value) == (1, -1.0)
    pairs = family_pairs(f, "hybrid", ["fixed", "all"], points={2, 3})
    assert [p["a"] for p in pairs] == ["hybrid/all"] and pairs[0]["failed"]["value"] == 0.0
    assert pairs[0]["rmse_ey"]["n"] == 2


def test_heatmap_with_the_limit_is_written(tmp_path):
    f = _frame(_rows())
    limit = LimitLine(speed=15.0, radius="r", mu="mu")
    paths = heatmaps(f, ["r", "mu"], tmp_path, "failed", limit, {})
    assert paths == [tmp_path / "heatmap_s_failed.png"] and paths[0].stat().st_size > 5000


def test_near_limit_tier_keeps_disagreeing_points_inside_the_friction():
    rows = []
    cases = {(60.0, 0.45): ("hybrid/fixed",), (40.0, 0.6): ("hybrid/fixed", "hybrid/all"),
             (60.0, 0.2): ("hybrid/fixed",), (200.0, 0.7): ()}
    for point, ((r, mu), fails) in enumerate(cases.items()):  # ρ = 0.85, 0.96, 1.91, 0.16
        for v in ("hybrid/fixed", "hybrid/all"):
            rows.append({"scenario": "s", "variant": v, "point": point, "episode": 0, "r": r, "mu": mu, "ok": True,
                         "diverged": v in fails, "rmse_ey": 0.01, "max_abs_ey": 0.1})
    f = _frame(rows)
    limit = LimitLine(speed=15.0, radius="r", mu="mu", margin=0.2)
    near = near_limit(f, limit, ["r", "mu"], {}, keep=3)
    # 0.96: both fail (no disagreement); 1.91: beyond the friction; 0.16: nobody fails
    assert [(p.point, p.failing) for p in near] == [(0, ("hybrid/fixed",))]
    assert near[0].ratio == pytest.approx(225 / (60 * 0.45 * 9.81))
    assert discriminating(f, limit, ["r", "mu"], {}, keep=3) == []


def _seeded_rows():
    """A (seed, radius, μ) grid, seed first: `hybrid/fixed` fails at (60, 0.7) in seeds 1 and 3 of 0-4
    and at (60, 0.2) in every seed; `mpc` is pinned to seed 0 and fails at (60, 0.2) only."""
    rows, point = [], 0
    for seed in range(5):
        for r in (60.0, 200.0):
            for mu in (0.2, 0.7):
                for v in ("mpc", "hybrid/fixed"):
                    if v == "mpc" and seed:
                        continue
                    diverged = (r, mu) == (60.0, 0.2) or (v == "hybrid/fixed" and (r, mu) == (60.0, 0.7)
                                                           and seed in (1, 3))
                    rows.append({"scenario": "s", "variant": v, "point": point, "episode": 0, "seed": seed, "r": r,
                                 "mu": mu, "ok": True, "diverged": diverged, "rmse_ey": 5.0 if diverged else 0.01,
                                 "max_abs_ey": 9.0 if diverged else 0.1 * (seed + 1)})
                point += 1
    return rows


def test_heatmap_cells_pool_the_grid_key_not_drawn():
    f = _frame(_seeded_rows())
    xs, ys, z = heatmap_grid(f, ("r", "mu"), "failed")
    assert (xs, ys, list(z)) == ([60.0, 200.0], [0.2, 0.7], ["mpc", "hybrid/fixed"])
    # z[y, x]: the failure rate over the five seeds (2 of 5 at (60, 0.7)); the pinned MPC over its one episode
    np.testing.assert_array_equal(z["hybrid/fixed"], [[1.0, 0.0], [0.4, 0.0]])
    np.testing.assert_array_equal(z["mpc"], [[1.0, 0.0], [0.0, 0.0]])
    # a metric: the mean over the converged episodes of every seed (seeds 0, 2, 4 at (60, 0.7))
    _, _, m = heatmap_grid(f, ("r", "mu"), "max_abs_ey")
    assert m["hybrid/fixed"][1, 0] == pytest.approx(np.mean([0.1, 0.3, 0.5]))
    assert m["hybrid/fixed"][1, 1] == pytest.approx(0.3) and np.isnan(m["hybrid/fixed"][0, 0])
    assert m["mpc"][1, 1] == pytest.approx(0.1)
    # drawn over (seed, μ) instead, the radius is pooled: at seed 1, μ 0.7 one of the two radii fails
    xs2, _, z2 = heatmap_grid(f, ("seed", "mu"), "failed")
    assert xs2 == [0, 1, 2, 3, 4] and z2["hybrid/fixed"][1].tolist() == [0.0, 0.5, 0.0, 0.5, 0.0]
    assert np.isnan(z2["mpc"][1, 1]) and z2["mpc"][0, 0] == 0.5


def test_selection_rule_reads_a_map_point_over_its_seeds():
    f = _frame(_seeded_rows())
    points = map_points(f, ["r", "mu"])
    # one map point per (r, μ), numbered by its seed-0 point, holding every seed's rows
    assert [(p, v) for p, v, _ in points] == [(0, {"r": 60.0, "mu": 0.2}), (1, {"r": 60.0, "mu": 0.7}),
                                              (2, {"r": 200.0, "mu": 0.2}), (3, {"r": 200.0, "mu": 0.7})]
    assert [int(m.sum()) for _, _, m in points] == [6, 6, 6, 6]
    limit = LimitLine(speed=15.0, radius="r", mu="mu", margin=0.2)
    picks = discriminating(f, limit, ["r", "mu"], {}, keep=5)
    # (60, 0.7): holdable, hybrid/fixed fails in 2 of its 5 seeds, so the point discriminates
    assert [(p.point, p.failing) for p in picks] == [(1, ("hybrid/fixed",))]
    assert picks[0].failed_of == (("mpc", 0, 1), ("hybrid/fixed", 2, 5))
    # on seed 0 alone nothing fails there: the two readings differ
    seed0 = Frame({k: v[f["seed"] == 0] for k, v in f.cols.items()})
    assert discriminating(seed0, limit, ["r", "mu"], {}, keep=5) == []


def test_the_stress_study_files_load_with_their_limit():
    files = sorted((ROOT / "scenarios" / "stress").glob("*.*.*.yaml"))
    assert len(files) == 12
    for path in files:
        study = load_study(path)
        assert study.spec.heatmap.limit is not None and study.spec.grid["controller.sac.seed"] == [0, 1, 2, 3, 4]
        # 13 SAC-using variants x 25 map points x 5 seeds, the MPC (pinned) at seed 0 only
        assert len(study.cells) == 13 * 25 * 5 + 25
        assert {c.label["controller.sac.seed"] for c in study.cells if c.label["variant"] == "mpc"} == {0}
        assert study.spec.heatmap_axes() == tuple(list(study.spec.grid)[1:])
        numbers = study.axis_numbers()
        if "road.net" in numbers:
            assert sorted(numbers["road.net"].values()) == [float(r) for r in STRESS_RADII_M]


def test_batch_draws_several_heatmaps_with_the_limit_and_reports_the_failure_difference(tmp_path):
    from cosim.cli import main

    nominal = ROOT / "scenarios" / "paper" / "nominal.yaml"
    study = tmp_path / "s.yaml"
    study.write_text(f"""name: t
scenarios: [{nominal}]
set: {{steps: 10}}
variants: {{mpc: {{controller.kind: mpc}}, pid: {{controller.kind: pid}}}}
reference: mpc
grid: {{vehicle.vx_mps: [10.0, 20.0], road.mu: [0.5, 1.0]}}
heatmap: {{limit: {{speed: vehicle.vx_mps, radius: 60.0, mu: road.mu}}}}
""")
    out = tmp_path / "out"
    assert main(["batch", str(study), "--out", str(out), "--workers", "1", "--heatmap", "failed,max_abs_ey"]) == 0
    for metric in ("failed", "max_abs_ey"):
        assert (out / f"heatmap_nominal_{metric}.png").stat().st_size > 5000
    report = (out / "report.md").read_text()
    assert "| Δfailed |" in report and "| nominal | pid − mpc | 4 | 0.0 [0.0, 0.0] % |" in report


def test_the_stress_report_without_results_writes_nothing(tmp_path, capsys):
    """Run without study results, the report must not drop the committed picks the suite names."""
    import importlib.util

    here = Path(__file__).resolve().parents[1] / "scenarios" / "stress"
    spec = importlib.util.spec_from_file_location("stress_report", here / "stress_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    before = {p: p.read_bytes() for p in [*(here / "suite").glob("stress_*.yaml"), here / "report.md"]}
    assert before and module.main(["--runs", str(tmp_path)]) == 2
    assert "no study results" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in before} == before
    assert sorted((here / "suite").glob("stress_*.yaml")) == sorted(p for p in before if p.suffix == ".yaml")


def test_the_stress_report_reproduces_the_committed_picks_from_the_committed_results(tmp_path):
    """From `scenarios/stress/results` (every study over SAC seeds 0-4) the rule read over every seed (the default
    `--picks pooled`) must write the committed suite cases byte for byte, and no other; without --write-suite
    nothing is written."""
    import importlib.util
    import shutil

    here = ROOT / "scenarios" / "stress"
    copy = tmp_path / "scenarios" / "stress"
    shutil.copytree(here, copy, ignore=shutil.ignore_patterns("*.png"))
    (tmp_path / "sumo_nets").symlink_to(ROOT / "sumo_nets")
    spec = importlib.util.spec_from_file_location("stress_report_copy", copy / "stress_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    committed = sorted(p.name for p in (here / "suite").glob("stress_*.yaml"))
    (copy / "report.md").unlink()
    assert module.main(["--runs", str(copy / "results")]) == 0
    assert (copy / "report.md").read_text() == (here / "report.md").read_text()
    assert sorted(p.name for p in (copy / "suite").glob("stress_*.yaml")) == committed and committed
    for p in (copy / "suite").glob("stress_*.yaml"):
        p.unlink()
    assert module.main(["--runs", str(copy / "results"), "--write-suite"]) == 0
    assert sorted(p.name for p in (copy / "suite").glob("stress_*.yaml")) == committed
    for name in committed:
        assert (copy / "suite" / name).read_bytes() == (here / "suite" / name).read_bytes()
