"""The stress maps' summary and the suite's discriminating cases, from the studies' Parquet results.

    python scenarios/stress/stress_report.py [--runs runs/stress] [--keep 1]

For every study file `scenarios/stress/<map>.<plant>.<mpc>.yaml` whose results are in
`<runs>/<map>.<plant>.<mpc>/episodes.parquet` (`cosim batch ... --out` there): writes
`scenarios/stress/report.md` (failures and max|e_y| per variant, all points and the
holdable ones; the filter's interventions; every scheduler against fixed λ, paired) and
applies the selection rule of `cosim.stress_select` (both tiers; `--keep` points per study and tier),
writing each pick as `scenarios/stress/suite/<study>-p<point>.yaml` for scenarios/suite.yaml, and
copies the studies' heatmaps here as `heatmap_<study>_<metric>.png` (64-colour palette PNGs).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from cosim.results_store import read_table  # noqa: E402
from cosim.stress_select import demand_ratio, discriminating, family_pairs, near_limit, point_scenario  # noqa: E402
from cosim.study import load_study  # noqa: E402
from cosim.study_report import Frame, _float, _iv  # noqa: E402

SCHEDULERS = ["fixed", "state", "v2x", "residual", "all", "oracle"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=HERE.parents[1] / "runs" / "stress")
    ap.add_argument("--keep", type=int, default=1)
    args = ap.parse_args(argv)
    lines = ["# Stress maps: summary", "",
             "Written by `python scenarios/stress/stress_report.py` from the studies' `episodes.parquet`. "
             "ρ = v²/(R μ g); holdable: ρ ≤ 1 − margin = 0.8. Failed = diverged (max|e_y| > 1 m) or errored. "
             "Intervals: Wilson (rates), bootstrap (means, paired differences).", ""]
    picks_out = []
    pooled: list[tuple[Frame, set]] = []
    studies = sorted(HERE.glob("*.*.*.yaml"))
    if not any((args.runs / p.stem / "episodes.parquet").is_file() for p in studies):
        print(f"stress_report: no study results under {args.runs} (run the studies with `cosim batch ... --out` "
              "there, or pass --runs scenarios/stress/results for the committed ones); nothing written",
              file=sys.stderr)
        return 2
    (HERE / "suite").mkdir(exist_ok=True)
    for old in (HERE / "suite").glob("stress_*.yaml"):  # the picks are the rule's output: none survive a rerun
        old.unlink()
    for path in studies:
        study = load_study(path)
        out = args.runs / path.stem
        if not (out / "episodes.parquet").is_file():
            print(f"{path.name}: no results in {out}, skipped")
            continue
        f = Frame.from_table(read_table(out))
        for png in sorted(out.glob("heatmap_*.png")):  # committed beside the study, as 64-colour palette PNGs
            metric = png.stem.rsplit("_", 1)[-1] if png.stem.endswith("failed") else "max_abs_ey"
            Image.open(png).convert("RGB").quantize(64).save(HERE / f"heatmap_{path.stem}_{metric}.png",
                                                             optimize=True)
        limit, grid, numbers = study.spec.heatmap.limit, list(study.spec.grid), study.axis_numbers()
        ratio = {}
        for p in f.values("point"):
            first = int((f["point"] == p).nonzero()[0][0])
            ratio[p] = demand_ratio(limit, {k: f[k][first] for k in grid}, numbers)
        hold = {p for p, r in ratio.items() if r <= 1.0 - limit.margin}
        pooled.append((Frame({**f.cols, "scenario": np.full(f.n, study.spec.name, dtype=object)}), hold))
        lines += [f"## `{study.spec.name}`", "",
                  f"{len(ratio)} points, {len(hold)} holdable; errors: {int((~f.ok).sum())} episodes.", "",
                  "| variant | failed (all points) | failed (holdable) | worst max|e_y| holdable [m] "
                  "| RMSE holdable, converged [m] |", "|---|---|---|---|---|"]
        for v in f.values("variant"):
            g = f.where(variant=v)
            fail = ~g.converged
            inh = np.array([p in hold for p in g["point"]], dtype=bool)
            mx = _float(g["max_abs_ey"][g.ok & inh])
            rm = _float(g["rmse_ey"][g.converged & inh])
            lines.append(f"| {v} | {int(fail.sum())}/{g.n} | {int((fail & inh).sum())}/{int(inh.sum())} | "
                         f"{np.nanmax(mx) if len(mx) else float('nan'):.3g} | "
                         f"{np.mean(rm) if len(rm) else float('nan'):.4f} |")
        lines += ["", "Paired against fixed λ (same point), Δ = scheduler − fixed:", "",
                  "| pair | points | Δfailed, all points | ΔRMSE all (converged pairs) [m] | Δfailed, holdable "
                  "| ΔRMSE holdable [m] |", "|---|---|---|---|---|---|"]
        for fam in ("hybrid", "filter"):
            every = family_pairs(f, fam, SCHEDULERS)
            held = {p["a"]: p for p in family_pairs(f, fam, SCHEDULERS, points=hold)}
            for p in every:
                h = held[p["a"]]
                lines.append(f"| {p['a']} − {p['b']} | {p['failed']['n']} | {_iv(p['failed'], pct=True)} | "
                             f"{_iv(p['rmse_ey'], 5)} | {_iv(h['failed'], pct=True)} | {_iv(h['rmse_ey'], 5)} |")
        filt = [v for v in f.values("variant") if v.startswith("filter/")]
        if filt:
            lines += ["", "Safety filter, per episode (mean; max |δ−δ_SAC| over them): at the holdable points "
                      "(converged episodes) and at every point (every episode that ran, divergent ones included). "
                      "`constrained` = steps where the blend would break a constraint and the QP acted:", "",
                      "| variant | points | episodes | constrained steps | slack active | backup used "
                      "| mean |δ−δ_SAC| [rad] | max |δ−δ_SAC| [rad] |", "|---|---|---|---|---|---|---|---|"]
            for v in filt:
                g = f.where(variant=v)
                inh = np.array([p in hold for p in g["point"]], dtype=bool)
                for label, sel in (("holdable", g.converged & inh), ("all", g.ok)):
                    if not sel.any():
                        continue
                    c = {k: _float(g[k][sel]) for k in (
                        "filter_steps", "filter_constrained", "filter_slack_active", "filter_backup_used",
                        "filter_intervention_mean_abs", "filter_intervention_max_abs")}
                    lines.append(f"| {v} | {label} | {int(sel.sum())} | {np.mean(c['filter_constrained']):.1f} of "
                                 f"{np.mean(c['filter_steps']):.0f} | {np.mean(c['filter_slack_active']):.1f} | "
                                 f"{np.mean(c['filter_backup_used']):.1f} | "
                                 f"{np.mean(c['filter_intervention_mean_abs']):.4f} | "
                                 f"{np.max(c['filter_intervention_max_abs']):.3f} |")
        split = []  # every point where the variants disagree (some fail, some hold), holdable or not
        for p in sorted(ratio, key=ratio.get):
            g = f.where(point=p)
            fails = [v for v in g.values("variant") if (~g.where(variant=v).converged).any()]
            if 0 < len(fails) < len(g.values("variant")):
                first = int((f["point"] == p).nonzero()[0][0])
                where = ", ".join(f"{k}={f[k][first]}" for k in grid)
                split.append(f"| {p} | {where} | {ratio[p]:.3f} | {', '.join(fails)} |")
        lines += ["", "Points where the variants disagree (some fail, the others hold):", ""]
        lines += (["| point | values | ρ | failing |", "|---|---|---|---|", *split] if split else ["none"])
        picks = discriminating(f, limit, grid, numbers, keep=args.keep)
        near = near_limit(f, limit, grid, numbers, keep=args.keep)
        base = yaml.safe_load((path.parent / study.spec.scenarios[0]).read_text())

        def said(ps):
            return ", ".join(f"point {p.point} ({', '.join(f'{k}={v}' for k, v in p.values.items())}, "
                             f"ρ = {p.ratio:.3f}; failing: {', '.join(p.failing)})" for p in ps)

        lines += ["", "Selection rule, tier 1 (holdable, ρ ≤ 0.8, a variant fails): "
                  + (said(picks) or "none"),
                  "", "Tier 2 (near the limit, 0.8 < ρ ≤ 1, the variants disagree): " + (said(near) or "none"), ""]
        for tier, ps in (("", picks), ("near-", near)):
            for p in ps:
                name = f"stress_{tier}{study.spec.name}-p{p.point}"
                data = point_scenario(base, study.spec.set, p, name)
                target = HERE / "suite" / f"{name}.yaml"
                header = (f"# Picked by scenarios/stress/stress_report.py (rule: cosim/stress_select.py, tier "
                          f"{2 if tier else 1}) from study {path.name}, point {p.point}:\n# rho = v^2/(R mu g) = "
                          f"{p.ratio:.3f}; failing there: {', '.join(p.failing)}.\n")
                target.write_text(header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
                picks_out.append(target)
    if pooled:
        every = Frame({k: np.concatenate([g.cols[k] for g, _ in pooled]) for k in pooled[0][0].cols
                       if all(k in g.cols for g, _ in pooled)})
        held = np.concatenate([[p in h for p in g["point"]] for g, h in pooled]).astype(bool)
        holdf = Frame({k: v[held] for k, v in every.cols.items()})
        head = ["## Pooled over the studies below", "",
                f"Every scheduler against fixed λ, paired on (study, point): {len(pooled)} studies; "
                "Δ = scheduler − fixed.", "",
                "| pair | pairs | Δfailed, all points | ΔRMSE all (converged pairs) [m] | holdable pairs "
                "| Δfailed, holdable | ΔRMSE holdable [m] |", "|---|---|---|---|---|---|---|"]
        for fam in ("hybrid", "filter"):
            h = {p["a"]: p for p in family_pairs(holdf, fam, SCHEDULERS)}
            for p in family_pairs(every, fam, SCHEDULERS):
                q = h[p["a"]]
                head.append(f"| {p['a']} − {p['b']} | {p['failed']['n']} | {_iv(p['failed'], pct=True)} | "
                            f"{_iv(p['rmse_ey'], 5)} | {q['failed']['n']} | {_iv(q['failed'], pct=True)} | "
                            f"{_iv(q['rmse_ey'], 5)} |")
        lines[4:4] = head + [""]
    (HERE / "report.md").write_text("\n".join(lines) + "\n")
    for t in picks_out:
        print(t.relative_to(HERE.parent))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
