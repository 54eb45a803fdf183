"""The publisher side over a real embedded Zenoh bus: what the channel loses is never signed, and nothing shows it."""

from __future__ import annotations

from v2x.bus import BusConfig
from v2x.channel import ChannelConfig, ChannelModel
from v2x.messages import FrictionReport, MessageKind, Position, SignedMessage, decode, encode
from v2x.pipeline import PublisherSide
from v2x.security import Signer
from v2x.sessions import EmbeddedBus
from v2x.sources import Outgoing


def _report(k: int) -> FrictionReport:
    return FrictionReport(station_id=7, generation_time_s=0.05 * k, position=Position(x_m=10.0 + k, y_m=0.0),
                          lane_id="e_0", mu=0.5, mu_sigma=0.05)


def test_a_lost_message_spends_its_number_unsigned_and_delivered_bytes_are_those_of_signing_everything():
    steps, sent = 60, {}
    with EmbeddedBus(BusConfig(run_id="lossy"), {"car": MessageKind.FRICTION}, one_thread=True) as bus:
        side = PublisherSide({"car": Signer.from_seed("car", "pipeline")},
                             ChannelModel(ChannelConfig(pdr_max=0.5), seed=4), bus.publisher)
        delivered, lost = [], 0
        for k in range(steps):
            t = 0.05 * k
            report = side.step(k, t, [Outgoing("car", MessageKind.FRICTION, _report(k), (0.0, 0.0))], (0.0, 0.0))
            lost += report.lost_in_channel
            bus.subscriber.wait_step(k)
            delivered += [d.data for d in bus.subscriber.release(t + 1.0)]
    assert 10 < lost < 50 and len(delivered) == steps - lost  # the channel did lose some, the rest arrived
    # a signer that signs every message, lost or not: the k-th message is its number k
    everything = Signer.from_seed("car", "pipeline")
    for k in range(steps):
        sent[k] = everything.sign(MessageKind.FRICTION, encode(_report(k)), 0.05 * k)
    seqs = [decode(data, SignedMessage).seq for data in delivered]
    assert len(set(seqs)) == len(seqs) and max(seqs) < steps
    assert len(set(range(steps)) - set(seqs)) == lost  # every lost message spent its number
    assert all(data == sent[seq] for data, seq in zip(delivered, seqs, strict=True))  # byte for byte
