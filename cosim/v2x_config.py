"""The scenario's `v2x:` section: who broadcasts, over which channel, and what the ego trusts.

Roadside units are placed by route position (`at_s_m`, `lateral_m`) and watch route
edges by id; the SUMO route geometry turns that into the v2x package's plain
configuration when the episode starts. Every source signs with an Ed25519 key of
its own that nothing in the scenario determines (`cosim.v2x_keys`); the ego trusts the
legitimate ones, each only for its message kind and station ids. Spoofers sign with
keys nobody trusts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, ValidationInfo, field_validator

from controllers.params import Params
from v2x.bus import BusConfig
from v2x.channel import ChannelConfig
from v2x.security import VerifierConfig
from v2x.sources import VehicleReporterConfig, WeatherServiceConfig
from v2x.world_model import WorldModelConfig

NonNegative = Annotated[float, Field(ge=0)]


class RsuSpec(Params):
    """A roadside unit beside the route that measures the friction of the edges it watches."""

    name: str = Field(pattern=r"^[A-Za-z0-9_-]+$")
    station_id: Annotated[int, Field(ge=0, le=2**32 - 1)]
    at_s_m: float = Field(ge=0, description="its position along the ego's route")
    lateral_m: float = Field(8.0, description="its offset from the road centre line (> 0 left)")
    watches: tuple[str, ...] = Field(min_length=1, description="route edge ids it measures")
    range_m: float = Field(500.0, gt=0)
    rate_hz: float = Field(2.0, gt=0, le=100)
    mu_noise_sigma: float = Field(0.05, ge=0, le=1)
    warn_below_mu: float | None = Field(None, gt=0)
    validity_duration_s: float = Field(600.0, gt=0, description="DENM validity (ETSI's default: 600 s)")
    reports_mu: float | None = Field(None, ge=0, le=2, description="an insider: a unit with a valid key that "
                                     "reports this friction instead of what it measures (None: honest)")


class SpooferSpec(Params):
    """An attacker that broadcasts 'dry road' friction reports for a stretch of the route with an untrusted key."""

    name: str = Field("spoofer", pattern=r"^[A-Za-z0-9_-]+$")
    station_id: Annotated[int, Field(ge=0, le=2**32 - 1)] = 666
    s_range_m: tuple[float, float] = Field(description="the stretch of route it claims is dry")
    mu: float = Field(1.0, ge=0, le=2)
    rate_hz: float = Field(10.0, gt=0, le=100.0)  # a scenario's attacker, like every source, is rate-bounded
    active_s: tuple[NonNegative, NonNegative | None] = (0.0, None)  # when it transmits (episode time; None: to the end)


class V2XConfig(Params):
    enabled: bool = False
    preview_m: float = Field(150.0, gt=0, description="friction ahead counts within this distance")
    rsus: tuple[RsuSpec, ...] = ()
    vehicles: VehicleReporterConfig | None = VehicleReporterConfig()
    weather_service: WeatherServiceConfig | None = WeatherServiceConfig()
    weather_radius_m: float = Field(300.0, gt=0, description="the service reports the worst surface this far ahead")
    channel: ChannelConfig = ChannelConfig()
    spoofers: tuple[SpooferSpec, ...] = ()
    verifier: VerifierConfig = VerifierConfig()
    world_model: WorldModelConfig = WorldModelConfig()
    bus: BusConfig = BusConfig()
    keys: Path | None = Field(None, description="the run's key file (`cosim keys`); None: fresh keys from the OS "
                                                "for every run in this process; split mode across hosts needs one")

    @field_validator("keys")
    @classmethod
    def _beside_the_scenario(cls, path: Path | None, info: ValidationInfo) -> Path | None:
        base = (info.context or {}).get("base_dir")
        return path if path is None or path.is_absolute() or base is None else (Path(base) / path).resolve()
