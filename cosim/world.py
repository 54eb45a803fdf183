"""Where an episode's world lives: the caller picks one factory, the episode loop never asks.

A world is what the ego side sees: the road (`cosim.road.Road`) and, with V2X on, the
ego's V2X end (`cosim.v2x_link.EgoV2X`). Two factories build it behind that one
interface, as stable-baselines3's caller picks `DummyVecEnv` or `SubprocVecEnv`:

- `embedded_world`: everything in this process: the road (SUMO via libsumo), the world side
  of V2X as the road's step listener, and one Zenoh session carrying the bus to the ego.
- `RemoteWorld(session)`: split mode: the road frames and the V2X bus come from a world
  process over `session` (`cosim.split` serves that side).

A factory enters every resource it opens into the episode's `contextlib.ExitStack`, so the
episode closes them all, in reverse order, however it ends.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass

from cosim.errors import CosimError
from cosim.road import Road
from cosim.roads import build_road
from cosim.scenario import EpisodeSpec, Scenario
from cosim.split import RemoteRoad, split_bus_config
from cosim.v2x_keys import Keyring, require_key_file
from cosim.v2x_link import EgoV2X, WorldSideV2X
from cosim.v2x_sources import source_kinds
from v2x.bus import BusSubscriber
from v2x.errors import V2XError
from v2x.sessions import EmbeddedBus


@dataclass(frozen=True)
class World:
    """The episode's road and the ego's V2X end (None with V2X off)."""

    road: Road
    v2x: EgoV2X | None


WorldFactory = Callable[[Scenario, EpisodeSpec, contextlib.ExitStack], World]


def embedded_world(scenario: Scenario, spec: EpisodeSpec, stack: contextlib.ExitStack) -> World:
    """Road, V2X sources, bus and ego receiver, all in this process (one Zenoh session, no second process)."""
    road = stack.enter_context(build_road(scenario, spec))
    cfg = scenario.v2x
    if not cfg.enabled:
        return World(road, None)
    bus_config = cfg.bus.model_copy(update={"run_id": scenario.run_id(spec)})
    try:
        bus = stack.enter_context(EmbeddedBus(bus_config, source_kinds(cfg), one_thread=True))
    except V2XError as exc:
        raise CosimError(f"v2x: cannot open the Zenoh bus: {exc}") from None
    route = road.route_geometry()
    keys = Keyring.for_run(cfg)  # fresh from the OS unless the scenario names a key file
    world_side = WorldSideV2X(cfg, route, road.lane_frictions(), scenario.road.weather, spec.seed, bus.publisher,
                              keys.signers(cfg))
    road.add_step_listener(world_side.step)
    return World(road, EgoV2X(cfg, route, bus.subscriber, keys.trust_list(cfg), scenario.params()))


class RemoteWorld:
    """Split mode, ego side: each episode's world is served by `cosim world` over ``session``."""

    def __init__(self, session, keys: Keyring | None = None) -> None:
        """``keys``: the run's keyring (``--split`` makes one); None: the scenario's ``v2x.keys`` file."""
        self.session, self.keys = session, keys

    def __call__(self, scenario: Scenario, spec: EpisodeSpec, stack: contextlib.ExitStack) -> World:
        run_id = scenario.run_id(spec)
        cfg = scenario.v2x
        if not cfg.enabled:
            return World(stack.enter_context(RemoteRoad(self.session, run_id)), None)
        # declared before the road starts, so the world's bus finds it; the markers ride on the road frames
        # bus_markers=False: the lockstep takes a step's marker from the world's road frame only
        subscriber = stack.enter_context(BusSubscriber(self.session, split_bus_config(cfg.bus, run_id),
                                                       bus_markers=False))
        road = stack.enter_context(RemoteRoad(self.session, run_id, on_marker=subscriber.add_marker))
        try:
            subscriber.wait_ready()
        except V2XError as exc:
            raise CosimError(f"v2x: the bus did not come up: {exc}") from None
        keys = self.keys if self.keys is not None else Keyring.load(require_key_file(cfg), cfg)
        return World(road, EgoV2X(cfg, road.route_geometry(), subscriber, keys.trust_list(cfg), scenario.params()))
