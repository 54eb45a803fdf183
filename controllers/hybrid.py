"""The paper's hybrid, Eq. (hybridcmd): delta = sat((1 - alpha) delta_MPC + alpha delta_SAC).

alpha = lambda / (1 + lambda); lambda -> 0 is the MPC, lambda -> inf the SAC policy.
"""

from __future__ import annotations

import math

from controllers.base import Controller, Info, Observation, saturate
from controllers.vehicle import DELTA_MAX_RAD


def blend_alpha(lam: float) -> float:
    """alpha(lambda) = lambda / (1 + lambda) in [0, 1); lambda = inf gives 1."""
    if lam < 0 or math.isnan(lam):
        raise ValueError(f"lambda must be >= 0, got {lam}")
    return 1.0 if math.isinf(lam) else lam / (1.0 + lam)


def blend(delta_mpc: float, delta_sac: float, lam: float, limit: float = DELTA_MAX_RAD) -> float:
    """Eq. (hybridcmd)."""
    a = blend_alpha(lam)
    return saturate((1.0 - a) * delta_mpc + a * delta_sac, limit)


class HybridController:
    """Blends an MPC and a SAC controller with the lambda the scheduler put in `obs.lam`."""

    name = "hybrid"

    def __init__(self, mpc: Controller, sac: Controller) -> None:
        self.mpc, self.sac = mpc, sac

    def reset(self) -> None:
        self.mpc.reset()
        self.sac.reset()

    def act(self, obs: Observation) -> tuple[float, Info]:
        d_mpc, info_mpc = self.mpc.act(obs)  # info_mpc holds delta_mpc, info_sac delta_sac
        d_sac, info_sac = self.sac.act(obs)
        delta = blend(d_mpc, d_sac, obs.lam)
        return delta, {**info_mpc, **info_sac, "alpha": blend_alpha(obs.lam)}

    @property
    def counters(self) -> dict[str, int]:
        return {**self.mpc.counters, **self.sac.counters}
