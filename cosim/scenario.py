"""Scenario files: a pydantic schema that is the configuration and its validation at once.

Defaults are the paper's nominal task (Table 1 vehicle, x0 = (0.2, 0.05, 0, 0),
400 steps of 0.05 s, straight dry road, MPC). `load_scenario` reads YAML, applies
`--set dotted.key=value` overrides and validates; every problem a user can cause
becomes one `CosimError` line naming the file, the field and what was expected. Relative
paths in the file resolve against its folder; a relative path given with `--set` is taken
from the working directory when it exists there.

The schema is a leaf of the engine: it imports the parameter models of the libraries
(`controllers`, `v2x`) and of the road and weather sections, never the engine that runs
them. A kind (`controller.kind`, `scheduler.kind`) is checked against the kind's own
mapping in its library; a road kind is its config class in `RoadConfig`.
"""

from __future__ import annotations

import copy
import itertools
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, Field, ValidationError, model_validator

from controllers.kinds import ControllerConfig
from controllers.params import Params
from controllers.schedulers.variants import SchedulerConfig
from controllers.single_track import DEFAULT_SUBSTEPS
from controllers.vehicle import VehicleParams
from cosim.errors import CosimError
from cosim.sumo.config import SumoRoadConfig
from cosim.v2x_config import V2XConfig
from cosim.yamlio import parse_yaml, read_yaml
from v2x.messages import SurfaceState

DEFAULT_STEPS = 400
# sizes a scenario may ask for: beyond them a run is a typo, not an experiment
MAX_STEPS = 10_000_000  # 5.8 days of 0.05 s steps; the trace streams to disk, memory stays flat
MAX_EPISODES = 100_000  # initial-state grid x repeats
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class VehicleConfig(Params):
    """Table 1 of the paper, defaults from `VehicleParams` (the sample time is the scenario's `dt_s`).

    ``vx_mps`` is the one ego speed of a scenario: SUMO moves the ego at it, and the plant, the MPC,
    the PID and the curvature feedforwards are built for it.
    """

    mass_kg: Annotated[float, Field(ge=50.0, le=100_000.0)] = VehicleParams.mass_kg
    yaw_inertia_kgm2: Annotated[float, Field(ge=10.0, le=1e7)] = VehicleParams.yaw_inertia_kgm2
    lf_m: Annotated[float, Field(ge=0.1, le=10.0)] = VehicleParams.lf_m
    lr_m: Annotated[float, Field(ge=0.1, le=10.0)] = VehicleParams.lr_m
    cf_n_per_rad: Annotated[float, Field(ge=100.0, le=1e7)] = VehicleParams.cf_n_per_rad
    cr_n_per_rad: Annotated[float, Field(ge=100.0, le=1e7)] = VehicleParams.cr_n_per_rad
    vx_mps: Annotated[float, Field(ge=5.0, le=35.0)] = VehicleParams.vx_mps

    def params(self, dt_s: float) -> VehicleParams:
        return VehicleParams(mass_kg=self.mass_kg, yaw_inertia_kgm2=self.yaw_inertia_kgm2, lf_m=self.lf_m,
                             lr_m=self.lr_m, cf_n_per_rad=self.cf_n_per_rad, cr_n_per_rad=self.cr_n_per_rad,
                             vx_mps=self.vx_mps, dt_s=dt_s)


LateralM = Annotated[float, Field(ge=-50.0, le=50.0)]  # e_y: beyond a road's width
HeadingRad = Annotated[float, Field(ge=-3.2, le=3.2)]
LateralMps = Annotated[float, Field(ge=-50.0, le=50.0)]
YawRateRps = Annotated[float, Field(ge=-10.0, le=10.0)]


class InitialState(Params):
    e_y: LateralM = 0.2
    e_psi: HeadingRad = 0.05
    v_y: LateralMps = 0.0
    r: YawRateRps = 0.0


class InitialGrid(Params):
    """A grid of initial conditions (the paper's multi-IC ensemble): every (e_y, e_psi) pair."""

    e_y: list[LateralM] = Field(min_length=1, max_length=1000)
    e_psi: list[HeadingRad] = Field(min_length=1, max_length=1000)
    v_y: LateralMps = 0.0
    r: YawRateRps = 0.0


class StraightRoadConfig(Params):
    """The paper's analytic straight road: kappa = 0, constant friction."""

    has_route: ClassVar[bool] = False  # no route geometry: nothing to place V2X sources on, nothing to serve
    kind: Literal["straight"] = "straight"
    mu: Annotated[float, Field(ge=0, le=1.2)] = 1.0


NoiseStd = Annotated[float, Field(ge=0, le=10.0)]


class PlantConfig(Params):
    """Perturbations of the true plant against the controllers' nominal model."""

    stiffness_scale: Annotated[float, Field(gt=0, le=10.0)] = 1.0  # Case D: 0.8
    process_noise_std: tuple[NoiseStd, NoiseStd, NoiseStd, NoiseStd] = (0.0, 0.0, 0.0, 0.0)  # Case C
    tyre: Literal["brush", "linear"] = "brush"  # the linear model's tyre (the nonlinear one is always brush)
    model: Literal["linear", "nonlinear"] = "linear"  # nonlinear: controllers.single_track (RK4, brush tyres)
    substeps: Annotated[int, Field(ge=1, le=64)] = DEFAULT_SUBSTEPS  # RK4 sub-steps per dt of the nonlinear model


class OutputsConfig(Params):
    trace: bool = True
    plot: bool = True


RoadConfig = Annotated[StraightRoadConfig | SumoRoadConfig, Field(discriminator="kind")]


@dataclass(frozen=True)
class EpisodeSpec:
    """What identifies one episode of a scenario: its index, initial state and noise seed."""

    index: int
    x0: tuple[float, float, float, float]
    seed: int


class Scenario(Params):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    steps: Annotated[int, Field(ge=1, le=MAX_STEPS)] | None = None
    duration_s: Positive | None = None
    dt_s: Annotated[float, Field(ge=1e-4, le=1.0)] = 0.05
    repeats: Annotated[int, Field(ge=1, le=MAX_EPISODES)] = 1
    vehicle: VehicleConfig = VehicleConfig()
    initial_state: InitialState | InitialGrid = InitialState()
    road: RoadConfig = StraightRoadConfig()
    plant: PlantConfig = PlantConfig()
    controller: ControllerConfig = ControllerConfig()
    scheduler: SchedulerConfig = SchedulerConfig()
    v2x: V2XConfig = V2XConfig()
    outputs: OutputsConfig = OutputsConfig()

    @model_validator(mode="after")
    def _one_length(self) -> Scenario:
        if self.steps is not None and self.duration_s is not None:
            raise ValueError("give either steps or duration_s, not both")
        if self.duration_s is not None and not 1 <= round(self.duration_s / self.dt_s) <= MAX_STEPS:
            raise ValueError(f"duration_s: {self.duration_s} s is {round(self.duration_s / self.dt_s)} steps of "
                             f"dt_s = {self.dt_s} s; expected 1 to {MAX_STEPS}")
        ic = self.initial_state
        n_ic = len(ic.e_y) * len(ic.e_psi) if isinstance(ic, InitialGrid) else 1
        if n_ic * self.repeats > MAX_EPISODES:
            raise ValueError(f"initial_state x repeats: {n_ic * self.repeats} episodes; "
                             f"expected at most {MAX_EPISODES}")
        if self.v2x.enabled and not self.road.has_route:
            raise ValueError("v2x.enabled needs a SUMO road (road.kind: sumo): the sources live in SUMO")
        labels = {s.label for s in SurfaceState}
        unknown = sorted(set(self.scheduler.friction.surface_gain) - labels)
        if unknown:
            raise ValueError(f"scheduler.friction.surface_gain: unknown surface states {unknown}, "
                             f"expected from {[s.label for s in SurfaceState]}")
        return self

    @property
    def n_steps(self) -> int:
        if self.steps is not None:
            return self.steps
        if self.duration_s is not None:
            return int(round(self.duration_s / self.dt_s))
        return DEFAULT_STEPS

    def params(self) -> VehicleParams:
        """The controllers' nominal vehicle model."""
        return self.vehicle.params(self.dt_s)

    def run_id(self, spec: EpisodeSpec) -> str:
        """The episode's name on the bus and between the processes of split mode."""
        return f"{self.name}-{spec.index}"

    def episodes(self) -> list[EpisodeSpec]:
        """Initial conditions (one, or the grid e_y-major) times `repeats` noise seeds."""
        ic = self.initial_state
        if isinstance(ic, InitialGrid):
            x0s = [(ey, ep, ic.v_y, ic.r) for ey, ep in itertools.product(ic.e_y, ic.e_psi)]
        else:
            x0s = [(ic.e_y, ic.e_psi, ic.v_y, ic.r)]
        specs = []
        for x0 in x0s:
            for rep in range(self.repeats):
                specs.append(EpisodeSpec(len(specs), tuple(float(v) for v in x0), self.seed + rep))
        return specs


def episode_rng(spec: EpisodeSpec) -> np.random.Generator:
    """The episode's only source of randomness: derived from its seed."""
    return np.random.default_rng(spec.seed)


# ---------------------------------------------------------------- loading


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Read, override and validate a scenario file; raise CosimError naming what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise CosimError(f"{path}: scenario file not found")
    data = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise CosimError(f"{path}: expected a mapping of scenario fields at the top level, got {type(data).__name__}")
    data.setdefault("name", path.stem)
    for item in overrides:
        apply_override(data, item)
    return validate_scenario(data, source=str(path), base_dir=path.parent)


def _from_working_dir(dotted: str, value: Any) -> str | None:
    """A file path typed on the command line is relative to where the user is: the absolute path of a relative
    ``value`` of a path field when it exists under the working directory; None to keep ``value`` (then it
    resolves as in the file: the scenario's folder, and the bundled nets for ``sumo_nets/...``)."""
    if not isinstance(value, str) or not value or Path(value).is_absolute() or not _is_path_field(dotted):
        return None
    here = Path.cwd() / value
    try:
        return str(here.resolve()) if here.exists() else None
    except (OSError, ValueError):  # a name the file system refuses (too long, a NUL) is no file here
        return None


def _is_path_field(dotted: str) -> bool:
    """Whether the scenario field ``dotted`` (e.g. ``v2x.keys``, ``road.net``) holds a file path."""
    types: list[Any] = [Scenario]
    for part in dotted.split("."):
        models = [t for t in _leaf_types(types) if isinstance(t, type) and issubclass(t, BaseModel)]
        if part.isdigit():  # an element of a list field: its element types are already among the leaves
            continue
        fields = [m.model_fields[part] for m in models if part in m.model_fields]
        if not fields:
            return False
        types = [f.annotation for f in fields]
    return Path in _leaf_types(types)


def _leaf_types(annotations: list[Any]) -> list[Any]:
    """Every type inside the annotations: through Optional, unions, Annotated, tuples and lists."""
    out, todo = [], list(annotations)
    while todo:
        a = todo.pop()
        args = typing.get_args(a)
        if args:
            todo.extend(args)
        else:
            out.append(a)
    return out


def validate_scenario(data: dict[str, Any], source: str = "scenario", base_dir: Path | None = None) -> Scenario:
    """Validate ``data``; relative file paths in it resolve against ``base_dir`` (the scenario's folder)."""
    try:
        return Scenario.model_validate(data, context={"base_dir": base_dir} if base_dir is not None else None)
    except ValidationError as exc:
        raise CosimError(f"{source}: {describe_error(exc)}") from None


def apply_override(data: dict[str, Any], item: str) -> None:
    """`a.b.c=value` sets data['a']['b']['c'] to the YAML value of `value`; a number indexes a list (`rsus.0`).

    A relative file path for a path field is taken from the working directory when it is there
    (`_from_working_dir`)."""
    key, sep, raw = item.partition("=")
    if not sep or not key or any(not part for part in key.split(".")):
        raise CosimError(f"--set {item!r}: expected dotted.key=value")
    try:
        value = parse_yaml(raw, f"--set {key}") if raw != "" else ""
    except CosimError:
        raise CosimError(f"--set {item!r}: the value is not valid YAML") from None
    here = _from_working_dir(key, value)
    set_field(data, key, value if here is None else here, f"--set {item!r}")


def set_field(data: dict[str, Any], dotted: str, value: Any, where: str) -> None:
    """data[a][b][c] = value for dotted 'a.b.c' (sections created as needed); a number indexes an existing
    list of the scenario, e.g. `road.weather.events.0.friction`. ``where`` starts every error line."""
    parts = dotted.split(".")
    if any(not p for p in parts):
        raise CosimError(f"{where}: expected a dotted scenario field like plant.stiffness_scale, got {dotted!r}")
    node: Any = data
    for depth, part in enumerate(parts):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CosimError(f"{where}: {'.'.join(parts[:depth])} is a list of {len(node)}; "
                                 f"expected an index 0..{len(node) - 1}, got {part!r}")
            key: Any = int(part)
        else:
            key = part
        if depth == len(parts) - 1:
            node[key] = copy.deepcopy(value)
            return
        child = node[key] if isinstance(node, list) else node.setdefault(key, {})
        if not isinstance(child, (dict, list)):
            raise CosimError(f"{where}: {'.'.join(parts[:depth + 1])} is a value, not a section")
        node = child


def describe_error(exc: ValidationError) -> str:
    """The first validation error as 'field a.b: what was expected (got ...)'."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not _is_union_tag(p))
    msg = " ".join(err["msg"].split())  # one line, whatever a nested validator put in it
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "value_error":
        msg = msg.removeprefix("Value error, ")
    elif "input" in err and err["type"] != "missing" and not isinstance(err["input"], dict):
        got = repr(err["input"])
        msg = f"{msg} (got {got if len(got) <= 80 else got[:77] + '...'})"
    more = f" (+{len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
    return f"field {loc or '<root>'}: {msg}{more}"


def _is_union_tag(part: Any) -> bool:
    return part in ("InitialState", "InitialGrid", "straight", "sumo") or str(part).startswith("function-")
