"""Curvature of the route polyline against the generator's analytic profile."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.sumo.bridge import SumoBridge
from cosim.sumo.geometry import build_route_geometry
from tests.sumo.sumo_helpers import profile, road

MARGIN_M = 5.0  # beyond the ±3 m fit window: transitions are smeared by about that much


@pytest.fixture(scope="module", params=["wet_curve", "s_curve", "straight"])
def net(request):
    with SumoBridge(road(request.param), 0.05, 0) as bridge:
        return request.param, bridge.route


def _pieces(name, kind):
    for p in profile(name)["pieces"]:
        if p["kind"] == kind and p["s1_m"] - p["s0_m"] > 2 * MARGIN_M:
            yield p, np.linspace(p["s0_m"] + MARGIN_M, p["s1_m"] - MARGIN_M, 400)


def test_curvature_on_arcs_within_2_percent(net):
    name, route = net
    for p, s in _pieces(name, "arc"):
        rel = np.abs(route.kappa_at(s) / p["kappa0_per_m"] - 1.0)
        assert rel.max() < 0.02, (name, p)


def test_curvature_on_straights_is_zero(net):
    name, route = net
    for _, s in _pieces(name, "straight"):
        assert np.abs(route.kappa_at(s)).max() < 1e-4


def test_curvature_on_clothoids_is_linear(net):
    name, route = net
    for p, s in _pieces(name, "clothoid"):
        frac = (s - p["s0_m"]) / (p["s1_m"] - p["s0_m"])
        exact = p["kappa0_per_m"] + frac * (p["kappa1_per_m"] - p["kappa0_per_m"])
        scale = max(abs(p["kappa0_per_m"]), abs(p["kappa1_per_m"]))
        assert np.abs(route.kappa_at(s) - exact).max() < 0.03 * scale


def test_preview_matches_pointwise_lookup(net):
    _, route = net
    ks = route.preview(300.0, 15, 0.75)
    assert ks.shape == (15,)
    np.testing.assert_allclose(ks, [route.kappa_at(300.0 + 0.75 * k) for k in range(15)], atol=1e-12)


def test_offset_point_projects_back(net):
    _, route = net
    for s in (50.0, 410.0, 700.0, 900.0):
        x, y = route.offset_point(s, 0.8)
        s_back, e_y = route.project(x, y)
        assert s_back == pytest.approx(s, abs=0.01) and e_y == pytest.approx(0.8, abs=1e-3)
        assert route.project(x, y, s_hint_m=s) == pytest.approx((s_back, e_y))


def test_projection_on_many_segments_gives_the_bits_of_the_plain_numpy_formula(net):
    """`_project_many` precomputes each segment's terms; elementwise, so the floats are those of computing them
    per call (the formula below, as it was written before)."""
    _, route = net
    rng = np.random.default_rng(3)
    n = len(route.points_m) - 1
    for _ in range(300):
        idx = np.sort(rng.choice(n, size=min(n, int(rng.integers(9, 40))), replace=False))
        x, y = (route.points_m[int(rng.integers(0, n + 1))] + rng.normal(0.0, 4.0, 2)).tolist()
        p0, d = route.points_m[idx], route.points_m[idx + 1] - route.points_m[idx]
        seg_len2 = np.einsum("ij,ij->i", d, d)
        q = np.array([x, y])
        rel = q - p0
        t = np.clip(np.einsum("ij,ij->i", rel, d) / np.where(seg_len2 > 0, seg_len2, 1.0), 0.0, 1.0)
        dist2 = np.einsum("ij,ij->i", q - (p0 + t[:, None] * d), q - (p0 + t[:, None] * d))
        j = int(np.argmin(dist2))
        want = (float(route.s_m[idx[j]] + t[j] * np.sqrt(seg_len2[j])),
                float(np.copysign(np.sqrt(dist2[j]), d[j, 0] * rel[j, 1] - d[j, 1] * rel[j, 0])))
        assert np.array(route._project_many(idx, x, y)).tobytes() == np.array(want).tobytes()


def test_lane_lookup_and_lane_positions(net):
    _, route = net
    for span in route.lanes:
        if span.s1_m > span.s0_m:
            mid = 0.5 * (span.s0_m + span.s1_m)
            assert route.lane_at(mid) == span
            assert route.s_of(span.lane_id, 0.5 * span.sumo_length_m) == pytest.approx(mid)
    assert route.s_of("no_such_lane", 1.0) is None


def test_circle_is_exact_without_sumo():
    r = 50.0
    phi = np.linspace(0.0, np.pi / 2, 80)
    shape = list(zip(r * np.sin(phi), r * (1 - np.cos(phi)), strict=True))
    route = build_route_geometry([("c_0", "c", shape, 0.0)])
    s = np.linspace(5.0, route.length_m - 5.0, 50)
    np.testing.assert_allclose(route.kappa_at(s), 1.0 / r, rtol=1e-3)


def test_degenerate_shape_raises():
    with pytest.raises(CosimError):
        build_route_geometry([("a_0", "a", [(0.0, 0.0), (0.0, 0.0)], 0.1)])
