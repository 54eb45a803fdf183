"""Misbehaviour detection: a source with a valid key that reports false friction.

Signatures prove who spoke, not that it told the truth: an insider (a compromised roadside
unit, say) signs its lies with a key the ego trusts. Its reports are checked against what the
other sources say about the same place at about the same time. For a friction report of
sender S, in each route bin it covers the peers are the fresh observations of *other* senders
in that bin made within ``peer_window_s`` of it. In a bin with at least ``min_peer_reports``
of them, their inverse-variance mean mu_p (sigma_p) is compared with the report's mu (sigma):

    disagreement  <=>  |mu - mu_p| > tolerance + 2 sqrt(sigma^2 + sigma_p^2)

The report disagrees if more of its judged bins disagree than agree. Each disagreeing report
adds one to S's score, each agreeing one takes one back (never below 0);
at ``strikes`` the sender is distrusted: its observations leave the world model and nothing
it sends is used again in the episode (counted). A liar that outnumbers the honest sources
in a place is not caught by this rule: it needs independent witnesses.

The ego is one (``own``): where it drives, its own dynamics bound the friction under it
(``controllers.friction_evidence``: holding a lateral acceleration a with a nominal model
residual evidences mu >= a/g; a large residual at a, the brush tyre's loss of stiffness near
saturation, evidences mu <= a / (phi*(a) g)). Each fresh report of the bin the ego is in, made
within ``peer_window_s``, is judged once against that interval [mu_low, mu_high]:

    contradiction  <=>  mu + tolerance + 2 sigma < mu_low   or   mu - tolerance - 2 sigma > mu_high

and scores like a peer verdict (+1 contradicting, -1 inside). No peers are needed, so a liar
that is the only voice about a place is caught once the ego is there, not before.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from pydantic import Field

from v2x.params import Params


class OwnEvidenceConfig(Params):
    """The ego's own friction evidence (``controllers.friction_evidence``) as a witness."""

    enabled: bool = True
    nominal_ratio: float = Field(
        1.0, gt=0.0, description="windowed NIS / chi^2 level at or below which the residual is nominal")
    mismatch_ratio: float = Field(4.0, gt=0.0, description="ratio at or above which the residual is a large mismatch")
    transient_margin: float = Field(
        2.0, ge=1.0,
        description="factor by which transients may inflate the steady-curve ratio (phi* is taken at mismatch/margin)")
    min_lateral_accel_mps2: float = Field(
        0.5, gt=0.0, description="lateral acceleration below which the evidence is weak")


class MisbehaviourConfig(Params):
    enabled: bool = True
    min_peer_reports: int = Field(2, ge=1, description="reports of other senders in a bin needed to judge there")
    peer_window_s: float = Field(30.0, gt=0.0, description="peers made within this time of the report")
    tolerance: float = Field(0.3, gt=0.0, description="friction gap beyond the 2-sigma band that is a disagreement")
    strikes: int = Field(3, ge=1, description="net disagreements before a sender is distrusted")
    own: OwnEvidenceConfig = OwnEvidenceConfig()


class MisbehaviourDetector:
    """Scores senders by how their friction reports agree with the other senders' in the same place."""

    def __init__(self, config: MisbehaviourConfig) -> None:
        self.config = config
        self._score: dict[str, int] = {}
        self.distrusted: set[str] = set()
        self.judged = self.disagreements = 0
        self.own_judged = self.own_contradictions = 0

    def judge(self, sender: str, mu: float, sigma: float, time_s: float,
              bins: Iterable[Iterable[tuple[str, float, float, float]]], sigma_floor: float) -> None:
        """Score one report against the peers (sender, mu, sigma, time_s) of each bin it covers."""
        cfg = self.config
        if not cfg.enabled:
            return
        verdicts = []
        for peers in bins:
            others = [(m, s) for name, m, s, t in peers if name != sender and abs(t - time_s) <= cfg.peer_window_s]
            if len(others) < cfg.min_peer_reports:
                continue
            weights = [1.0 / max(s, sigma_floor) ** 2 for _, s in others]
            total = sum(weights)
            mu_p = sum(w * m for w, (m, _) in zip(weights, others, strict=True)) / total
            bound = cfg.tolerance + 2.0 * math.sqrt(max(sigma, sigma_floor) ** 2 + 1.0 / total)
            verdicts.append(abs(mu - mu_p) > bound)
        if not verdicts:
            return
        self.judged += 1
        disagree = sum(verdicts) > len(verdicts) - sum(verdicts)
        self.disagreements += disagree
        self._score_one(sender, disagree)

    def judge_own(self, sender: str, mu: float, sigma: float, mu_low: float, mu_high: float,
                  sigma_floor: float) -> bool:
        """Score one report against the ego's own evidence mu in [mu_low, mu_high]; True if it contradicts."""
        if not (self.config.enabled and self.config.own.enabled):
            return False
        band = self.config.tolerance + 2.0 * max(sigma, sigma_floor)
        contradicts = mu + band < mu_low or mu - band > mu_high
        self.own_judged += 1
        self.own_contradictions += contradicts
        self._score_one(sender, contradicts)
        return contradicts

    def _score_one(self, sender: str, disagree: bool) -> None:
        cfg = self.config
        score = max(self._score.get(sender, 0) + (1 if disagree else -1), 0)
        self._score[sender] = score
        if score >= cfg.strikes:
            self.distrusted.add(sender)
