"""The stress maps' summary and the suite's discriminating cases, from the studies' Parquet results.

    python scenarios/stress/stress_report.py [--runs runs/stress] [--keep 1] [--picks first|pooled] [--write-suite]

For every study file `scenarios/stress/<map>.<plant>.<mpc>.yaml` whose results are in
`<runs>/<map>.<plant>.<mpc>/episodes.parquet` (`cosim batch ... --out` there): writes
`scenarios/stress/report.md` (failures and max|e_y| per variant, all points and the
holdable ones; the filter's interventions; every scheduler against fixed λ, paired) and
applies the selection rule of `cosim.stress_select` (both tiers; `--keep` points per study and tier),
comparing each pick, as the scenario `scenarios/stress/suite/<study>-p<point>.yaml` it would be, with
the committed suite cases (which scenarios/suite.yaml and the ablation name), and copies the
studies' heatmaps here as `heatmap_<study>_<metric>.png` (64-colour palette PNGs). Only with
`--write-suite` does it replace `suite/stress_*.yaml` by the picks (a change there cascades into
the suite and its ablation, so it is a decision, not a side effect of a report).

The studies have a third grid key, the SAC seed, pooled over (the map is `heatmap.axes`).
The rule is applied twice: to every seed (`cosim.stress_select`: a variant fails at a map
point if it fails in at least one seed) and to the rows at the first value of every key not
drawn (seed 0: the 2-D maps as first run, from which the first four picks were made). `--picks`
says which of the two `--write-suite` writes (default `pooled`, every seed: the rule the committed
picks come from); the report gives both.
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
from cosim.stats import wilson  # noqa: E402
from cosim.stress_select import (  # noqa: E402
    demand_ratio,
    discriminating,
    family_pairs,
    map_points,
    near_limit,
    point_scenario,
)
from cosim.study import load_study  # noqa: E402
from cosim.study_report import Frame, _float, _iv  # noqa: E402

SCHEDULERS = ["fixed", "state", "v2x", "residual", "all", "oracle"]


def _rows(f: Frame, mask) -> Frame:
    return Frame({k: v[np.asarray(mask, dtype=bool)] for k, v in f.cols.items()})


def missing_keys(f: Frame, study) -> list[str]:
    """Grid keys of the study file that the table has no column for: results of the study before the key
    was added (the seed-0 maps), whose rows are all at the key's first value (the default they ran with)."""
    return [k for k in study.spec.grid if k not in f.cols]


def first_slice(f: Frame, study) -> Frame:
    """The rows at the first grid value of every grid key not drawn (seed 0): the 2-D map of one seed."""
    axes = study.spec.heatmap_axes()
    mask = np.ones(f.n, dtype=bool)
    for key, values in study.spec.grid.items():
        if key not in axes and key in f.cols:
            mask &= np.array([v == values[0] for v in f[key]], dtype=bool)
    return _rows(f, mask)


def _k_of_n(k: int, n: int) -> str:
    e = wilson(k, n).as_dict()
    return f"{k}/{n} ({_iv(e, pct=True)})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=HERE.parents[1] / "runs" / "stress")
    ap.add_argument("--keep", type=int, default=1)
    ap.add_argument("--picks", choices=("first", "pooled"), default="pooled",
                    help="which rule's picks --write-suite writes: seed 0's rows (first) or every seed (pooled)")
    ap.add_argument("--write-suite", action="store_true", help="replace suite/stress_*.yaml by the picks")
    args = ap.parse_args(argv)
    lines = ["# Stress maps: summary", "",
             "Written by `python scenarios/stress/stress_report.py` from the studies' `episodes.parquet`. "
             "ρ = v²/(R μ g); holdable: ρ ≤ 1 − margin = 0.8. Failed = diverged (max|e_y| > 1 m) or errored. "
             "Intervals: Wilson (rates), bootstrap (means, paired differences). Every study runs SAC seeds "
             "0–4 (`controller.sac.seed`, a third grid key; the MPC, which runs no policy, at seed 0 only): "
             "rates are over the seeds, paired differences are paired on (point, seed). \"Seed 0\" columns "
             "are the same figures on the seed-0 rows alone (the maps as first run).", ""]
    would = []  # (study, tier, pooled picks, seed-0 picks) where the two rules differ
    older = []  # studies whose results predate a grid key (seed 0 only)
    pooled: list[tuple[Frame, set, Frame]] = []
    studies = sorted(HERE.glob("*.*.*.yaml"))
    if not any((args.runs / p.stem / "episodes.parquet").is_file() for p in studies):
        print(f"stress_report: no study results under {args.runs} (run the studies with `cosim batch ... --out` "
              "there, or pass --runs scenarios/stress/results for the committed ones); nothing written",
              file=sys.stderr)
        return 2
    committed = {p.name: p.read_text() for p in sorted((HERE / "suite").glob("stress_*.yaml"))}
    made: dict[str, dict[str, str]] = {"first": {}, "pooled": {}}  # rule -> file name -> text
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
        limit, numbers = study.spec.heatmap.limit, study.axis_numbers()
        grid = list(study.spec.heatmap_axes())
        f0 = first_slice(f, study)
        mpoints = map_points(f, grid)
        ratio = {}
        for p in f.values("point"):
            first = int((f["point"] == p).nonzero()[0][0])
            ratio[p] = demand_ratio(limit, {k: f[k][first] for k in grid}, numbers)
        hold = {p for p, r in ratio.items() if r <= 1.0 - limit.margin}
        tag = np.full(f.n, study.spec.name, dtype=object)
        pooled.append((Frame({**f.cols, "scenario": tag}), hold, first_slice(Frame({**f.cols, "scenario": tag}),
                                                                             study)))
        nhold = sum(1 for _, values, _ in mpoints if demand_ratio(limit, values, numbers) <= 1.0 - limit.margin)
        missing = missing_keys(f, study)
        if missing:
            older.append(study.spec.name)
        lines += [f"## `{study.spec.name}`", "",
                  *([f"**Not yet rerun over {', '.join(missing)}**: these are the results of the study before "
                     f"that grid key was added, every row at its first value (seed 0).", ""] if missing else []),
                  f"{len(mpoints)} map points, {nhold} holdable, × {len(ratio) // len(mpoints)} SAC seeds "
                  f"({f.n} episodes); errors: {int((~f.ok).sum())} episodes.", "",
                  "| variant | failed (all points) | failed (holdable) | failed, seed 0 (all / holdable) "
                  "| worst max|e_y| holdable [m] | RMSE holdable, converged [m] |", "|---|---|---|---|---|---|"]
        for v in f.values("variant"):
            g, g0 = f.where(variant=v), f0.where(variant=v)
            fail, fail0 = ~g.converged, ~g0.converged
            inh = np.array([p in hold for p in g["point"]], dtype=bool)
            inh0 = np.array([p in hold for p in g0["point"]], dtype=bool)
            mx = _float(g["max_abs_ey"][g.ok & inh])
            rm = _float(g["rmse_ey"][g.converged & inh])
            lines.append(f"| {v} | {_k_of_n(int(fail.sum()), g.n)} | "
                         f"{_k_of_n(int((fail & inh).sum()), int(inh.sum()))} | "
                         f"{int(fail0.sum())}/{g0.n} / {int((fail0 & inh0).sum())}/{int(inh0.sum())} | "
                         f"{np.nanmax(mx) if len(mx) else float('nan'):.3g} | "
                         f"{np.mean(rm) if len(rm) else float('nan'):.4f} |")
        lines += ["", "Paired against fixed λ (same point and seed), Δ = scheduler − fixed:", "",
                  "| pair | pairs | Δfailed, all points | ΔRMSE all (converged pairs) [m] | Δfailed, holdable "
                  "| ΔRMSE holdable [m] | Δfailed, seed 0 |", "|---|---|---|---|---|---|---|"]
        for fam in ("hybrid", "filter"):
            every = family_pairs(f, fam, SCHEDULERS)
            held = {p["a"]: p for p in family_pairs(f, fam, SCHEDULERS, points=hold)}
            zero = {p["a"]: p for p in family_pairs(f0, fam, SCHEDULERS)}
            for p in every:
                h, z = held[p["a"]], zero[p["a"]]
                lines.append(f"| {p['a']} − {p['b']} | {p['failed']['n']} | {_iv(p['failed'], pct=True)} | "
                             f"{_iv(p['rmse_ey'], 5)} | {_iv(h['failed'], pct=True)} | {_iv(h['rmse_ey'], 5)} | "
                             f"{_iv(z['failed'], pct=True)} |")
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
        split, seeds_split = [], []  # map points where the variants disagree; where the seeds do
        failed = ~f.converged
        for point, values, rows in sorted(mpoints, key=lambda m: (demand_ratio(limit, m[1], numbers), m[0])):
            counts = [(v, int((failed & rows & (f["variant"] == v)).sum()), int((rows & (f["variant"] == v)).sum()))
                      for v in f.values("variant")]
            fails = [(v, k, n) for v, k, n in counts if k]
            where = ", ".join(f"{k}={v}" for k, v in values.items())
            rho = demand_ratio(limit, values, numbers)
            if 0 < len(fails) < len(counts):
                split.append(f"| {point} | {where} | {rho:.3f} | {', '.join(f'{v} {k}/{n}' for v, k, n in fails)} |")
            mixed = [(v, k, n) for v, k, n in counts if 0 < k < n]
            if mixed:
                seeds_split.append(f"| {point} | {where} | {rho:.3f} | "
                                   f"{', '.join(f'{v} {_k_of_n(k, n)}' for v, k, n in mixed)} |")
        lines += ["", "Map points where the variants disagree (some fail in at least one seed, the others hold in "
                  "every seed); failing: failed seeds / seeds:", ""]
        lines += (["| point | values | ρ | failing |", "|---|---|---|---|", *split] if split else ["none"])
        lines += ["", "Map points where the seeds disagree (a variant fails in some seeds and holds in the others; "
                  "failure rate over the seeds, Wilson 95 %):", ""]
        lines += (["| point | values | ρ | variants |", "|---|---|---|---|", *seeds_split] if seeds_split
                  else ["none"])
        rule = {"pooled": (discriminating(f, limit, grid, numbers, keep=args.keep),
                           near_limit(f, limit, grid, numbers, keep=args.keep)),
                "first": (discriminating(f0, limit, grid, numbers, keep=args.keep),
                          near_limit(f0, limit, grid, numbers, keep=args.keep))}
        base = yaml.safe_load((path.parent / study.spec.scenarios[0]).read_text())

        def said(ps):
            return ", ".join(f"point {p.point} ({', '.join(f'{k}={v}' for k, v in p.values.items())}, "
                             f"ρ = {p.ratio:.3f}; failing: {', '.join(p.failing)})" for p in ps)

        for tier in (0, 1):
            if [p.point for p in rule["pooled"][tier]] != [p.point for p in rule["first"][tier]]:
                would.append((study.spec.name, tier + 1, said(rule["pooled"][tier]) or "none",
                              said(rule["first"][tier]) or "none"))
        lines += ["", "Selection rule, tier 1 (holdable, ρ ≤ 0.8, a variant fails in at least one seed): "
                  + (said(rule["pooled"][0]) or "none"),
                  "", "Tier 2 (near the limit, 0.8 < ρ ≤ 1, the variants disagree): "
                  + (said(rule["pooled"][1]) or "none"),
                  "", "The same rule on the seed-0 rows alone: tier 1 " + (said(rule["first"][0]) or "none")
                  + "; tier 2 " + (said(rule["first"][1]) or "none") + ".",
                  ""]
        for which, (ps1, ps2) in rule.items():
            for tier, ps in (("", ps1), ("near-", ps2)):
                for p in ps:
                    name = f"stress_{tier}{study.spec.name}-p{p.point}"
                    data = point_scenario(base, study.spec.set, p, name)
                    header = (f"# Picked by scenarios/stress/stress_report.py (rule: cosim/stress_select.py, tier "
                              f"{2 if tier else 1}) from study {path.name}, point {p.point}:\n# rho = v^2/(R mu g) = "
                              f"{p.ratio:.3f}; failing there: {', '.join(p.failing)}.\n")
                    made[which][f"{name}.yaml"] = header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    if pooled:
        def concat(frames):
            return Frame({k: np.concatenate([g.cols[k] for g in frames]) for k in frames[0].cols
                          if all(k in g.cols for g in frames)})

        every = concat([g for g, _, _ in pooled])
        held = np.concatenate([[p in h for p in g["point"]] for g, h, _ in pooled]).astype(bool)
        holdf = _rows(every, held)
        zero = concat([z for _, _, z in pooled])
        zheld = _rows(zero, np.concatenate([[p in h for p in z["point"]] for _, h, z in pooled]).astype(bool))
        head = ["## Pooled over the studies below", "",
                f"Every scheduler against fixed λ, paired on (study, point, seed): {len(pooled)} studies; "
                "Δ = scheduler − fixed. Seed 0: the same on the seed-0 rows alone (the maps as first run)."
                + (f" {len(older)} of them have seed 0 only (not yet rerun over the seeds): "
                   + ", ".join(f"`{o}`" for o in older) + "." if older else ""), "",
                "| pair | pairs | Δfailed, all points | ΔRMSE all (converged pairs) [m] | holdable pairs "
                "| Δfailed, holdable | ΔRMSE holdable [m] | seed 0: Δfailed, all | seed 0: Δfailed, holdable |",
                "|---|---|---|---|---|---|---|---|---|"]
        for fam in ("hybrid", "filter"):
            h = {p["a"]: p for p in family_pairs(holdf, fam, SCHEDULERS)}
            z = {p["a"]: p for p in family_pairs(zero, fam, SCHEDULERS)}
            zh = {p["a"]: p for p in family_pairs(zheld, fam, SCHEDULERS)}
            for p in family_pairs(every, fam, SCHEDULERS):
                q = h[p["a"]]
                head.append(f"| {p['a']} − {p['b']} | {p['failed']['n']} | {_iv(p['failed'], pct=True)} | "
                            f"{_iv(p['rmse_ey'], 5)} | {q['failed']['n']} | {_iv(q['failed'], pct=True)} | "
                            f"{_iv(q['rmse_ey'], 5)} | {_iv(z[p['a']]['failed'], pct=True)} | "
                            f"{_iv(zh[p['a']]['failed'], pct=True)} |")
        head += ["", "## The selection rule over five seeds", ""]
        if would:
            head += ["The rule on every seed (a variant fails at a map point if it fails in at least one seed) "
                     "picks differently from the rule on seed 0 alone (the maps as first run) here:", "",
                     "| study | tier | every seed | seed 0 alone |", "|---|---|---|---|"]
            head += [f"| {s_} | {t} | {a} | {b} |" for s_, t, a, b in would]
        else:
            head += ["The rule on every seed picks the same points as on seed 0 alone."]

        def status(name: str, which: str) -> str:
            if name not in made[which]:
                return "—"
            if name not in committed:
                return "picked, not in `suite/` (new)"
            return "picked, identical" if made[which][name] == committed[name] else "picked, differs from `suite/`"

        names = sorted(set(committed) | set(made["first"]) | set(made["pooled"]))
        head += ["", "Each pick as a suite case, against the committed `suite/` (which `scenarios/suite.yaml` and the "
                 "ablation name; `--write-suite` replaces it, from the `--picks` rule):", "",
                 "| suite case | in `suite/` | seed-0 rule | every-seed rule |", "|---|---|---|---|"]
        head += [f"| `{n}` | {'yes' if n in committed else 'no'} | {status(n, 'first')} | {status(n, 'pooled')} |"
                 for n in names]
        lines[4:4] = head + [""]
    (HERE / "report.md").write_text("\n".join(lines) + "\n")
    if args.write_suite:
        (HERE / "suite").mkdir(exist_ok=True)
        for old in (HERE / "suite").glob("stress_*.yaml"):  # the picks are the rule's output: none survive
            old.unlink()
        for name, text in made[args.picks].items():
            (HERE / "suite" / name).write_text(text)
            print(f"stress/suite/{name}")
    else:
        for name in sorted(made[args.picks]):
            same = committed.get(name) == made[args.picks][name]
            print(f"stress/suite/{name}: {'in suite/' if same else 'NOT in suite/ as picked'} (not written; "
                  "--write-suite writes the picks)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
