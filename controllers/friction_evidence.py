"""The ego's own friction evidence: what its dynamics on the stretch it drives say about mu.

The model-residual monitor (`controllers.schedulers.residual.KalmanResidual`, a Kalman filter on the
nominal linear model, windowed NIS over W steps divided by its chi^2(4W, confidence) level = the
ratio r) measures model mismatch, not friction. On a curve the mismatch has one known source, the
brush tyre (`controllers.tyre`): an axle carrying F_req = m a l / L (a = v_x^2 |kappa|, l the other
axle's lever) at utilisation phi = F_req / (mu F_z) gives the true force F_req where the nominal
linear tyre gives C alpha_ss = 3 mu F_z (1 - (1 - phi)^(1/3)), a force error

    dF = F_req h(phi),   h(phi) = 3 (1 - (1 - phi)^(1/3)) / phi - 1   (h ~ phi/3 small, h(1) = 2),

the same loss of stiffness that makes C_tan = C (1 - phi)^(2/3). In steady cornering, with a
measurement noise far below the process noise (the filter's state is the measured one), the
innovation is that force error over one step, nu = dt (0, 0, (dF_f + dF_r)/m, (l_f dF_f - l_r dF_r)/I_z),
and the steady ratio is

    r_ss(a, mu) = W nu' S_inf^-1 nu / chi2_level,

monotone decreasing in mu at a given a (measured against the traces: the damp first curve of
s_curve, a = 2.81 m/s^2, mu 0.8, phi 0.36, predicts r 2.45; the trace's g_residual says 2.43).
Two rules turn the ego's window (lateral accelerations a_min..a_max over the window, ratio r) into
an interval [mu_low, mu_high] the friction under the ego must lie in:

* nominal residual (r <= ``nominal_ratio``) while holding a_min >= ``min_lateral_accel_mps2``:
  the tyres carry a_min without saturating, so mu >= mu_low = a_min / g;
* large mismatch (r >= ``mismatch_ratio``) at a_max >= ``min_lateral_accel_mps2``: the tyre's loss
  of stiffness explains it only at a utilisation of at least phi*(a), the one where
  r_ss reaches ``mismatch_ratio / transient_margin`` (transients at curve entry and noise may add to
  the steady NIS up to that factor), so mu <= mu_high = a_max / (phi*(a_max) g).

Weak evidence gives no claim: on a straight (a ~ 0) or between the two ratios, or when no
utilisation below 1 can explain the mismatch (then it is not the tyre's). Assumptions, stated:
the nominal model's small-slip stiffness is the plant's (a scenario that scales the plant's
stiffness, paper case_d, breaks the mu_high rule; no bundled V2X scenario does), the ego runs at
the model's constant v_x, and its lateral acceleration is the curve's (e_y, e_psi small).
"""

from __future__ import annotations

import math
from collections import deque

import msgspec
import numpy as np

from controllers.schedulers.residual import KalmanResidual, ResidualSignal
from controllers.tyre import GRAVITY_MPS2
from controllers.vehicle import VehicleParams, discrete_model


class FrictionEvidence(msgspec.Struct, frozen=True):
    """Friction under the ego must lie in [mu_low, mu_high] (0 / inf where that side says nothing)."""

    mu_low: float
    mu_high: float


class OwnFrictionEvidence:
    """A Kalman residual of its own on the nominal model, turned into friction evidence each step."""

    def __init__(self, params: VehicleParams, *, nominal_ratio: float = 1.0, mismatch_ratio: float = 4.0,
                 transient_margin: float = 2.0, min_lateral_accel_mps2: float = 0.5,
                 residual: ResidualSignal = ResidualSignal()) -> None:
        self.params = params
        self.nominal_ratio, self.mismatch_ratio = nominal_ratio, mismatch_ratio
        self.transient_margin, self.min_accel = transient_margin, min_lateral_accel_mps2
        self.monitor = KalmanResidual(discrete_model(params), residual)
        self._s_inv = self.monitor._gains[-1][0]  # the steady-state innovation precision
        self._accel: deque[float] = deque(maxlen=residual.window_steps)
        self._ceilings: dict[float, float] = {}  # mu_high by lateral acceleration (bisection once per value)

    def reset(self) -> None:
        self.monitor.reset()
        self._accel.clear()

    def share(self, monitor: KalmanResidual) -> bool:
        """Read ``monitor`` (another reader's filter, e.g. the scheduler's `residual` signal) instead of a
        filter of its own, if it is the one this evidence would build; True if it now does.

        Both readers then fold each step in once (`KalmanResidual.update_at`): the same ratios, one
        filter update per step instead of two. Whoever owns ``monitor`` resets it.
        """
        if monitor is self.monitor or not monitor.serves(self.monitor.model, self.monitor.params):
            return monitor is self.monitor
        self.monitor = monitor
        return True

    def steady_ratio(self, accel_mps2: float, mu: float) -> float:
        """r_ss(a, mu): the windowed NIS ratio the brush tyre's force error alone gives in a steady curve."""
        p, g = self.params, GRAVITY_MPS2
        wheelbase = p.lf_m + p.lr_m
        errors = []
        for lever, load_lever in ((p.lr_m, p.lr_m), (p.lf_m, p.lf_m)):
            force = p.mass_kg * accel_mps2 * lever / wheelbase
            phi = force / (mu * p.mass_kg * g * load_lever / wheelbase)
            if phi >= 1.0:
                return math.inf
            errors.append(0.0 if phi == 0.0 else force * (3.0 * (1.0 - (1.0 - phi) ** (1.0 / 3.0)) / phi - 1.0))
        d_f, d_r = errors
        nu = p.dt_s * np.array([0.0, 0.0, (d_f + d_r) / p.mass_kg, (p.lf_m * d_f - p.lr_m * d_r) / p.yaw_inertia_kgm2])
        return self.monitor.params.window_steps * float(np.dot(np.dot(nu, self._s_inv), nu)) / self.monitor.level

    def mu_high(self, accel_mps2: float) -> float:
        """a / (phi*(a) g): the highest friction whose steady ratio at a still reaches the mismatch level / margin."""
        target = self.mismatch_ratio / self.transient_margin
        lo = accel_mps2 / GRAVITY_MPS2  # phi -> 1: r_ss -> its largest value
        if self.steady_ratio(accel_mps2, lo * (1.0 + 1e-9)) < target:
            return math.inf  # the tyre cannot explain the mismatch: no claim
        hi = max(2.0 * lo, 1e-3)
        while self.steady_ratio(accel_mps2, hi) >= target:
            hi *= 2.0
        for _ in range(50):  # r_ss decreases in mu: bisection
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.steady_ratio(accel_mps2, mid) >= target else (lo, mid)
        return hi

    def judge_window(self, ratio: float, accel_min: float, accel_max: float) -> FrictionEvidence | None:
        """The rule on one window: the interval it evidences, None when the evidence is weak."""
        if ratio <= self.nominal_ratio and accel_min >= self.min_accel:
            return FrictionEvidence(accel_min / GRAVITY_MPS2, math.inf)
        if ratio >= self.mismatch_ratio and accel_max >= self.min_accel:
            a_q = math.ceil(accel_max * 1000.0) / 1000.0  # up to 1 mm/s^2: mu_high grows with a, so no lower
            high = self._ceilings.get(a_q)
            if high is None:
                high = self._ceilings[a_q] = self.mu_high(a_q)
            return None if math.isinf(high) else FrictionEvidence(0.0, high)
        return None

    def update(self, t_s: float, x: np.ndarray, delta_prev_rad: float,
               kappa_prev: float) -> FrictionEvidence | None:
        """Fold in the state measured at ``t_s``; the evidence of the last full window (None while it fills or
        is weak)."""
        ratio = self.monitor.update_at(t_s, x, delta_prev_rad, kappa_prev)
        self._accel.append(self.params.vx_mps**2 * abs(kappa_prev))
        if len(self._accel) < self._accel.maxlen or ratio == 0.0:
            return None
        return self.judge_window(ratio, min(self._accel), max(self._accel))
