"""Group statistics of a study's episode table: report.md, report.json, heatmaps; the gates' statistics.

Conventions (the project's, as in `cosim ablate` and `metrics.json`):
- an errored episode (`ok` false) is never a success: it has no metrics here, is counted
  in `errors`, and a gate on a group that holds one fails (`cosim.gates`);
- `mean(m)` is over the episodes that ran and converged (a divergent episode's RMSE is
  unbounded, its share is `rate(diverged)`), with a bootstrap 95 % interval;
- rates carry Wilson 95 % intervals: `diverged` and `solver_fallback` (an episode with at
  least one OSQP fallback) per episode that ran, `error` and `failed` (diverged or
  errored) per episode, `v2x_rejected` per delivered V2X message;
- `paired(m, A - B)`: m under variant A minus m under variant B on the same
  (scenario, point, episode), over the pairs where both ran and converged; A and B may
  instead be two scenarios of the study, paired on (variant, point, episode);
  `paired_failed(A - B)`: the same for the failure indicator over every pair (the paired
  difference in failure rate).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from controllers.files import atomic_write
from cosim import jsonio
from cosim.stats import NONE, Estimate, bootstrap_mean, paired_difference, wilson

RATES = ("diverged", "solver_fallback", "error", "failed", "v2x_rejected")
MEANS = ("rmse_ey", "max_abs_ey", "mean_abs_delta")


class Frame:
    """Columns of the episode table as numpy object arrays, with row selection."""

    def __init__(self, cols: dict[str, np.ndarray]) -> None:
        self.cols = cols
        self.n = len(next(iter(cols.values()))) if cols else 0

    @classmethod
    def from_table(cls, table) -> Frame:
        return cls({n: np.array(table.column(n).to_pylist(), dtype=object) for n in table.column_names})

    def __getitem__(self, name: str) -> np.ndarray:
        return self.cols[name] if name in self.cols else np.full(self.n, None, dtype=object)

    def where(self, **match: Any) -> Frame:
        mask = np.ones(self.n, dtype=bool)
        for key, value in match.items():
            mask &= np.array([_same(v, value) for v in self[key]], dtype=bool)
        return Frame({k: v[mask] for k, v in self.cols.items()})

    def values(self, name: str) -> list[Any]:
        return list(dict.fromkeys(self[name].tolist()))

    @property
    def ok(self) -> np.ndarray:
        return self["ok"].astype(bool)

    @property
    def converged(self) -> np.ndarray:
        return self.ok & ~np.array([bool(v) for v in self["diverged"]], dtype=bool)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return a == b


def _float(col: np.ndarray) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in col], dtype=float)


def mean(f: Frame, metric: str) -> Estimate:
    return bootstrap_mean(_float(f[metric][f.converged]))


def extreme(f: Frame, metric: str, kind: str) -> Estimate:
    vals = _float(f[metric][f.ok])
    if not len(vals):
        return NONE
    v = float(np.max(vals) if kind == "max" else np.min(vals))
    return Estimate(v, v, v, len(vals))


def rate(f: Frame, flag: str) -> Estimate:
    ok = f.ok
    if flag == "error":
        return wilson(int((~ok).sum()), f.n)
    diverged = np.array([bool(v) for v in f["diverged"]], dtype=bool) & ok
    if flag == "failed":
        return wilson(int((~ok | diverged).sum()), f.n)
    if flag == "diverged":
        return wilson(int(diverged.sum()), int(ok.sum()))
    if flag == "solver_fallback":
        return wilson(int((_float(f["solver_fallbacks"][ok]) > 0).sum()), int(ok.sum()))
    if flag == "v2x_rejected":
        rej, acc = _float(f["v2x_rejected"][ok]), _float(f["v2x_accepted"][ok])
        has = np.isfinite(rej) & np.isfinite(acc)
        return wilson(int(rej[has].sum()), int(rej[has].sum() + acc[has].sum()))
    raise KeyError(flag)


def contrast(f: Frame, a: str, b: str) -> str | None:
    """What `A - B` contrasts: two variants, or two scenarios (e.g. spoofed - icy_curve); None if neither."""
    for dim in ("variant", "scenario"):
        if {a, b} <= set(f.values(dim)):
            return dim
    return None


def _paired_on(f: Frame, a: str, b: str, values_of) -> Estimate:
    """Paired differences a minus b on the same draw of what ``values_of(group)`` gives: (rows, values)."""
    dim = contrast(f, a, b)
    if dim is None:
        return NONE
    keys_of = [k for k in ("scenario", "variant", "point", "episode") if k != dim]
    sides = []
    for name in (a, b):
        g = f.where(**{dim: name})
        rows, values = values_of(g)
        keys = zip(*(g[k][rows].tolist() for k in keys_of), strict=True)
        sides.append(dict(zip(keys, values, strict=True)))
    common = [k for k in sides[0] if k in sides[1]]
    return paired_difference([sides[0][k] for k in common], [sides[1][k] for k in common])


def paired(f: Frame, metric: str, a: str, b: str) -> Estimate:
    """Paired differences of `metric`, a minus b, on the same draw: a and b are two variants (paired on
    scenario, point, episode) or two scenarios (paired on variant, point, episode); converged episodes."""
    return _paired_on(f, a, b, lambda g: (g.converged, _float(g[metric][g.converged])))


def paired_failed(f: Frame, a: str, b: str) -> Estimate:
    """Paired difference of the failure indicator (diverged or errored: 1, else 0), a minus b, over every
    pair of the same draw (as `paired`, but divergent and errored episodes count): the difference in
    failure rate, with a bootstrap 95 % interval."""
    return _paired_on(f, a, b, lambda g: (np.ones(g.n, dtype=bool), (~g.converged).astype(float)))


def group_stats(f: Frame) -> dict[str, Any]:
    out: dict[str, Any] = {"episodes": f.n, "errors": int((~f.ok).sum())}
    out["rates"] = {r: rate(f, r).as_dict() for r in RATES}
    out["means"] = {m: mean(f, m).as_dict() for m in MEANS}
    out["worst_max_abs_ey"] = extreme(f, "max_abs_ey", "max").as_dict()
    return out


def build_report(f: Frame, reference: str) -> dict[str, Any]:
    groups, pairs = [], []
    for scenario in f.values("scenario"):
        s = f.where(scenario=scenario)
        for variant in s.values("variant"):
            groups.append({"scenario": scenario, "variant": variant, **group_stats(s.where(variant=variant))})
        for variant in s.values("variant"):
            if variant != reference and reference in s.values("variant"):
                pairs.append({"scenario": scenario, "a": variant, "b": reference,
                              "failed": paired_failed(s, variant, reference).as_dict(),
                              **{m: paired(s, m, variant, reference).as_dict() for m in MEANS}})
    return {"reference": reference, "groups": groups, "paired": pairs}


def _iv(e: dict[str, Any], digits: int = 4, pct: bool = False) -> str:
    if e["n"] == 0 or e["value"] is None:
        return "n/a"
    k = 100.0 if pct else 1.0
    unit = " %" if pct else ""
    d = 1 if pct else digits
    return f"{e['value'] * k:.{d}f} [{e['low'] * k:.{d}f}, {e['high'] * k:.{d}f}]{unit}"


def report_markdown(rep: dict[str, Any], title: str, meta: dict[str, str]) -> str:
    lines = [f"# Study `{title}`", "", f"study hash `{meta.get('study_hash')}`, code `{meta.get('git_commit')}`.",
             "Means over episodes that ran and converged, bootstrap 95 % intervals; rates with Wilson 95 % "
             "intervals (V2X rejections per delivered message).", "",
             "| scenario | variant | episodes | errors | diverged | solver fallback | V2X rejected | RMSE(e_y) [m] "
             "| max|e_y| [m] | mean|δ| [rad] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for g in rep["groups"]:
        r, m = g["rates"], g["means"]
        lines.append(f"| {g['scenario']} | {g['variant']} | {g['episodes']} | {g['errors']} | "
                     f"{_iv(r['diverged'], pct=True)} | {_iv(r['solver_fallback'], pct=True)} | "
                     f"{_iv(r['v2x_rejected'], pct=True)} | {_iv(m['rmse_ey'])} | {_iv(m['max_abs_ey'])} | "
                     f"{_iv(m['mean_abs_delta'], 5)} |")
    if rep["paired"]:
        lines += ["", f"## Paired differences against `{rep['reference']}` (same draws)", "",
                  "Δfailed: the difference in failure rate over every pair (divergent and errored episodes count); "
                  "the metric differences over the pairs where both converged.", "",
                  "| scenario | variant − reference | pairs | Δfailed | converged pairs | ΔRMSE(e_y) [m] "
                  "| Δmax|e_y| [m] | Δmean|δ| [rad] |",
                  "|---|---|---|---|---|---|---|---|"]
        for p in rep["paired"]:
            lines.append(f"| {p['scenario']} | {p['a']} − {p['b']} | {p['failed']['n']} | "
                         f"{_iv(p['failed'], pct=True)} | {p['rmse_ey']['n']} | {_iv(p['rmse_ey'], 5)} | "
                         f"{_iv(p['max_abs_ey'], 5)} | {_iv(p['mean_abs_delta'], 6)} |")
    return "\n".join(lines) + "\n"


def write_report(f: Frame, out: Path, title: str, reference: str, meta: dict[str, str]) -> dict[str, Any]:
    rep = build_report(f, reference)
    atomic_write(out / "report.json", jsonio.dumps({"study": title, **meta, **rep}, indent=2, sort_keys=True) + "\n")
    (out / "report.md").write_text(report_markdown(rep, title, meta))
    return rep


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _extrap(t: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """np.interp with linear extrapolation beyond the ends (xp increasing, at least two points)."""
    out = np.interp(t, xp, fp)
    lo, hi = t < xp[0], t > xp[-1]
    out[lo] = fp[0] + (t[lo] - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
    out[hi] = fp[-1] + (t[hi] - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return out


def limit_curve(limit, axes: tuple[str, str], numbers: dict[str, dict[Any, float]],
                values: tuple[list[Any], list[Any]], factor: float = 1.0, g: float = 9.81,
                n: int = 200) -> tuple[np.ndarray, np.ndarray] | None:
    """The curve v²/R = factor · μ g in the heatmap's index coordinates (x index, y index).

    `limit` gives each role (speed, radius, mu) as a number or one of the two grid `axes`;
    `numbers[key][value]` is the number of a grid value (a net's radius); `values` are the
    x and y values in plotted order. Between and beyond the cells the index↔number map is
    piecewise linear. The role on the y axis is solved for (x: swept); if no role is on the
    y axis the curve is the vertical line where the x role meets the limit, and if none is on
    x a horizontal one. None when the curve cannot be placed (fewer than two values on an axis).
    """
    role_of = {key: role for role, key in limit.keys().items()}
    xkey, ykey = axes
    num = [np.array([numbers[k][v] if k in numbers else float(v) for v in vals], dtype=float)
           for k, vals in zip(axes, values, strict=True)]

    def solve(role: str, given: dict[str, float]) -> float:
        v = given.get("speed", limit.speed if not isinstance(limit.speed, str) else None)
        r = given.get("radius", limit.radius if not isinstance(limit.radius, str) else None)
        mu = given.get("mu", limit.mu if not isinstance(limit.mu, str) else None)
        if role == "mu":
            return v * v / (r * g * factor)
        if role == "speed":
            return float(np.sqrt(factor * mu * g * r))
        return v * v / (factor * mu * g)

    for arr in num:
        if len(arr) < 2 or np.any(np.diff(arr) <= 0):
            return None
    xr, yr = role_of.get(xkey), role_of.get(ykey)
    ix = np.arange(len(num[0]), dtype=float)
    iy = np.arange(len(num[1]), dtype=float)
    if yr is None:  # vertical: the x role's value where the fixed others meet the limit
        xv = solve(xr, {})
        xi = float(_extrap(np.array([xv]), num[0], ix)[0])
        return np.array([xi, xi]), np.array([-0.5, len(iy) - 0.5])
    t = np.linspace(-0.5, len(ix) - 0.5, n)
    if xr is None:
        yv = np.full(n, solve(yr, {}))
    else:
        xv = _extrap(t, ix, num[0])
        ok = xv > 0
        t, xv = t[ok], xv[ok]
        yv = np.array([solve(yr, {xr: float(x)}) for x in xv])
    return t, _extrap(yv, num[1], iy)


def heatmap_grid(f: Frame, axes: tuple[str, str] | list[str], metric: str = "failed",
                 numbers: dict[str, dict[Any, float]] | None = None
                 ) -> tuple[list[Any], list[Any], dict[str, np.ndarray]]:
    """The heatmap values of one scenario's rows: x values, y values (ordered) and per variant z[y, x].

    A cell pools every row at its (x, y): over the grid keys not drawn (e.g. `controller.sac.seed`)
    and the sampled draws. A rate is over all of those episodes (`rate`: with the same number of
    episodes per non-drawn value, the mean over those values of the per-value rates); a metric is
    the mean over the converged ones (`mean`). NaN where a variant has no row or no value.
    """
    numbers = numbers or {}
    xs_key, ys_key = axes

    def order(key: str, vals: list[Any]) -> list[Any]:
        if key in numbers:
            return sorted(vals, key=lambda v: numbers[key][v])
        return sorted(vals)

    xs, ys = order(xs_key, f.values(xs_key)), order(ys_key, f.values(ys_key))
    zs = {}
    for variant in f.values("variant"):
        v = f.where(variant=variant)
        z = np.full((len(ys), len(xs)), np.nan)
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                c = v.where(**{xs_key: xv, ys_key: yv})
                if not c.n:
                    continue
                est = rate(c, metric) if metric in RATES else mean(c, metric)
                z[i, j] = np.nan if est.value is None else est.value
        zs[variant] = z
    return xs, ys, zs


def heatmaps(f: Frame, grid: list[str], out: Path, metric: str = "failed", limit=None,
             numbers: dict[str, dict[Any, float]] | None = None, ncols: int = 7,
             pooled: tuple[str, ...] = ()) -> list[Path]:
    """Per scenario, one panel per variant of rate(failed) (or mean of `metric`) over the two grid keys `grid`.

    Cells pool the episodes over any other grid key and the draws (`heatmap_grid`). Axes are ordered
    by their numbers (`numbers[key][value]`, e.g. a net's radius, else the value itself); with
    `limit` (`cosim.study.LimitLine`) every panel shows v²/R = μ g (solid white) and
    v²/R = (1 − margin) μ g (dashed). Panels wrap after `ncols`; one colour scale for all panels of a figure.
    `pooled` names the grid keys pooled over, for the title.
    """
    from cosim.plots import plt, save

    if len(grid) != 2:
        return []
    numbers = numbers or {}
    xs_key, ys_key = grid

    def tick(key: str, v: Any) -> str:
        return f"{numbers[key][v]:g}" if key in numbers and isinstance(v, str) else _label(v)

    def axis_name(key: str) -> str:
        named = key in numbers and any(isinstance(v, str) for v in numbers[key])
        return f"{key} (R [m])" if named else key

    paths = []
    for scenario in f.values("scenario"):
        xs, ys, by_variant = heatmap_grid(f.where(scenario=scenario), (xs_key, ys_key), metric, numbers)
        variants, zs = list(by_variant), list(by_variant.values())
        finite = [z[np.isfinite(z)] for z in zs]
        vmin = min((float(a.min()) for a in finite if a.size), default=0.0)
        vmax = max((float(a.max()) for a in finite if a.size), default=1.0)
        if metric in RATES:
            vmin, vmax = 0.0, 1.0
        cols = min(ncols, len(variants))
        rows = -(-len(variants) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(2.4 * cols + 0.6, 2.1 * rows + 0.5), squeeze=False)
        curves = []
        if limit is not None:
            for factor, style in ((1.0, "-"), (1.0 - limit.margin, "--")):
                c = limit_curve(limit, (xs_key, ys_key), numbers, (xs, ys), factor)
                if c is not None:
                    curves.append((c, style))
        for k, ax in enumerate(axes.flat):
            if k >= len(variants):
                ax.axis("off")
                continue
            im = ax.imshow(zs[k], origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
            for (cx, cy), style in curves:
                ax.plot(cx, cy, style, color="white", lw=1.4)
            ax.set_xlim(-0.5, len(xs) - 0.5)
            ax.set_ylim(-0.5, len(ys) - 0.5)
            ax.set_xticks(range(len(xs)), [tick(xs_key, x) for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [tick(ys_key, y) for y in ys], fontsize=7)
            ax.set_xlabel(axis_name(xs_key), fontsize=7)
            ax.set_ylabel(axis_name(ys_key), fontsize=7)
            ax.set_title(variants[k], fontsize=8)
            fig.colorbar(im, ax=ax, fraction=0.046)
        note = ""
        if curves:
            note = f"; white: v²/R = μg (solid), = {1 - limit.margin:g} μg (dashed)"
        if pooled:
            note += f"; pooled over {', '.join(pooled)}"
        fig.suptitle(f"{scenario}: {'rate' if metric in RATES else 'mean'}({metric}){note}", fontsize=10)
        path = out / f"heatmap_{scenario}_{metric}.png"
        save(fig, path)
        paths.append(path)
    return paths


def chart_rows(f: Frame) -> list[dict[str, Any]]:
    """Rows for the existing ablation chart (`cosim.plots.plot_ablation_chart`)."""
    rows = []
    for scenario in f.values("scenario"):
        s = f.where(scenario=scenario)
        for variant in s.values("variant"):
            g = s.where(variant=variant)
            conv = g.converged
            rows.append({"scenario": scenario, "variant": variant,
                         "rmse_ey_mean": float(np.mean(_float(g["rmse_ey"][conv]))) if conv.any() else None,
                         "max_abs_ey_mean": float(np.mean(_float(g["max_abs_ey"][conv]))) if conv.any() else None,
                         "diverged": int((g.ok & ~conv).sum())})
    return rows
