"""Study files for `cosim batch`: base scenarios x variants x (grid points x sampled draws).

```yaml
name: friction_sweep
seed: 7                      # the study seed: every sampled draw comes from it
scenarios: [../wet_curve.yaml]   # relative to the study file
set: {steps: 200}            # overrides for every cell
variants:                    # name -> overrides; every variant sees the same draws
  hybrid/fixed: {controller.kind: hybrid, scheduler.kind: fixed}
  mpc: {controller.kind: mpc, controller.sac.seed: 0}   # a grid key set by a variant pins it (below)
reference: hybrid/fixed      # paired differences are taken against it (default: the first)
grid:                        # every combination of the listed values
  controller.sac.seed: [0, 1, 2, 3, 4]
  plant.stiffness_scale: [0.8, 1.0]
  road.weather.events.0.friction: [0.3, 0.7]
sample:                      # n draws, each combined with every grid point
  n: 20
  params:
    initial_state.e_y: {uniform: [-0.4, 0.4]}
    initial_state.e_psi: {normal: [0.0, 0.05], clip: [-0.1, 0.1]}
    road.mu: {log_uniform: [0.2, 1.0]}
heatmap:                     # optional: the two grid keys drawn, and the friction limit on every panel
  axes: [plant.stiffness_scale, road.weather.events.0.friction]
  limit: {speed: 15.0, radius: 120.0, mu: road.weather.events.0.friction, margin: 0.2}
```

A variant that sets a grid key (`mpc` above: `controller.sac.seed: 0`) is pinned to that
value: it runs only at the grid points where the key has it (the value must be one of the
key's grid values). For a key the variant does not depend on (the MPC runs no SAC policy),
this spends one cell where the grid would spend one per value. Sampled keys cannot be pinned.

`heatmap.axes` names the two grid keys the heatmaps are drawn over (x, y); it may be left
out for a 2-D grid (its two keys, in order). A grid of more than two keys without it draws
no heatmaps. Every heatmap cell pools the episodes at its (x, y) over the keys not drawn and
the sampled draws: a rate is over all of them (with equal counts per value, the mean over the
non-drawn values of the per-value rates), a metric's mean is over the converged ones (a
pinned variant contributes its one value). `cosim.study_report.heatmap_grid` computes them.

`heatmap.limit` draws the curve v²/R = μ g (solid) and v²/R = (1 − margin) μ g (dashed,
the "holdable with a margin" side is the one with more friction) on the heatmaps.
Each of `speed` [m/s], `radius` [m] and `mu` is a number or a grid key; at least one is a
grid key. A grid key for `radius` may hold numbers or SUMO net paths: a net's radius is
1/max|κ| of the analytic profile (`<net>.profile.json`) the net generator writes beside it.

Draws are made once per study (not per variant or grid point): common random numbers,
so any two variants are compared on the same points (paired). Parameter `key` is drawn
from `numpy.random.default_rng([seed, crc32(key)])`, so adding a parameter leaves the
draws of the others unchanged. Every key is checked by validating the overridden
scenario (`cosim.scenario.validate_scenario`): an unknown key, a bad range or a field
that does not exist is one `CosimError` line naming the study file and the key.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import yaml
from pydantic import Field, ValidationError, field_validator, model_validator

from controllers.params import Params
from cosim.batch import Cell, cell_hash
from cosim.errors import CosimError
from cosim.scenario import Scenario, describe_error, set_field, validate_scenario

Name = Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
DISTRIBUTIONS = ("uniform", "normal", "log_uniform", "choice", "integers")


class Distribution(Params):
    """One of `uniform: [lo, hi]`, `normal: [mean, std]`, `log_uniform: [lo, hi]`, `choice: [...]`,
    `integers: [lo, hi]` (inclusive), optionally `clip: [lo, hi]` (numeric draws)."""

    uniform: tuple[float, float] | None = None
    normal: tuple[float, float] | None = None
    log_uniform: tuple[float, float] | None = None
    choice: list[Any] | None = Field(default=None, min_length=1)
    integers: tuple[int, int] | None = None
    clip: tuple[float, float] | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> Distribution:
        given = [k for k in DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"expected exactly one of {list(DISTRIBUTIONS)}, got {given or 'none'}")
        lo_hi = self.uniform or self.log_uniform or self.integers
        if lo_hi is not None and not lo_hi[0] < lo_hi[1] and not (self.integers and lo_hi[0] == lo_hi[1]):
            raise ValueError(f"{given[0]}: expected [low, high] with low < high, got {list(lo_hi)}")
        if self.log_uniform is not None and self.log_uniform[0] <= 0:
            raise ValueError(f"log_uniform: expected 0 < low, got {list(self.log_uniform)}")
        if self.normal is not None and not self.normal[1] > 0:
            raise ValueError(f"normal: expected [mean, std] with std > 0, got {list(self.normal)}")
        if self.clip is not None and (self.choice is not None or not self.clip[0] < self.clip[1]):
            raise ValueError("clip: expected [low, high] with low < high, on a numeric distribution")
        return self

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """n draws (Python scalars)."""
        if self.choice is not None:
            return [copy.deepcopy(self.choice[i]) for i in rng.integers(0, len(self.choice), n)]
        if self.integers is not None:
            return [int(v) for v in rng.integers(self.integers[0], self.integers[1] + 1, n)]
        if self.uniform is not None:
            vals = rng.uniform(*self.uniform, n)
        elif self.normal is not None:
            vals = rng.normal(*self.normal, n)
        else:
            lo, hi = self.log_uniform
            vals = np.exp(rng.uniform(np.log(lo), np.log(hi), n))
        if self.clip is not None:
            vals = np.clip(vals, *self.clip)
        return [float(v) for v in vals]


class SampleSpec(Params):
    n: Annotated[int, Field(ge=1)]
    params: dict[str, Distribution] = Field(min_length=1)


G_MPS2 = 9.81  # as controllers.tyre and cosim.sumo.netcheck


class LimitLine(Params):
    """The friction limit v²/R = μ g on a heatmap (module docstring): each role a number or a grid key."""

    speed: float | str
    radius: float | str
    mu: float | str
    margin: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.2

    @model_validator(mode="after")
    def _positive(self) -> LimitLine:
        for role in ("speed", "radius", "mu"):
            value = getattr(self, role)
            if not isinstance(value, str) and not value > 0:
                raise ValueError(f"{role}: expected a positive number or a grid key, got {value}")
        return self

    def keys(self) -> dict[str, str]:
        """role -> grid key, for the roles given as keys."""
        return {r: v for r in ("speed", "radius", "mu") if isinstance(v := getattr(self, r), str)}


class HeatmapSpec(Params):
    axes: tuple[str, str] | None = None
    limit: LimitLine | None = None


class StudyFile(Params):
    name: Name
    seed: Annotated[int, Field(ge=0)] = 0
    scenarios: list[str] = Field(min_length=1)
    set: dict[str, Any] = {}
    variants: dict[str, dict[str, Any]] = Field(min_length=1)
    reference: str | None = None
    grid: dict[str, list[Any]] = {}
    sample: SampleSpec | None = None
    heatmap: HeatmapSpec = HeatmapSpec()

    @field_validator("variants")
    @classmethod
    def _names(cls, variants: dict[str, Any]) -> dict[str, Any]:
        for name in variants:
            if not name or " " in name:
                raise ValueError(f"variant names are non-empty and have no spaces, got {name!r}")
        return variants

    @field_validator("grid")
    @classmethod
    def _non_empty(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in grid.items():
            if not values:
                raise ValueError(f"{key}: expected a non-empty list of values")
        return grid

    @model_validator(mode="after")
    def _disjoint(self) -> StudyFile:
        if self.reference is not None and self.reference not in self.variants:
            raise ValueError(f"reference: expected one of the variants {list(self.variants)}, got {self.reference!r}")
        sampled = set(self.sample.params) if self.sample else set()
        for key in set(self.grid) & sampled:
            raise ValueError(f"{key}: both on the grid and sampled")
        for name, sets in self.variants.items():
            for key in set(sets) & sampled:
                raise ValueError(f"variants.{name}.{key}: also varied by sample")
            for key in set(sets) & set(self.grid):  # a pin: the variant runs only where the key has this value
                if not any(_same_value(sets[key], v) for v in self.grid[key]):
                    raise ValueError(f"variants.{name}.{key}: a variant setting a grid key is pinned to that value; "
                                     f"expected one of {self.grid[key]}, got {sets[key]!r}")
        axes = self.heatmap.axes
        if axes is not None:
            if axes[0] == axes[1] or any(a not in self.grid for a in axes):
                raise ValueError(f"heatmap.axes: expected two different grid keys of {list(self.grid)}, "
                                 f"got {list(axes)}")
        limit = self.heatmap.limit
        if limit is not None:
            drawn = self.heatmap_axes()
            if drawn is None:
                raise ValueError("heatmap.limit: expected a 2-D grid or heatmap.axes (the heatmaps are drawn for "
                                 "two grid keys)")
            keys = limit.keys()
            for role, key in keys.items():
                if key not in drawn:
                    raise ValueError(f"heatmap.limit.{role}: expected a number or a drawn grid key {list(drawn)}, "
                                     f"got {key!r}")
            if not keys:
                raise ValueError("heatmap.limit: expected at least one of speed, radius, mu to be a grid key")
        return self

    def heatmap_axes(self) -> tuple[str, str] | None:
        """The two grid keys the heatmaps are drawn over: `heatmap.axes`, else a 2-D grid's keys, else None."""
        if self.heatmap.axes is not None:
            return tuple(self.heatmap.axes)
        return tuple(self.grid) if len(self.grid) == 2 else None

    def pins(self, variant: str) -> dict[str, Any]:
        """The grid keys the variant sets (module docstring): key -> the one value it runs at."""
        return {k: v for k, v in self.variants[variant].items() if k in self.grid}


def _same_value(a: Any, b: Any) -> bool:
    """A pin's value against a grid value: equal, and a bool only matches a bool."""
    return isinstance(a, bool) == isinstance(b, bool) and a == b


@dataclass(frozen=True)
class Study:
    """A validated study: its cells (plan order: scenario, point, variant) and what identifies it."""

    path: Path
    spec: StudyFile
    cells: tuple[Cell, ...]
    varied: tuple[str, ...]  # the grid and sampled keys (Parquet columns)
    study_hash: str

    @property
    def variants(self) -> tuple[str, ...]:
        return tuple(self.spec.variants)

    @property
    def reference(self) -> str:
        return self.spec.reference or self.variants[0]

    def axis_numbers(self) -> dict[str, dict[Any, float]]:
        """For `heatmap.limit`: the number of every value of each grid key it uses (a net: its radius)."""
        limit = self.spec.heatmap.limit
        if limit is None:
            return {}
        out: dict[str, dict[Any, float]] = {}
        for role, key in limit.keys().items():
            out[key] = {}
            for value in self.spec.grid[key]:
                if role == "radius" and isinstance(value, str):
                    out[key][value] = net_radius(value, self.path.parent)
                elif isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
                    out[key][value] = float(value)
                else:
                    raise CosimError(f"{self.path}: heatmap.limit.{role}: grid {key} holds {value!r}; expected "
                                     "positive numbers" + (" or SUMO nets" if role == "radius" else ""))
        return out


def net_radius(net: str, base_dir: Path) -> float:
    """The tightest radius 1/max|κ| of a generated net, from the `<net>.profile.json` beside it (m)."""
    from cosim.sumo.paths import candidates

    found = [p for p in candidates(Path(net), base_dir) if p.is_file()]
    if not found:
        raise CosimError(f"heatmap.limit.radius: net {net} not found")
    profile = found[0].with_name(found[0].name.removesuffix(".net.xml") + ".profile.json")
    if not profile.is_file():
        raise CosimError(f"heatmap.limit.radius: {net} has no {profile.name} beside it (nets of sumo_nets/build.py "
                         "have one); give the radius as a number instead")
    pieces = json.loads(profile.read_text())["pieces"]
    kappa = max(max(abs(p["kappa0_per_m"]), abs(p["kappa1_per_m"])) for p in pieces)
    if kappa <= 0:
        raise CosimError(f"heatmap.limit.radius: {net} is straight (κ = 0 in {profile.name})")
    return 1.0 / kappa


def _read_yaml(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise CosimError(f"{path}: {what} not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CosimError(f"{path}: malformed YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise CosimError(f"{path}: expected a mapping of {what} fields at the top level")
    return data


def _resolve(base: dict[str, Any], layers: list[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    data = copy.deepcopy(base)
    for where, sets in layers:
        for key, value in sets.items():
            set_field(data, key, value, f"{where}.{key}")
    return data


def _no_outputs(scenario: Scenario) -> Scenario:
    return scenario.model_copy(update={"outputs": scenario.outputs.model_copy(update={"trace": False, "plot": False})})


def points(spec: StudyFile) -> list[dict[str, Any]]:
    """Every grid point x every draw: the varied values of each point (the same for every variant)."""
    grid = [dict(zip(spec.grid, combo, strict=True)) for combo in itertools.product(*spec.grid.values())]
    if spec.sample is None:
        return grid
    draws = {key: dist.draw(np.random.default_rng([spec.seed, zlib.crc32(key.encode())]), spec.sample.n)
             for key, dist in sorted(spec.sample.params.items())}
    samples = [{key: draws[key][i] for key in spec.sample.params} for i in range(spec.sample.n)]
    return [{**g, **s} for g in grid for s in samples]


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and build every cell; CosimError names what is wrong."""
    path = Path(path)
    try:
        spec = StudyFile.model_validate(_read_yaml(path, "study file"))
    except ValidationError as exc:
        unknown = [e for e in exc.errors() if e["type"] == "extra_forbidden"]  # a typo first, not what it hides
        if unknown:
            raise CosimError(f"{path}: field {'.'.join(map(str, unknown[0]['loc']))}: unknown key") from None
        raise CosimError(f"{path}: {describe_error(exc)}") from None
    bases = []
    for rel in spec.scenarios:
        file = path.parent / rel
        data = _read_yaml(file, "scenario file")
        data.setdefault("name", file.stem)
        bases.append((file, data))
    # each key alone on the first base scenario first, so an error names the study key that caused it
    first_file, first = bases[0]
    every_point = points(spec)
    first_point = every_point[0]
    checks = [("set", spec.set)] + [(f"variants.{n}", s) for n, s in spec.variants.items()]
    checks += [(f"grid.{k}" if k in spec.grid else f"sample.params.{k}", {k: v}) for k, v in first_point.items()]
    for where, sets in checks:
        try:
            validate_scenario(_resolve(first, [(where, sets)]), source=str(first_file))
        except CosimError as exc:
            raise CosimError(f"{path}: {where}: {exc}") from None
    cells = []
    for file, base in bases:
        for index, point in enumerate(every_point):
            for vname, vsets in spec.variants.items():
                if any(not _same_value(point[k], v) for k, v in spec.pins(vname).items()):
                    continue
                layers = [("set", spec.set), ("point", point), (f"variants.{vname}", vsets)]
                try:
                    scenario = validate_scenario(_resolve(base, layers), source=str(file))
                except CosimError as exc:
                    raise CosimError(f"{path}: variant {vname} at {json.dumps(point)}: {exc}") from None
                label = {"scenario": scenario.name, "variant": vname, "point": index, **point}
                cells.append(Cell(label, _no_outputs(scenario)))
    # what the study computes: the heatmap options draw, they do not change a cell (and leave old hashes)
    blob = json.dumps([spec.model_dump(mode="json", exclude={"heatmap"}), [cell_hash(c) for c in cells]],
                      sort_keys=True).encode()
    varied = tuple(dict.fromkeys([*spec.grid, *(spec.sample.params if spec.sample else {})]))
    return Study(path, spec, tuple(cells), varied, hashlib.sha256(blob).hexdigest()[:12])
