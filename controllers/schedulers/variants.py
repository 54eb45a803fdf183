"""The scheduler variants of the ablation, their configuration, and one factory.

fixed: lam_nom always (the paper). state: the SAC training box. v2x: friction
ahead and weather over V2X, and the loss of every V2X source after hazards were
reported (link). residual: the Kalman NIS monitor. all: the three together.
oracle: the state signal and the true friction under the ego with full
confidence (an upper bound for what V2X can tell).

Two plain mappings are the extension points: ``SIGNALS`` (signal name -> how to build
its gain from the configuration and the nominal model) and ``VARIANTS`` (variant name
-> the signals it combines). A new signal is one entry in each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pydantic import field_validator

from controllers.schedulers.base import FixedScheduler, Scheduler, SchedulerInputs
from controllers.schedulers.residual import KalmanResidual, ResidualSignal
from controllers.schedulers.scheduled import GainScheduler, Shaping
from controllers.schedulers.signals import FrictionSignal, LinkLossMonitor, LinkLossSignal, StateSignal
from controllers.vehicle import DiscreteModel


class SchedulerConfig(Shaping):
    """`kind` picks the variant; every parameter of every signal lives here (and so in the scenario)."""

    kind: str = "fixed"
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


@dataclass(frozen=True)
class Signal:
    """One authority gain g(inputs) in [0, 1], and what to clear when an episode starts."""

    gain: Callable[[SchedulerInputs], float]
    reset: Callable[[], None] | None = None
    residual: KalmanResidual | None = None  # the signal's model-residual filter, which other readers may share


def _state(config: SchedulerConfig, model: DiscreteModel) -> Signal:
    return Signal(config.state.of)


def _v2x(config: SchedulerConfig, model: DiscreteModel) -> Signal:
    return Signal(config.friction.of)


def _oracle(config: SchedulerConfig, model: DiscreteModel) -> Signal:
    return Signal(config.friction.oracle_of)


def _residual(config: SchedulerConfig, model: DiscreteModel) -> Signal:
    monitor = KalmanResidual(model, config.residual)
    return Signal(monitor.of, monitor.reset, monitor)


def _link(config: SchedulerConfig, model: DiscreteModel) -> Signal:
    monitor = LinkLossMonitor(config.link_loss, config.friction, config.lam_nom)
    return Signal(monitor.gain, monitor.reset)


SIGNALS: dict[str, Callable[[SchedulerConfig, DiscreteModel], Signal]] = {
    "state": _state,
    "v2x": _v2x,
    "oracle": _oracle,
    "residual": _residual,
    "link": _link,
}

VARIANTS: dict[str, tuple[str, ...]] = {
    "fixed": (),
    "state": ("state",),
    "v2x": ("v2x", "link"),
    "residual": ("residual",),
    "all": ("state", "v2x", "residual", "link"),
    "oracle": ("state", "oracle"),
}


def build_scheduler(config: SchedulerConfig, model: DiscreteModel) -> Scheduler:
    """The scheduler of `config.kind`; `model` is the controllers' nominal model (its residual, its time step)."""
    if not VARIANTS[config.kind]:
        return FixedScheduler(config.lam_nom)
    signals = {name: SIGNALS[name](config, model) for name in VARIANTS[config.kind]}
    return GainScheduler(config.kind, config, model.dt_s, {name: s.gain for name, s in signals.items()},
                         [s.reset for s in signals.values() if s.reset is not None],
                         next((s.residual for s in signals.values() if s.residual is not None), None))
