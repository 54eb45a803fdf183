"""Scenario files: a pydantic schema that is the configuration and its validation at once.

Defaults are the paper's nominal task (Table 1 vehicle, x0 = (0.2, 0.05, 0, 0),
400 steps of 0.05 s, straight dry road, MPC). `load_scenario` reads YAML, applies
`--set dotted.key=value` overrides and validates; every problem a user can cause
becomes one `CosimError` line naming the file, the field and what was expected.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from controllers.mpc import MpcConfig
from controllers.pid import PidGains
from controllers.safety_filter import FilterConfig
from controllers.schedulers.variants import SchedulerConfig
from controllers.vehicle import VehicleParams
from cosim.errors import CosimError
from cosim.sumo.config import SumoRoadConfig
from cosim.v2x_config import V2XConfig

DEFAULT_STEPS = 400
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class VehicleConfig(Strict):
    """Table 1 of the paper, defaults from `VehicleParams` (the sample time is the scenario's `dt_s`)."""

    mass_kg: Positive = VehicleParams.mass_kg
    yaw_inertia_kgm2: Positive = VehicleParams.yaw_inertia_kgm2
    lf_m: Positive = VehicleParams.lf_m
    lr_m: Positive = VehicleParams.lr_m
    cf_n_per_rad: Positive = VehicleParams.cf_n_per_rad
    cr_n_per_rad: Positive = VehicleParams.cr_n_per_rad
    vx_mps: Positive = VehicleParams.vx_mps

    def params(self, dt_s: float) -> VehicleParams:
        return VehicleParams(**self.model_dump(), dt_s=dt_s)


class InitialState(Strict):
    e_y: float = 0.2
    e_psi: float = 0.05
    v_y: float = 0.0
    r: float = 0.0


class InitialGrid(Strict):
    """A grid of initial conditions (the paper's multi-IC ensemble): every (e_y, e_psi) pair."""

    e_y: list[float] = Field(min_length=1)
    e_psi: list[float] = Field(min_length=1)
    v_y: float = 0.0
    r: float = 0.0


class StraightRoadConfig(Strict):
    """The paper's analytic straight road: kappa = 0, constant friction."""

    kind: Literal["straight"] = "straight"
    mu: Annotated[float, Field(ge=0, le=1.2)] = 1.0


class PlantConfig(Strict):
    """Perturbations of the true plant against the controllers' nominal model."""

    stiffness_scale: Positive = 1.0  # Case D: 0.8
    process_noise_std: tuple[NonNegative, NonNegative, NonNegative, NonNegative] = (0.0, 0.0, 0.0, 0.0)  # Case C
    tyre: Literal["brush", "linear"] = "brush"


class SacConfig(Strict):
    seed: Annotated[int, Field(ge=0)] = 0
    weights_dir: Path | None = None  # None: the committed actors


class ControllerConfig(Strict):
    """`kind` selects the controller; each kind reads its own section (hybrid: mpc, sac; filter: mpc, sac, filter)."""

    kind: str = "mpc"
    pid: PidGains = PidGains()
    mpc: MpcConfig = MpcConfig()
    sac: SacConfig = SacConfig()
    filter: FilterConfig = FilterConfig()

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, kind: str) -> str:
        from cosim.registry import CONTROLLERS

        if kind not in CONTROLLERS:
            raise ValueError(f"expected one of {sorted(CONTROLLERS)}, got {kind!r}")
        return kind


class OutputsConfig(Strict):
    trace: bool = True
    plot: bool = True


RoadConfig = Annotated[StraightRoadConfig | SumoRoadConfig, Field(discriminator="kind")]


@dataclass(frozen=True)
class EpisodeSpec:
    """What identifies one episode of a scenario: its index, initial state and noise seed."""

    index: int
    x0: tuple[float, float, float, float]
    seed: int


class Scenario(Strict):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    seed: Annotated[int, Field(ge=0)] = 0
    steps: Annotated[int, Field(ge=1)] | None = None
    duration_s: Positive | None = None
    dt_s: Positive = 0.05
    repeats: Annotated[int, Field(ge=1)] = 1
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
        if self.v2x.enabled and self.road.kind != "sumo":
            raise ValueError("v2x.enabled needs a SUMO road (road.kind: sumo): the sources live in SUMO")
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
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CosimError(f"{path}: malformed YAML{where}: {problem}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise CosimError(f"{path}: expected a mapping of scenario fields at the top level, got {type(data).__name__}")
    data.setdefault("name", path.stem)
    for item in overrides:
        apply_override(data, item)
    return validate_scenario(data, source=str(path))


def validate_scenario(data: dict[str, Any], source: str = "scenario") -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise CosimError(f"{source}: {describe_error(exc)}") from None


def apply_override(data: dict[str, Any], item: str) -> None:
    """`a.b.c=value` sets data['a']['b']['c'] to the YAML value of `value`."""
    key, sep, raw = item.partition("=")
    if not sep or not key or any(not part for part in key.split(".")):
        raise CosimError(f"--set {item!r}: expected dotted.key=value")
    try:
        value = yaml.safe_load(raw) if raw != "" else ""
    except yaml.YAMLError:
        raise CosimError(f"--set {item!r}: the value is not valid YAML") from None
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise CosimError(f"--set {item!r}: {part!r} is not a section")
        node = child
    node[parts[-1]] = value


def describe_error(exc: ValidationError) -> str:
    """The first validation error as 'field a.b: what was expected (got ...)'."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not _is_union_tag(p))
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "value_error":
        msg = msg.removeprefix("Value error, ")
    elif "input" in err and err["type"] != "missing" and not isinstance(err["input"], dict):
        msg = f"{msg} (got {err['input']!r})"
    more = f" (+{len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
    return f"field {loc or '<root>'}: {msg}{more}"


def _is_union_tag(part: Any) -> bool:
    return part in ("InitialState", "InitialGrid", "straight", "sumo") or str(part).startswith("function-")
