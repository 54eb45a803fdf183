"""Authority gains g in [0, 1] from each signal; every one is monotone and 1 when it knows nothing."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from controllers.params import Params
from controllers.schedulers.base import FrictionAhead, SchedulerInputs, WeatherNow


def ramp_down(value: float, full: float, zero: float) -> float:
    """1 for value <= full, 0 for value >= zero, smoothstep in between (C1, monotone non-increasing)."""
    if value <= full:
        return 1.0
    if value >= zero:
        return 0.0
    u = (value - full) / (zero - full)
    return 1.0 - u * u * (3.0 - 2.0 * u)


class StateSignal(Params):
    """|e_y| / 0.4 m and |e_psi| / 0.10 rad against the SAC training box (the paper's SAC section)."""

    ey_box_m: float = Field(0.4, gt=0)
    epsi_box_rad: float = Field(0.10, gt=0)
    ratio_full: float = Field(0.65, ge=0)  # below this box ratio the learned policy keeps full authority
    ratio_zero: float = Field(1.0, gt=0)  # at the box edge authority goes to the MPC

    @model_validator(mode="after")
    def _ordered(self) -> StateSignal:
        if self.ratio_zero <= self.ratio_full:
            raise ValueError("ratio_zero must be greater than ratio_full")
        return self

    def gain(self, e_y: float, e_psi: float) -> float:
        ratio = max(abs(e_y) / self.ey_box_m, abs(e_psi) / self.epsi_box_rad)
        return ramp_down(ratio, self.ratio_full, self.ratio_zero)

    def of(self, inputs: SchedulerInputs) -> float:
        """The gain of the scheduler's inputs (the `Signal.gain` of the `state` signal)."""
        return self.gain(float(inputs.x[0]), float(inputs.x[1]))


# keyed by surface label; the scenario schema checks every key against the one vocabulary
SURFACE_GAIN = {"dry": 1.0, "damp": 1.0, "wet": 0.5, "flooded": 0.1, "snow": 0.1, "ice": 0.0}


class FrictionSignal(Params):
    """Friction ahead: full authority above mu_ok, none below mu_bad, weighted by confidence and freshness."""

    mu_ok: float = Field(0.7, ge=0, le=1.2)
    mu_bad: float = Field(0.3, ge=0, le=1.2)
    # a surface report describes a place: it counts for minutes (the world model's validity,
    # v2x.world_model.friction_report_max_age_s and the DENM's), its weight fading linearly to 0
    # at max_age_s on top of the confidence the world model lowers with age; older: g = 1
    max_age_s: float = Field(600.0, gt=0)
    weather_max_age_s: float = Field(30.0, gt=0)
    surface_gain: dict[str, float] = Field(default_factory=lambda: dict(SURFACE_GAIN))

    @model_validator(mode="after")
    def _ordered(self) -> FrictionSignal:
        if self.mu_bad >= self.mu_ok:
            raise ValueError("mu_bad must be below mu_ok")
        if any(not 0.0 <= g <= 1.0 for g in self.surface_gain.values()):
            raise ValueError("surface_gain values must lie in [0, 1]")
        return self

    def friction_gain(self, report: FrictionAhead | None) -> float:
        if report is None or not math.isfinite(report.mu) or report.age_s > self.max_age_s or report.age_s < 0:
            return 1.0
        g_mu = 1.0 - ramp_down(report.mu, self.mu_bad, self.mu_ok)  # 1 at mu_ok and above, 0 at mu_bad
        weight = min(max(report.confidence, 0.0), 1.0) * (1.0 - report.age_s / self.max_age_s)
        return 1.0 - weight * (1.0 - g_mu)

    def weather_gain(self, weather: WeatherNow | None) -> float:
        if weather is None or weather.age_s > self.weather_max_age_s or weather.age_s < 0:
            return 1.0
        return self.surface_gain.get(weather.surface, 1.0)

    def gain(self, report: FrictionAhead | None, weather: WeatherNow | None) -> float:
        return min(self.friction_gain(report), self.weather_gain(weather))

    def of(self, inputs: SchedulerInputs) -> float:
        """The `v2x` signal: friction ahead and weather as the ego's V2X world model reports them."""
        return min(self.friction_gain(inputs.friction_ahead), self.weather_gain(inputs.weather))

    def oracle_of(self, inputs: SchedulerInputs) -> float:
        """The `oracle` signal: the true friction under the ego."""
        return self.oracle_gain(inputs.mu_true)

    def oracle_gain(self, mu_true: float | None) -> float:
        """The true friction under the ego with full confidence: an upper bound for the V2X signal."""
        return self.friction_gain(None if mu_true is None else FrictionAhead(mu_true, 0.0, 1.0))


class LinkLossSignal(Params):
    """Every V2X source silent after hazards were reported: lambda falls to lam_degraded.

    A hazard is a report that lowered authority (friction or weather gain < 1) while the link
    was up; it is remembered for memory_s after its last report. The link is lost when no
    source has been heard for after_s. Then g = min(1, lam_degraded / lam_nom): never
    more authority than the other signals allow. No hazard, or V2X that never spoke: g = 1.
    """

    after_s: float = Field(2.0, gt=0)  # every source silent this long: the link is lost
    lam_degraded: float = Field(1.0, ge=0)  # lambda while blind after hazards (alpha = 0.5)
    memory_s: float = Field(600.0, gt=0)  # a hazard counts this long after it was last reported


class LinkLossMonitor:
    """The state of `LinkLossSignal` over an episode: when a hazard was last reported."""

    def __init__(self, signal: LinkLossSignal, friction: FrictionSignal, lam_nom: float) -> None:
        self.signal, self.friction = signal, friction
        self._degraded = 1.0 if lam_nom <= 0 else min(1.0, signal.lam_degraded / lam_nom)
        self.reset()

    def reset(self) -> None:
        self._hazard_t_s: float | None = None

    def gain(self, inputs: SchedulerInputs) -> float:
        silent = inputs.v2x_silent_s
        if silent is None or not math.isfinite(silent):
            return 1.0  # never heard: nothing was reported, nothing is lost
        if silent < self.signal.after_s:
            if self.friction.gain(inputs.friction_ahead, inputs.weather) < 1.0:
                self._hazard_t_s = inputs.t_s
            return 1.0
        if self._hazard_t_s is not None and inputs.t_s - self._hazard_t_s <= self.signal.memory_s:
            return self._degraded
        return 1.0
