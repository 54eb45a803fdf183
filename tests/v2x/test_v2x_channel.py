"""Channel statistics, seeding and outages."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from v2x.channel import (
    ChannelConfig,
    ChannelModel,
    LinkChannel,
    OutageWindow,
    link_generator,
    packet_delivery_ratio,
)
from v2x.errors import V2XError

N = 20_000


def delivered_share(link: LinkChannel, distance_m: float, n: int = N) -> float:
    return sum(link.decide(0.0, distance_m) is not None for _ in range(n)) / n


def test_pdr_curve_values():
    cfg = ChannelConfig.its_g5()
    assert packet_delivery_ratio(cfg.d50_m, cfg) == pytest.approx(0.5)
    assert packet_delivery_ratio(0.0, cfg) > 0.998
    assert packet_delivery_ratio(1000.0, cfg) < 1e-4
    assert packet_delivery_ratio(1e9, cfg) == 0.0 and packet_delivery_ratio(float("nan"), cfg) == 0.0
    pdr = [packet_delivery_ratio(d, cfg) for d in range(0, 1000, 50)]
    assert all(a >= b for a, b in zip(pdr, pdr[1:], strict=False))


def test_empirical_pdr_near_mid_far():
    cfg = ChannelConfig.its_g5()
    link = LinkChannel(cfg, link_generator(1, "rsu"))
    sd = (0.25 / N) ** 0.5
    assert delivered_share(link, 50.0) == pytest.approx(packet_delivery_ratio(50.0, cfg), abs=4 * sd)
    assert delivered_share(link, 400.0) == pytest.approx(0.5, abs=4 * sd)
    assert delivered_share(link, 900.0) < 0.001
    assert link.sent == 3 * N


def test_latency_distribution():
    cfg = ChannelConfig.its_g5()  # 1 ms + lognormal(median 2 ms, sigma 0.6)
    link = LinkChannel(cfg, link_generator(2, "veh"))
    lat_ms = np.array([d - 10.0 for d in (link.decide(10.0, 0.0) for _ in range(N)) if d is not None]) * 1e3
    assert len(lat_ms) > 0.99 * N
    assert lat_ms.min() >= cfg.latency_base_ms
    assert np.median(lat_ms) == pytest.approx(3.0, rel=0.03)
    assert np.std(np.log(lat_ms - 1.0)) == pytest.approx(0.6, rel=0.03)
    cv2x = LinkChannel(ChannelConfig.c_v2x(), link_generator(2, "veh"))
    lat2 = np.array([d for d in (cv2x.decide(0.0, 0.0) for _ in range(N)) if d is not None]) * 1e3
    assert lat2.min() >= 2.0 and lat2.max() <= 22.0 and lat2.mean() == pytest.approx(12.0, rel=0.02)
    expo = LinkChannel(ChannelConfig(latency_kind="exponential", latency_mean_ms=5.0), link_generator(3, "x"))
    lat3 = np.array([d for d in (expo.decide(0.0, 0.0) for _ in range(N)) if d is not None]) * 1e3
    assert lat3.mean() - 1.0 == pytest.approx(5.0, rel=0.03)


def test_seeded_reproducibility_and_link_independence():
    def decisions(seed: int, order: list[str]) -> dict[str, list[float | None]]:
        model = ChannelModel(ChannelConfig.its_g5(), seed)
        out: dict[str, list[float | None]] = {name: [] for name in order}
        for i in range(300):
            for name in order:
                out[name].append(model.decide(name, i * 0.05, 380.0))
        return out

    a = decisions(7, ["rsu1", "vehicles"])
    assert a == decisions(7, ["rsu1", "vehicles"])
    assert a == decisions(7, ["vehicles", "rsu1"])  # creation / call order does not matter
    assert a["rsu1"] != a["vehicles"]
    assert a != decisions(8, ["rsu1", "vehicles"])


def test_loss_parameters_do_not_shift_latency_draws():
    near = LinkChannel(ChannelConfig.its_g5(), link_generator(5, "l"))
    lossy = LinkChannel(ChannelConfig.its_g5(d50_m=50.0), link_generator(5, "l"))
    pairs = [(near.decide(0.0, 60.0), lossy.decide(0.0, 60.0)) for _ in range(2000)]
    both = [(a, b) for a, b in pairs if a is not None and b is not None]
    assert len(both) > 100 and all(a == b for a, b in both)


def test_outage_drops_everything_inside_and_nothing_else():
    cfg = ChannelConfig.its_g5(outages=(OutageWindow(t_start_s=2.0, t_end_s=3.0),))
    link = LinkChannel(cfg, link_generator(3, "rsu"))
    inside = [link.decide(2.0 + i * 1e-3, 0.0) for i in range(1000)]
    assert all(d is None for d in inside)
    outside = [link.decide(t, 0.0) for t in (1.999, 3.0, 3.5) for _ in range(300)]
    assert sum(d is None for d in outside) < 5  # PDR(0) = 0.9986


def test_regional_outage():
    tunnel = OutageWindow(t_start_s=0.0, t_end_s=100.0, center_xy_m=(500.0, 0.0), radius_m=100.0)
    link = LinkChannel(ChannelConfig.its_g5(outages=(tunnel,)), link_generator(3, "rsu"))
    assert all(link.decide(1.0, 0.0, rx_xy_m=(520.0, 0.0)) is None for _ in range(200))
    assert sum(link.decide(1.0, 0.0, rx_xy_m=(700.0, 0.0)) is None for _ in range(200)) < 3
    assert all(link.decide(1.0, 0.0) is None for _ in range(50))  # no receiver position: treated as global


def test_config_errors():
    with pytest.raises(ValidationError, match="t_end_s"):
        OutageWindow(t_start_s=3.0, t_end_s=2.0)
    with pytest.raises(ValidationError, match="together"):
        OutageWindow(t_start_s=0.0, t_end_s=2.0, radius_m=5.0)
    with pytest.raises(ValidationError):
        ChannelConfig(d50_m=-1.0)
    with pytest.raises(ValidationError):
        ChannelConfig(unknown=1.0)
    with pytest.raises(V2XError, match="seed"):
        ChannelModel(ChannelConfig(), -1)
