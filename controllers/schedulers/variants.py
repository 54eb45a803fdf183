"""The scheduler variants of the ablation, their configuration, and one factory.

fixed: lambda_nom always (the paper). state: the SAC training box. v2x: friction
ahead and weather over V2X, and the loss of every V2X source after hazards were
reported (link). residual: the Kalman NIS monitor. all: the three together.
oracle: the state signal and the true friction under the ego with full
confidence (an upper bound for what V2X can tell).
"""

from __future__ import annotations

from collections.abc import Callable

from pydantic import Field, field_validator

from controllers.schedulers.base import FixedScheduler, Scheduler, SchedulerInputs
from controllers.schedulers.residual import KalmanResidual, ResidualSignal
from controllers.schedulers.scheduled import GainScheduler, Shaping
from controllers.schedulers.signals import FrictionSignal, LinkLossMonitor, LinkLossSignal, StateSignal
from controllers.vehicle import DiscreteModel

VARIANTS: dict[str, tuple[str, ...]] = {
    "fixed": (),
    "state": ("state",),
    "v2x": ("v2x", "link"),
    "residual": ("residual",),
    "all": ("state", "v2x", "residual", "link"),
    "oracle": ("state", "oracle"),
}


class SchedulerConfig(Shaping):
    """`kind` picks the variant; every parameter of every signal lives here (and so in the scenario)."""

    kind: str = "fixed"
    preview_m: float = Field(150.0, gt=0)  # how far ahead V2X friction counts
    state: StateSignal = StateSignal()
    friction: FrictionSignal = FrictionSignal()
    residual: ResidualSignal = ResidualSignal()
    link_loss: LinkLossSignal = LinkLossSignal()

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, kind: str) -> str:
        if kind not in VARIANTS:
            raise ValueError(f"expected one of {sorted(VARIANTS)}, got {kind!r}")
        return kind


def build_scheduler(config: SchedulerConfig, model: DiscreteModel, dt_s: float) -> Scheduler:
    """The scheduler of `config.kind`; `model` is the controllers' nominal model (for the residual)."""
    if config.kind == "fixed":
        return FixedScheduler(config.lambda_nom)
    gains: dict[str, Callable[[SchedulerInputs], float]] = {}
    hooks: list[Callable[[], None]] = []
    for signal in VARIANTS[config.kind]:
        if signal == "state":
            gains["state"] = lambda i: config.state.gain(float(i.x[0]), float(i.x[1]))
        elif signal == "v2x":
            gains["v2x"] = lambda i: config.friction.gain(i.friction_ahead, i.weather)
        elif signal == "oracle":
            gains["oracle"] = lambda i: config.friction.oracle_gain(i.mu_true)
        elif signal == "residual":
            monitor = KalmanResidual(model, config.residual)
            gains["residual"] = lambda i, m=monitor: m.gain(m.update(i.x, i.delta_prev_rad, i.kappa_prev))
            hooks.append(monitor.reset)
        elif signal == "link":
            link = LinkLossMonitor(config.link_loss, config.friction, config.lambda_nom)
            gains["link"] = link.gain
            hooks.append(link.reset)
    return GainScheduler(config.kind, config, dt_s, gains, hooks)
