"""Curvature of a route polyline: a smoothing spline for any polyline, the windowed heading fit for dense ones.

Real nets (imported from OpenStreetMap by netconvert) have a vertex every
10–30 m on a bend and centimetre noise on every vertex. The chord headings of
such a polyline are a staircase, and any local fit over a window shorter than
the vertex spacing turns it into a row of spikes. Here the route polyline is
replaced by the *smoothing spline* through its vertices:

    r(u) = (x(u), y(u)) minimises  Σ_i |r(u_i) − p_i|²  +  λ ∫ |r''(u)|² du,

u the chord-length parameter of the vertices p_i. It is the path of least
bending energy that stays near the vertices (cubic between vertices, C²), so a
long straight chord stays straight and a bend is followed as a bend, whatever
the vertex spacing. λ is set by the discrepancy principle: the largest λ whose
RMS distance from the vertices is ``tolerance_m``, found by bisection on log λ.
The tolerance is the positional noise the vertices are believed to carry
(default 2 cm: OpenStreetMap coordinates and netconvert's 1 cm rounding).
Curvature and heading follow from the spline's derivatives,

    κ(u) = (x' y'' − y' x'') / (x'² + y'²)^{3/2},    ψ(u) = atan2(y', x'),

which do not depend on the parametrisation; the route is then resampled on the
spline (≈ ``resample_m`` apart) and its arc length measured along it.

The spline is natural (r'' = 0 at both ends), so κ → 0 at the ends of the
route: a route that starts or ends inside a curve reads too little curvature
over roughly its first and last vertex spacings. On polylines with much less
noise than the tolerance the fit is a little too smooth (the default 2 cm
flattens the R = 150 m arc of the dense ``s_curve`` by 2.2 %; 5 mm: < 2 %).

On our generated nets (a vertex every metre, 0.1 mm precision) the windowed
heading fit (``cosim.sumo.geometry``) is exact to < 1 %; ``method: auto`` keeps
it where the polyline is dense: every vertex at which the polyline turns has
both of its chords no longer than ``dense_spacing_m``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_smoothing_spline

_TURN_RAD = 1e-3  # a vertex turns the polyline if its chords differ in heading by more than this
_BISECTIONS = 30


@dataclass(frozen=True)
class SplinePath:
    """The smoothing spline of a polyline, resampled.

    Attributes
    ----------
    points_m : ndarray, shape (m, 2)
        Points on the spline (m), about ``resample_m`` apart, through u = 0 and u = u_end.
    s_m : ndarray, shape (m,)
        Arc length along the resampled spline at ``points_m`` (m).
    u_m : ndarray, shape (m,)
        Chord-length parameter of the input polyline at ``points_m`` (m).
    rms_residual_m : float
        RMS distance of the spline from the input vertices (m).
    """

    points_m: np.ndarray
    s_m: np.ndarray
    u_m: np.ndarray
    rms_residual_m: float
    _sx: object
    _sy: object

    def kappa_heading(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """κ (1/m, > 0 turning left) and ψ (rad, unwrapped) at arc lengths ``s_m`` along the spline."""
        u = np.interp(s_m, self.s_m, self.u_m)
        x1, y1 = self._sx(u, 1), self._sy(u, 1)
        x2, y2 = self._sx(u, 2), self._sy(u, 2)
        speed2 = np.maximum(x1 * x1 + y1 * y1, 1e-12)
        kappa = (x1 * y2 - y1 * x2) / speed2**1.5
        heading = np.unwrap(np.arctan2(y1, x1))
        return kappa, heading


def chord_parameter(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length u_i of the vertices (m), u_0 = 0."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def is_dense(points: np.ndarray, dense_spacing_m: float) -> bool:
    """Whether every vertex at which the polyline turns has both chords ≤ ``dense_spacing_m``."""
    d = np.diff(points, axis=0)
    if d.shape[0] < 2:
        return True
    seg = np.hypot(d[:, 0], d[:, 1])
    theta = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(theta)))) > _TURN_RAD
    long_chord = np.maximum(seg[:-1], seg[1:]) > dense_spacing_m
    return not bool(np.any(turn & long_chord))


def smoothing_spline(points: np.ndarray, tolerance_m: float, resample_m: float = 1.0) -> SplinePath:
    """Fit the smoothing spline of ``points`` with RMS residual ``tolerance_m`` (see the module docstring).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Polyline vertices (m), consecutive duplicates removed, n ≥ 2.
    tolerance_m : float
        Target RMS distance of the spline from the vertices (m); 0 interpolates.
    resample_m : float
        Spacing of the resampled points along the chord parameter (m).
    """
    u = chord_parameter(points)
    if points.shape[0] < 5:  # too few vertices for a cubic smoothing spline: a cubic through them is exact
        points = _refine(points, u)
        u = chord_parameter(points)

    def fit(lam: float):
        return make_smoothing_spline(u, points[:, 0], lam=lam), make_smoothing_spline(u, points[:, 1], lam=lam)

    def rms(sx, sy) -> float:
        return float(np.sqrt(np.mean((sx(u) - points[:, 0]) ** 2 + (sy(u) - points[:, 1]) ** 2)))

    # λ scales with u³ (curvature energy); bracket it over many decades around the route's scale
    lo, hi = -12.0, 3.0 * np.log10(max(u[-1], 1.0)) + 2.0
    sx, sy = fit(10.0**lo)
    if tolerance_m > 0.0 and rms(sx, sy) < tolerance_m:
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            cx, cy = fit(10.0**mid)
            if rms(cx, cy) <= tolerance_m:
                lo, sx, sy = mid, cx, cy
            else:
                hi = mid
    n = max(int(np.ceil(u[-1] / resample_m)), 1)
    uu = np.unique(np.concatenate([np.linspace(0.0, u[-1], n + 1), u]))
    pts = np.column_stack([sx(uu), sy(uu)])
    s = chord_parameter(pts)
    return SplinePath(pts, s, uu, rms(sx, sy), sx, sy)


def _refine(points: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Add chord midpoints until there are at least five vertices (a short polyline: chords are the road)."""
    while points.shape[0] < 5:
        mid = 0.5 * (points[:-1] + points[1:])
        out = np.empty((2 * points.shape[0] - 1, 2))
        out[0::2], out[1::2] = points, mid
        points = out
    return points
