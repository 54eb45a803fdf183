"""A SAC policy trained in `cosim/World-v0` as a controller: it reads the world features itself.

delta = pi(o), o = `world_features(x, kappa_preview, friction_ahead)`: the policy saw the
curvature ahead and the V2X friction ahead in training, so it gets no curvature feedforward
(unlike the paper's straight-road policies, `controllers.sac.policy`).
"""

from __future__ import annotations

from controllers.base import Info, Observation
from controllers.sac.inference import SacActor
from controllers.sac.world_features import world_features


class WorldSacController:
    name = "sac"

    def __init__(self, actor: SacActor) -> None:
        self.actor = actor

    def reset(self) -> None:
        pass

    @property
    def counters(self) -> dict[str, int]:
        return {}  # no fallbacks: the command is a closed form

    def act(self, obs: Observation) -> tuple[float, Info]:
        delta = self.actor.act(world_features(obs.x, obs.kappa_preview, obs.friction_ahead))
        return delta, {"delta_sac": delta}
