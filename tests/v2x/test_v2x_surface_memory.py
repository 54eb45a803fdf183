"""Friction knowledge that outlives a blackout, world-model side: reports tied to places, fading with age."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2x.messages import ActionId, CauseCode, FrictionReport, MessageKind, Position, RoadConditionWarning
from v2x.security import VerifiedMessage
from v2x.sources import RoadsideUnitConfig
from v2x.world_model import WorldModel, WorldModelConfig

BIN = 10.0


def s_of(x: float, y: float) -> float | None:
    return x if abs(y) < 10.0 and x >= 0.0 else None


def report(s: float, mu: float, t: float, sigma: float = 0.05, station: int = 1, sender: str = "vehicles"):
    return VerifiedMessage(sender, MessageKind.FRICTION, 0, t,
                           FrictionReport(station, t, Position(s, 0.0), "l", mu, sigma, s_m=s))


def denm(s: float, mu: float, t: float, length: float, validity: float = 600.0):
    payload = RoadConditionWarning(7, ActionId(7, 0), t, t, Position(s, 0.0), 500.0, validity, 500,
                                   CauseCode.ADVERSE_WEATHER_ADHESION, 0, mu, 0.9, event_length_m=length)
    return VerifiedMessage("rsu", MessageKind.DENM, 0, t, payload)


def test_validity_defaults_are_minutes():
    assert WorldModelConfig().friction_report_max_age_s == 600.0
    assert RoadsideUnitConfig.model_fields["validity_duration_s"].default == 600.0


@settings(max_examples=200, deadline=None)
@given(s_h=st.floats(100.0, 5000.0), mu=st.floats(0.0, 0.6), t0=st.floats(0.0, 100.0),
       back=st.floats(0.0, 150.0), wait=st.floats(0.0, 600.0), kind=st.sampled_from(["report", "denm"]))
def test_a_hazard_ahead_stays_ahead_until_passed_or_expired(s_h, mu, t0, back, wait, kind):
    """Reported at s_h, at t0: from any ego position up to it (within the preview), at any time within its
    validity, it is the friction ahead; once the ego has left its bin, or after the validity, it is gone."""
    wm = WorldModel(s_of, WorldModelConfig(bin_size_m=BIN))
    msg = report(s_h, mu, t0) if kind == "report" else denm(s_h, mu, t0, length=0.0)
    assert wm.ingest(msg, t0)
    now = t0 + wait
    ahead = wm.friction_ahead(s_h - back, 150.0, now)
    assert ahead is not None and ahead.mu == pytest.approx(mu) and ahead.age_s == pytest.approx(wait)
    bin_end = (math.floor(s_h / BIN) + 1) * BIN
    assert wm.friction_ahead(bin_end + 1e-6, 150.0, now) is None  # passed
    assert wm.friction_ahead(s_h - back, 150.0, t0 + 600.0 + 1e-3) is None  # expired


@settings(max_examples=200, deadline=None)
@given(sigma=st.floats(0.01, 0.5), a1=st.floats(0.0, 600.0), a2=st.floats(0.0, 600.0))
def test_confidence_decays_with_age(sigma, a1, a2):
    wm = WorldModel(s_of)
    wm.ingest(report(200.0, 0.2, 0.0, sigma), 0.0)
    young, old = sorted((a1, a2))
    c_young = wm.friction_ahead(150.0, 100.0, young).confidence
    c_old = wm.friction_ahead(150.0, 100.0, old).confidence
    assert c_old <= c_young
    q = wm.config.mu_drift_per_sqrt_s
    assert wm.friction_ahead(150.0, 100.0, old).sigma == pytest.approx(math.sqrt(sigma**2 + q**2 * old))


@settings(max_examples=100, deadline=None)
@given(old_mu=st.floats(0.05, 0.5), new_mu=st.floats(0.6, 1.1), dt=st.floats(30.0, 500.0))
def test_a_newer_report_of_another_observer_outweighs_an_older_one(old_mu, new_mu, dt):
    wm = WorldModel(s_of)
    wm.ingest(report(200.0, old_mu, 0.0, station=1), 0.0)
    wm.ingest(report(200.0, new_mu, dt, station=2), dt)
    fused = wm.friction_ahead(150.0, 100.0, dt).mu
    assert abs(fused - new_mu) < abs(fused - old_mu)


def test_a_denm_event_stays_on_its_stretch_while_the_ego_drives_through_it():
    wm = WorldModel(s_of, WorldModelConfig(bin_size_m=BIN))
    wm.ingest(denm(700.0, 0.15, 10.0, length=250.0), 10.0)  # a 250 m icy stretch, reported once
    for k, s_ego in enumerate(range(560, 950, 15)):  # the ego at 15 m/s, every second, no message
        est = wm.friction_ahead(float(s_ego), 150.0, 11.0 + k)
        assert est is not None and est.mu == pytest.approx(0.15), s_ego
    assert wm.friction_ahead(951.0, 150.0, 40.0) is None  # past the stretch


def test_last_heard_is_the_newest_accepted_message():
    wm = WorldModel(s_of)
    assert wm.last_heard_s is None
    wm.ingest(report(100.0, 0.5, 3.0), 3.0)
    wm.ingest(report(100.0, 0.5, 1.0, station=2), 2.0)
    assert wm.last_heard_s == 3.0
