"""The suite's discriminating cases, picked from a stress map's results by a stated rule.

The rule (`scenarios/stress/README.md`, applied by `python scenarios/stress/stress_report.py`):

1. Demand ratio of a grid point: ρ = v² / (R μ g), with v, R, μ from the study's
   `heatmap.limit` (a number, or the point's grid value; a net's radius from its profile).
2. Physically holdable with a margin: ρ ≤ 1 − margin (the limit's `margin`, 0.2: the
   bend needs at most 80 % of the friction).
3. Discriminating: at least one variant of the study fails there (diverged or errored).
4. Of the points that are both, keep the `keep` with the lowest ρ (the most clearly
   holdable); ties by more failing variants, then by the point index (plan order).

Near the limit (`near_limit`, a second tier reported apart, never mixed with the first): the
points with 1 − margin < ρ ≤ 1, i.e. within the friction but inside the margin, where the
variants disagree (at least one fails and at least one holds), ordered and kept as above.

A point is a point of the map: the values of the two drawn grid keys (`heatmap.axes`). When
the study has more grid keys (the SAC seed), a map point holds one episode per value of those
(a pinned variant, e.g. the MPC at seed 0, one): a variant fails at the map point if it fails
in at least one of its episodes there (any seed), and it holds there if it holds in all of them.
The point's number is the smallest plan index of its rows (with the seed the first grid key,
the number of its seed-0 point, i.e. of the same point on the 2-D map of seed 0 alone).

Nothing is tuned by hand: the same results give the same picks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.study import G_MPS2, LimitLine
from cosim.study_report import Frame


@dataclass(frozen=True)
class Pick:
    point: int
    values: dict[str, Any]  # the drawn grid values of the point
    ratio: float  # v² / (R μ g)
    failing: tuple[str, ...]  # the variants that failed there in at least one episode (in study order)
    failed_of: tuple[tuple[str, int, int], ...] = ()  # (variant, failed episodes, episodes) for every variant


def demand_ratio(limit: LimitLine, values: dict[str, Any], numbers: dict[str, dict[Any, float]],
                 g: float = G_MPS2) -> float:
    """ρ = v² / (R μ g) at a point whose grid values are `values` (`numbers` maps a grid value to its number)."""

    def get(role: str) -> float:
        given = getattr(limit, role)
        if not isinstance(given, str):
            return float(given)
        value = values[given]
        return numbers.get(given, {}).get(value, value)

    v, r, mu = get("speed"), get("radius"), get("mu")
    return v * v / (r * mu * g)


def map_points(f: Frame, grid: list[str]) -> list[tuple[int, dict[str, Any], np.ndarray]]:
    """The map points of one study's episode table (module docstring): (number, drawn values, row mask),
    in plan order; `grid` are the drawn keys."""
    out: dict[tuple, list] = {}
    order = np.argsort(np.array([int(p) for p in f["point"]]), kind="stable")
    for i in order:
        key = tuple(f[k][i] for k in grid)
        if key not in out:
            out[key] = [int(f["point"][i]), dict(zip(grid, key, strict=True)), np.zeros(f.n, dtype=bool)]
        out[key][2][i] = True
    return [tuple(v) for v in out.values()]


def _points(f: Frame, limit: LimitLine, grid: list[str], numbers: dict[str, dict[Any, float]]):
    """Every map point of one study's episode table as (Pick, number of variants)."""
    failed = ~f.converged
    variants = f.values("variant")
    for point, values, rows in map_points(f, grid):
        counts = tuple((v, int((failed & rows & (f["variant"] == v)).sum()), int((rows & (f["variant"] == v)).sum()))
                       for v in variants)
        failing = tuple(v for v, k, _ in counts if k)
        yield Pick(point, values, demand_ratio(limit, values, numbers), failing, counts), len(variants)


def _kept(candidates: list[Pick], keep: int) -> list[Pick]:
    """The `keep` most clearly holdable: lowest ρ, ties by more failing variants, then by plan order."""
    candidates.sort(key=lambda p: (p.ratio, -len(p.failing), p.point))
    return candidates[:keep]


def discriminating(f: Frame, limit: LimitLine, grid: list[str], numbers: dict[str, dict[Any, float]],
                   keep: int = 1) -> list[Pick]:
    """The rule of the module docstring on one study's episode table."""
    return _kept([p for p, _ in _points(f, limit, grid, numbers)
                  if p.ratio <= 1.0 - limit.margin and p.failing], keep)


def point_scenario(base: dict[str, Any], study_set: dict[str, Any], pick: Pick, name: str) -> dict[str, Any]:
    """The base scenario of the study with the study's `set` and the pick's grid values: a suite scenario."""
    import copy

    from cosim.scenario import set_field

    data = copy.deepcopy(base)
    data["name"] = name
    for key, value in {**study_set, **pick.values}.items():
        set_field(data, key, value, name)
    return data


def family_pairs(f: Frame, family: str, schedulers: list[str], reference: str = "fixed",
                 points: set[int] | None = None) -> list[dict[str, Any]]:
    """`<family>/<s>` − `<family>/<reference>` per scheduler s: paired Δfailure rate and ΔRMSE (95 % intervals),
    over the study's points (or only `points`)."""
    from cosim.study_report import paired, paired_failed

    g = f if points is None else Frame({k: v[[p in points for p in f["point"]]] for k, v in f.cols.items()})
    ref = f"{family}/{reference}"
    out = []
    for s in schedulers:
        a = f"{family}/{s}"
        if s == reference or a not in g.values("variant") or ref not in g.values("variant"):
            continue
        out.append({"a": a, "b": ref, "failed": paired_failed(g, a, ref).as_dict(),
                    "rmse_ey": paired(g, "rmse_ey", a, ref).as_dict()})
    return out


def near_limit(f: Frame, limit: LimitLine, grid: list[str], numbers: dict[str, dict[Any, float]],
               keep: int = 1) -> list[Pick]:
    """The second tier of the module docstring: 1 − margin < ρ ≤ 1 and the variants disagree."""
    return _kept([p for p, n in _points(f, limit, grid, numbers)
                  if 1.0 - limit.margin < p.ratio <= 1.0 and 0 < len(p.failing) < n], keep)
