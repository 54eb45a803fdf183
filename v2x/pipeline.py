"""Per-step glue of the V2X chain, for the episode loop and the split demo.

Publisher side, step k at time t (:class:`PublisherSide`):
sources' :class:`~v2x.sources.Outgoing` -> channel (loss, latency) -> sign -> bus -> end marker (a message
the channel loses spends its sequence number unsigned: nobody receives its bytes).
Ego side (:class:`EgoSide`): wait for step k -> release what is due at ``now_s`` -> verify ->
world model. Both take and return plain data; the Zenoh objects stay inside :mod:`v2x.bus`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import msgspec

from v2x.bus import BusPublisher, BusSubscriber
from v2x.channel import ChannelModel
from v2x.errors import V2XError
from v2x.lockstep import Delivery
from v2x.messages import encode
from v2x.security import Signer, VerifiedMessage, Verifier
from v2x.sources import Outgoing
from v2x.world_model import WorldModel


class SendReport(msgspec.Struct, frozen=True):
    """What happened to one step's outgoing messages."""

    step: int
    offered: int
    lost_in_channel: int
    dropped_by_bus: int
    published: dict[str, int]


class PublisherSide:
    """Signs, runs the channel model and publishes one step's messages.

    Parameters
    ----------
    signers
        One :class:`~v2x.security.Signer` per source name.
    channel
        Channel model; the link name is the source name.
    bus
        The bus publisher (declared with the same source names).
    """

    def __init__(self, signers: Mapping[str, Signer], channel: ChannelModel, bus: BusPublisher) -> None:
        self.signers = dict(signers)
        self.channel = channel
        self.bus = bus

    def step(
        self, step: int, t_s: float, outgoing: Sequence[Outgoing], rx_xy_m: tuple[float, float] | None
    ) -> SendReport:
        """Send ``outgoing`` at time ``t_s`` towards a receiver at ``rx_xy_m`` and end step ``step``.

        The channel distance is between ``Outgoing.tx_xy_m`` and ``rx_xy_m`` (0 when either is ``None``).
        """
        lost = dropped = 0
        for item in outgoing:
            signer = self.signers.get(item.source)
            if signer is None:
                raise V2XError(f"no signer for source {item.source!r}; signers: {sorted(self.signers)}")
            if not self.bus.has_room(item.source):  # over the per-step bound: dropped before signing it
                self.bus.dropped[item.source] += 1
                dropped += 1
                continue
            distance_m = 0.0
            if item.tx_xy_m is not None and rx_xy_m is not None:
                distance_m = math.hypot(item.tx_xy_m[0] - rx_xy_m[0], item.tx_xy_m[1] - rx_xy_m[1])
            delivery_s = self.channel.decide(item.source, t_s, distance_m, rx_xy_m)
            if delivery_s is None:  # lost messages never reach the bus: their number is spent, no signature made
                signer.skip()
                lost += 1
                continue
            data = signer.sign(item.kind, encode(item.payload), t_s)
            if not self.bus.publish(item.source, delivery_s, data):
                dropped += 1
        published = self.bus.end_step(step)
        return SendReport(step, len(outgoing), lost, dropped, published)


class ReceiveReport(msgspec.Struct, frozen=True):
    """What the ego side got at one step."""

    step: int
    deliveries: tuple[Delivery, ...]
    accepted: tuple[VerifiedMessage, ...]


class EgoSide:
    """Drains the bus for one step, verifies the due messages and folds them into the world model."""

    def __init__(self, bus: BusSubscriber, verifier: Verifier, world: WorldModel) -> None:
        self.bus = bus
        self.verifier = verifier
        self.world = world

    def step(self, step: int, now_s: float) -> ReceiveReport:
        """Wait for ``step`` (lockstep barrier), then process every message due by ``now_s``."""
        self.bus.wait_step(step)
        deliveries = self.bus.release(now_s)
        accepted = []
        for delivery in deliveries:
            message = self.verifier.verify(delivery.data, now_s)
            if message is not None:
                self.world.ingest(message, now_s)
                accepted.append(message)
        return ReceiveReport(step, tuple(deliveries), tuple(accepted))
