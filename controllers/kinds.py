"""Controller kinds: the scenario's `controller` section and one mapping from kind to what the kind is.

Each kind declares its own facts beside its builder, so nothing else branches on a kind's
name: whether its command depends on the scheduler's lambda (so scheduler variants
matter), whether it runs a learned policy (so SAC seeds matter), how many curvature
samples it previews, and whether `cosim ablate` runs it by default. Adding a controller
is one module with `reset` / `act` / `counters`, its parameter section here (if it has
one) and one `CONTROLLERS` entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator

from controllers.base import Controller
from controllers.errors import ControllerError
from controllers.mpc import MpcConfig
from controllers.params import Params
from controllers.pid import PidGains
from controllers.safety_filter import FilterConfig
from controllers.vehicle import VehicleParams


class SacConfig(Params):
    seed: Annotated[int, Field(ge=0)] = 0
    weights_dir: Path | None = None  # None: the committed actors


class ControllerConfig(Params):
    """`kind` selects the controller; each kind reads its own section (hybrid: mpc, sac; filter: mpc, sac, filter)."""

    kind: str = "mpc"
    pid: PidGains = PidGains()
    mpc: MpcConfig = MpcConfig()
    sac: SacConfig = SacConfig()
    filter: FilterConfig = FilterConfig()

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, kind: str) -> str:
        if kind not in CONTROLLERS:
            raise ValueError(f"expected one of {sorted(CONTROLLERS)}, got {kind!r}")
        return kind


Builder = Callable[[VehicleParams, ControllerConfig], Controller]


def _one_sample(config: ControllerConfig) -> int:
    return 1


@dataclass(frozen=True)
class ControllerKind:
    """What a controller kind is: how to build it, and the facts the engine and the tools read off it."""

    build: Builder
    scheduled: bool = False  # its command depends on the scheduler's lambda
    learned: bool = False  # it runs a trained SAC policy: `controller.sac.seed` matters
    ablation_default: bool = False  # in `cosim ablate`'s default set of controllers
    preview: Callable[[ControllerConfig], int] = _one_sample  # curvature samples it reads ahead


def build_pid(params: VehicleParams, config: ControllerConfig) -> Controller:
    from controllers.pid import PidController

    return PidController(params, config.pid)


def build_mpc(params: VehicleParams, config: ControllerConfig) -> Controller:
    from controllers.mpc import MpcController, OsqpSettings

    c = config.mpc
    settings = OsqpSettings() if c.osqp == "tight" else None
    return MpcController(params, c, solver=c.solver, osqp_settings=settings, v2x_adapted=c.v2x_adapted)


def build_sac(params: VehicleParams, config: ControllerConfig) -> Controller:
    """The paper's policy, or one trained in cosim/World-v0 (its weights carry the observation layout)."""
    from controllers.sac.checkpoints import load_actor_arrays, weights_path
    from controllers.sac.inference import SacActor
    from controllers.sac.policy import SacController
    from controllers.sac.world_features import LAYOUT
    from controllers.sac.world_policy import WorldSacController

    c = config.sac
    try:
        arrays = load_actor_arrays(weights_path(c.seed, c.weights_dir))
    except ControllerError as exc:
        raise ControllerError(f"controller.sac.seed={c.seed}: {exc}") from None
    if "layout" in arrays:  # trained in the world: it reads the world features, no feedforward
        if str(arrays["layout"]) != LAYOUT:
            raise ControllerError(f"controller.sac.weights_dir: observation layout {arrays['layout']} is not {LAYOUT}")
        return WorldSacController(SacActor(arrays))
    return SacController(SacActor(arrays), params)


def build_hybrid(params: VehicleParams, config: ControllerConfig) -> Controller:
    from controllers.hybrid import HybridController

    return HybridController(build_mpc(params, config), build_sac(params, config))


def build_filter(params: VehicleParams, config: ControllerConfig) -> Controller:
    from controllers.safety_filter import SafetyFilter

    return SafetyFilter(params, config.mpc, build_sac(params, config), config.filter,
                        v2x_adapted=config.mpc.v2x_adapted)


def _horizon(config: ControllerConfig) -> int:
    return config.mpc.horizon


def _world_preview(config: ControllerConfig) -> int:
    from controllers.sac.world_features import N_PREVIEW

    return N_PREVIEW  # a World-v0 policy reads curvature this far ahead; the paper's reads the first sample


CONTROLLERS: dict[str, ControllerKind] = {
    "pid": ControllerKind(build_pid),
    "mpc": ControllerKind(build_mpc, ablation_default=True, preview=_horizon),
    "sac": ControllerKind(build_sac, learned=True, preview=_world_preview),
    "hybrid": ControllerKind(build_hybrid, scheduled=True, learned=True, ablation_default=True, preview=_horizon),
    "filter": ControllerKind(build_filter, scheduled=True, learned=True, preview=_horizon),
}


def build_controller(params: VehicleParams, config: ControllerConfig) -> Controller:
    """The controller of `config.kind` for the nominal vehicle `params`."""
    return CONTROLLERS[config.kind].build(params, config)
