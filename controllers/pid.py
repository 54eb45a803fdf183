"""PID on the lateral error with an analytic derivative and a curvature feedforward.

delta_k = sat( delta_ss(kappa_k) - (K_p e_y + K_i sum_j e_y,j dt + K_d de_y/dt) ),
de_y/dt = v_y + v_x e_psi (the model's e_y row, no finite differences).

The paper gives no gains. The defaults were fitted to its Table 2 PID row
(RMSE 0.0319 m, max|e_y| 0.250 m, mean|delta| 0.00279 rad) by
`benchmarks/fit_pid.py`: bounded Nelder-Mead (gains >= 0) on the summed squared
relative errors of the three metrics on the nominal task. It lands on a PD
controller (K_i -> 0) with RMSE 0.03210 (+0.6 %), max|e_y| 0.2462 (-1.5 %),
mean|delta| 0.00279 (-0.1 %).
"""

from __future__ import annotations

from pydantic import Field

from controllers.base import Info, Observation, saturate
from controllers.params import Params
from controllers.vehicle import DELTA_MAX_RAD, CurvatureFeedforward, VehicleParams


class PidGains(Params):
    kp: float = Field(0.3563, ge=-1e3, le=1e3)
    ki: float = Field(0.0, ge=-1e3, le=1e3)
    kd: float = Field(0.0635, ge=-1e3, le=1e3)


class PidController:
    name = "pid"

    def __init__(self, params: VehicleParams, gains: PidGains = PidGains()) -> None:
        self.params, self.gains = params, gains
        self._feedforward = CurvatureFeedforward(params)
        self._integral = 0.0

    def reset(self) -> None:
        self._integral = 0.0

    @property
    def counters(self) -> dict[str, int]:
        return {}  # no fallbacks: the command is a closed form

    def act(self, obs: Observation) -> tuple[float, Info]:
        e_y, e_psi, v_y, _ = obs.x
        de_y = v_y + self.params.vx_mps * e_psi
        self._integral += e_y * self.params.dt_s
        g = self.gains
        feedforward = self._feedforward(float(obs.kappa_preview[0]))[0]
        delta = saturate(feedforward - (g.kp * e_y + g.ki * self._integral + g.kd * de_y), DELTA_MAX_RAD)
        return delta, {"delta_ff": feedforward}
