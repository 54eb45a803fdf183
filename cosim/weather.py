"""Weather timeline of a scenario: events → road surface state → friction μ per edge and time.

SUMO has no weather model; this module decides the true surface friction and
the SUMO bridge writes it into the lanes (``lane.setFriction``) when it changes.

Surface state → μ (peak tyre-road friction, nominal values)
----------------------------------------------------------
========  =======  ===============================================================
state     μ        typical range and source
========  =======  ===============================================================
dry       1.00     dry asphalt 0.8-1.0; 1.0 is SUMO's default lane friction, so a
                   dry scenario is the paper's (unsaturated) plant
damp      0.80     thin film < ~0.4 mm (the film from which a road counts as
                   "wet", Tulloch & Stocker 2011), between dry and wet
wet       0.70→0.5 wet asphalt 0.5-0.7 (Noon 1994: wet asphaltic concrete 0.50);
                   falls linearly with rain intensity over 0.5-7.6 mm/h
flooded   0.40→0.3 standing water / thick film 0.3-0.4 (onset of hydroplaning);
                   falls linearly over 7.6-30 mm/h
snow      0.25     packed snow 0.2-0.3 (Noon 1994: snow 0.20-0.25)
ice       0.10     ice 0.05-0.15 (Noon 1994: ice 0.10-0.15)
========  =======  ===============================================================

Rain intensity classes follow the AMS Glossary of Meteorology (light < 2.5,
moderate 2.5-7.6, heavy > 7.6 mm/h): below 0.5 mm/h (drizzle) the surface
becomes ``damp``, up to 7.6 mm/h ``wet``, above ``flooded``. Wallman & Åström
(2001, VTI meddelande 911A) review how much such values depend on the
measuring method; a scenario may override any entry (``friction_table``) or
set μ directly (``surface`` event with ``friction``).

References: R. K. Noon, *Engineering Analysis of Vehicular Accidents*, CRC
Press 1994; C.-G. Wallman, H. Åström, *Friction measurement methods and the
correlation between road friction and traffic safety*, VTI meddelande 911A,
2001; AMS Glossary of Meteorology, "Rain".

Transitions: each event moves μ from its value at the event time to the
event's target along a smoothstep (C¹, 3x²-2x³) over ``transition_s``; the
reported state switches half-way. A later event starts from wherever μ is.
Times are episode times (s, 0 = ego start).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import msgspec
import numpy as np
from pydantic import BeforeValidator, Field, PlainSerializer, model_validator

from controllers.params import Params
from v2x.messages import SurfaceState

# a surface state as scenario files write it: its label ("wet"), parsed into the one vocabulary
Surface = Annotated[
    SurfaceState,
    BeforeValidator(lambda v: SurfaceState.from_label(v) if isinstance(v, str) else v),
    PlainSerializer(lambda s: s.label, return_type=str),
]

_NOMINAL_FRICTION: dict[SurfaceState, float] = {
    SurfaceState.DRY: 1.0, SurfaceState.DAMP: 0.8, SurfaceState.WET: 0.6, SurfaceState.FLOODED: 0.35,
    SurfaceState.SNOW: 0.25, SurfaceState.ICE: 0.10,
}
DRIZZLE_MAX_MM_H = 0.5
HEAVY_RAIN_MM_H = 7.6
_FLOODED_FLOOR_MM_H = 30.0


def nominal_friction(state: SurfaceState) -> float:
    """Nominal μ of a surface state (table in the module docstring; wet/flooded: mid-range)."""
    return _NOMINAL_FRICTION[state]


def table_friction(table: dict[SurfaceState, float], state: SurfaceState) -> float:
    """μ of ``state``: the scenario's override in ``table`` if it has one, else the nominal value."""
    return table.get(state, nominal_friction(state))


def rain_surface(intensity_mm_h: float) -> tuple[SurfaceState, float]:
    """Surface state and μ under rain of ``intensity_mm_h`` (see the module docstring).

    μ is continuous within a class and decreases with intensity: wet 0.70→0.50
    over 0.5-7.6 mm/h, flooded 0.40→0.30 over 7.6-30 mm/h.
    """
    if intensity_mm_h < DRIZZLE_MAX_MM_H:
        return SurfaceState.DAMP, nominal_friction(SurfaceState.DAMP)
    if intensity_mm_h < HEAVY_RAIN_MM_H:
        return SurfaceState.WET, float(np.interp(intensity_mm_h, [DRIZZLE_MAX_MM_H, HEAVY_RAIN_MM_H], [0.70, 0.50]))
    return SurfaceState.FLOODED, float(np.interp(intensity_mm_h, [HEAVY_RAIN_MM_H, _FLOODED_FLOOR_MM_H], [0.40, 0.30]))


class _Event(Params):
    """Common fields: when, where, and how fast the surface changes."""

    t_s: float = Field(ge=0.0, description="episode time the event starts (s)")
    edges: tuple[str, ...] | None = Field(None, min_length=1, description="edges it applies to; None = all")
    s_range_m: tuple[float, float] | None = Field(None, description="route arc-length range it applies to (m)")
    transition_s: float | None = Field(None, ge=0.0, description="transition time; None = timeline default")

    @model_validator(mode="after")
    def _check_range(self):
        if self.s_range_m is not None and not self.s_range_m[0] < self.s_range_m[1]:
            raise ValueError(f"s_range_m: expected [start, end] with start < end, got {list(self.s_range_m)}")
        return self

    def applies(self, edge: str, s_span_m: tuple[float, float] | None = None) -> bool:
        """Whether the event covers ``edge`` (whose route span is ``s_span_m``, if known)."""
        if self.edges is not None and edge not in self.edges:
            return False
        if self.s_range_m is None:
            return True
        if s_span_m is None:
            return False
        a, b = self.s_range_m
        return s_span_m[0] <= b and s_span_m[1] >= a and (s_span_m[0] < b or s_span_m[0] == s_span_m[1])

    def target(self, table: dict[SurfaceState, float]) -> tuple[SurfaceState, float]:
        """Surface state and μ the event leads to."""
        raise NotImplementedError


class RainEvent(_Event):
    """Rain starts (or changes intensity)."""

    kind: Literal["rain"] = "rain"
    intensity_mm_h: float = Field(gt=0.0, le=500.0, description="rain intensity (mm/h); 500 is past any record")

    def target(self, table: dict[SurfaceState, float]) -> tuple[SurfaceState, float]:
        state, mu = rain_surface(self.intensity_mm_h)
        return state, table.get(state, mu)


class _FixedSurfaceEvent(_Event):
    """An event that always leads to the same surface state (``surface``)."""

    surface: ClassVar[SurfaceState]

    def target(self, table: dict[SurfaceState, float]) -> tuple[SurfaceState, float]:
        return self.surface, table_friction(table, self.surface)


class DryingEvent(_FixedSurfaceEvent):
    """Rain stops and the road dries (slow: give it a long ``transition_s``)."""

    kind: Literal["drying"] = "drying"
    surface: ClassVar[SurfaceState] = SurfaceState.DRY


class FreezingEvent(_FixedSurfaceEvent):
    """The water film freezes: ice."""

    kind: Literal["freezing"] = "freezing"
    surface: ClassVar[SurfaceState] = SurfaceState.ICE


class SnowEvent(_FixedSurfaceEvent):
    """Snow covers the road."""

    kind: Literal["snow"] = "snow"
    surface: ClassVar[SurfaceState] = SurfaceState.SNOW


class SurfaceEvent(_Event):
    """Set a surface state directly, optionally with an exact μ."""

    kind: Literal["surface"] = "surface"
    state: Surface
    friction: float | None = Field(None, gt=0.0, le=2.0, description="μ; None = the state's nominal value")

    def target(self, table: dict[SurfaceState, float]) -> tuple[SurfaceState, float]:
        if self.friction is not None:
            return self.state, self.friction
        return self.state, table_friction(table, self.state)


WeatherEvent = Annotated[
    RainEvent | DryingEvent | FreezingEvent | SnowEvent | SurfaceEvent, Field(discriminator="kind")
]


class Conditions(msgspec.Struct, frozen=True):
    """Surface at one place and time: state, μ, and the rain intensity in effect (mm/h, 0 = none)."""

    state: SurfaceState
    friction: float
    rain_mm_h: float


@dataclass(frozen=True)
class _Ramp:
    t0_s: float
    t1_s: float
    mu0: float
    mu1: float
    state0: SurfaceState
    state1: SurfaceState
    rain_mm_h: float

    def fraction(self, t_s: float) -> float:
        if self.t1_s <= self.t0_s:
            return 1.0
        x = min(max((t_s - self.t0_s) / (self.t1_s - self.t0_s), 0.0), 1.0)
        return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class FrictionProfile:
    """The weather timeline compiled for one edge: μ(t) and state(t) by bisection over ramps."""

    initial: Conditions
    ramps: tuple[_Ramp, ...]
    starts_s: tuple[float, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "starts_s", tuple(r.t0_s for r in self.ramps))

    @property
    def settled_after_s(self) -> float:
        """Time after which nothing changes any more (s)."""
        return self.ramps[-1].t1_s if self.ramps else 0.0

    def conditions_at(self, t_s: float) -> Conditions:
        """State, μ and rain at episode time ``t_s``."""
        i = bisect.bisect_right(self.starts_s, t_s) - 1
        if i < 0:
            return self.initial
        r = self.ramps[i]
        x = r.fraction(t_s)
        linear = 1.0 if r.t1_s <= r.t0_s else min(max((t_s - r.t0_s) / (r.t1_s - r.t0_s), 0.0), 1.0)
        return Conditions(r.state1 if linear >= 0.5 else r.state0, r.mu0 * (1.0 - x) + r.mu1 * x, r.rain_mm_h)

    def friction_at(self, t_s: float) -> float:
        """μ at episode time ``t_s``."""
        return self.conditions_at(t_s).friction


class WeatherTimeline(Params):
    """Scenario weather: an initial surface and timed events (see the module docstring)."""

    initial: Surface = SurfaceState.DRY
    transition_s: float = Field(30.0, ge=0.0, description="default transition time of events (s)")
    friction_table: dict[Surface, float] = Field(
        default_factory=dict, description="overrides of the nominal μ per state"
    )
    events: tuple[WeatherEvent, ...] = ()

    @model_validator(mode="after")
    def _check_table(self):
        for state, mu in self.friction_table.items():
            if not 0.0 < mu <= 2.0:
                raise ValueError(f"friction_table.{state.label}: expected 0 < μ ≤ 2, got {mu}")
        return self

    def _mu(self, state: SurfaceState) -> float:
        return table_friction(self.friction_table, state)

    def profile(self, edge: str, s_span_m: tuple[float, float] | None = None) -> FrictionProfile:
        """Compile the events that cover ``edge`` (route span ``s_span_m``) into a FrictionProfile."""
        table = dict(self.friction_table)
        initial = Conditions(self.initial, self._mu(self.initial), 0.0)
        ramps: list[_Ramp] = []
        current = FrictionProfile(initial, ())
        for ev in sorted((e for e in self.events if e.applies(edge, s_span_m)), key=lambda e: e.t_s):
            now = current.conditions_at(ev.t_s)
            state, mu = ev.target(table)
            duration = self.transition_s if ev.transition_s is None else ev.transition_s
            rain = ev.intensity_mm_h if isinstance(ev, RainEvent) else 0.0
            ramps.append(_Ramp(ev.t_s, ev.t_s + duration, now.friction, mu, now.state, state, rain))
            current = FrictionProfile(initial, tuple(ramps))
        return current

    def conditions_at(self, t_s: float, edge: str, s_span_m: tuple[float, float] | None = None) -> Conditions:
        """Surface state, μ and rain on ``edge`` at episode time ``t_s``."""
        return self.profile(edge, s_span_m).conditions_at(t_s)

    def surface_at(self, t_s: float, edge: str, s_span_m: tuple[float, float] | None = None) -> SurfaceState:
        """Surface state on ``edge`` at episode time ``t_s``."""
        return self.conditions_at(t_s, edge, s_span_m).state

    def friction_at(self, t_s: float, edge: str, s_span_m: tuple[float, float] | None = None) -> float:
        """True surface friction μ on ``edge`` at episode time ``t_s``."""
        return self.conditions_at(t_s, edge, s_span_m).friction

    def edges_named(self) -> set[str]:
        """Every edge id some event names (for checking them against the net)."""
        return {e for ev in self.events if ev.edges for e in ev.edges}
