"""The trained SAC policy as a controller, with the curvature feedforward on curved roads.

The paper's policies were trained on a straight road; on a curve they act on the
error state around the steady-state cornering solution: delta = delta_ss(kappa) +
pi(x - x_ss(kappa)), so a constant curve leaves no standing error in the nominal
model. On a straight road (kappa = 0) this is exactly pi(x).
"""

from __future__ import annotations

from controllers.base import Info, Observation, saturate
from controllers.sac.inference import SacActor
from controllers.vehicle import DELTA_MAX_RAD, CurvatureFeedforward, VehicleParams


class SacController:
    name = "sac"

    def __init__(self, actor: SacActor, params: VehicleParams) -> None:
        self.actor, self.params = actor, params
        self._feedforward = CurvatureFeedforward(params)

    def reset(self) -> None:
        pass

    @property
    def counters(self) -> dict[str, int]:
        return {}  # no fallbacks: the command is a closed form

    def act(self, obs: Observation) -> tuple[float, Info]:
        kappa = float(obs.kappa_preview[0])
        if kappa == 0.0:
            delta = self.actor.act(obs.x)
            return delta, {"delta_sac": delta}
        delta_ff, x_ss = self._feedforward(kappa)
        delta = saturate(delta_ff + self.actor.act(obs.x - x_ss), DELTA_MAX_RAD)
        return delta, {"delta_sac": delta, "delta_ff": delta_ff}
