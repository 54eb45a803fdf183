"""The scenario's `kind` strings resolved through plain mappings (controller, scheduler, road)."""

from __future__ import annotations

from collections.abc import Callable

from controllers.base import Controller
from controllers.hybrid import HybridController
from controllers.mpc import MpcController, OsqpSettings
from controllers.pid import PidController
from controllers.schedulers.base import Scheduler
from controllers.schedulers.variants import build_scheduler as build_variant
from controllers.vehicle import discrete_model
from cosim.errors import CosimError
from cosim.road import Road, StraightRoad


def build_pid(scenario) -> Controller:
    return PidController(scenario.params(), scenario.controller.pid)


def build_mpc(scenario) -> Controller:
    c = scenario.controller.mpc
    settings = OsqpSettings() if c.osqp == "tight" else None
    return MpcController(scenario.params(), c, solver=c.solver, osqp_settings=settings, v2x_adapted=c.v2x_adapted)


def build_sac(scenario) -> Controller:
    from controllers.errors import ControllerError
    from controllers.sac.checkpoints import load_actor_arrays, weights_path
    from controllers.sac.inference import SacActor
    from controllers.sac.policy import SacController
    from controllers.sac.world_features import LAYOUT
    from controllers.sac.world_policy import WorldSacController

    c = scenario.controller.sac
    try:
        arrays = load_actor_arrays(weights_path(c.seed, c.weights_dir))
    except ControllerError as exc:
        raise CosimError(f"controller.sac.seed={c.seed}: {exc}") from None
    if "layout" in arrays:  # trained in cosim/World-v0 (cosim.train_world): it reads the world features
        if str(arrays["layout"]) != LAYOUT:
            raise CosimError(f"controller.sac.weights_dir: observation layout {arrays['layout']} is not {LAYOUT}")
        return WorldSacController(SacActor(arrays))
    return SacController(SacActor(arrays), scenario.params())


def build_hybrid(scenario) -> Controller:
    return HybridController(build_mpc(scenario), build_sac(scenario))


CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "pid": build_pid,
    "mpc": build_mpc,
    "sac": build_sac,
    "hybrid": build_hybrid,
}


def build_controller(scenario) -> Controller:
    return CONTROLLERS[scenario.controller.kind](scenario)


def preview_steps(scenario) -> int:
    """How many curvature samples ahead the controller uses (the MPC horizon; SAC: a World-v0 policy's preview)."""
    from controllers.sac.world_features import N_PREVIEW

    kind = scenario.controller.kind
    return scenario.controller.mpc.horizon if kind in ("mpc", "hybrid") else N_PREVIEW if kind == "sac" else 1


def build_scheduler(scenario) -> Scheduler:
    """The scheduler variant of `scheduler.kind` (controllers.schedulers.variants.VARIANTS)."""
    return build_variant(scenario.scheduler, discrete_model(scenario.params()), scenario.dt_s)


def _straight(scenario, spec) -> Road:
    return StraightRoad(scenario.road.mu, scenario.vehicle.vx_mps, scenario.dt_s)


def _sumo(scenario, spec) -> Road:
    from cosim.sumo.road import SumoRoad

    return SumoRoad(scenario.road, scenario.dt_s, spec.seed)


ROADS: dict[str, Callable[..., Road]] = {
    "straight": _straight,
    "sumo": _sumo,
}


def build_road(scenario, spec) -> Road:
    return ROADS[scenario.road.kind](scenario, spec)


def build_world(scenario, spec, session=None):
    """The episode's road (with the world side of V2X) and the ego's V2X end (or None).

    `session`: a Zenoh session to a world process (split mode); None runs everything here.
    """
    run_id = f"{scenario.name}-{spec.index}"
    cfg = scenario.v2x
    if session is not None:
        from cosim.split import RemoteRoad, split_bus_config

        if not cfg.enabled:
            return RemoteRoad(session, run_id), None
        from cosim.v2x_link import EgoV2X
        from v2x.bus import BusSubscriber

        subscriber = BusSubscriber(session, split_bus_config(cfg.bus, run_id))
        road = RemoteRoad(session, run_id, on_marker=subscriber.add_marker)  # the markers ride on the road frames
        return road, EgoV2X(cfg, subscriber, subscriber.close)
    road = build_road(scenario, spec)
    if not cfg.enabled:
        return road, None
    from cosim.v2x_link import embedded

    return embedded(cfg, road, spec.seed, run_id)
