"""
Run-time immersion of an axial crossing: the wetted fraction of a pose, and C¹ tables in s.

Wetted fraction (doc/exit.md §1). The family (:mod:`..modal.family`) is computed for a crossing
along the axis, tail wetted, waterline at x_tail + s L. At run time the body axis is the
segment from the tail point ``p + R (x_tail, 0, 0)`` to the nose point; with z_t, z_n their
heights above the free surface ``z_s``,

    s_raw = (z_s − z_t) / (z_n − z_t),      s = clip(s_raw, 0, 1),

the fraction of the axis below the surface, for any pitch. The waterline
station is x_w = x_tail + s L; :attr:`Immersion.gradient` is the body-frame gradient of the
cut fraction (z_s − z_t)/(z_n − z_t) at x_w, ṡ = gradient · ν wherever 0 < s < 1 (it is
also given, as the one-sided rate, at a clamped s, for a step that crosses the clamp; 0 for
a horizontal axis and for a nose-first crossing). For an axis at elevation α to the surface
the true waterplane is oblique: the hull surface at radius r crosses it within ±r cot α of
x_w, so the perpendicular cut the family assumes misplaces the wetted boundary by at most
``r_max cot α``. That band, as a
fraction of L, is reported (:attr:`Immersion.oblique_band`): the approximation is exact for a
vertical crossing and its error is stated, never hidden, for a shallow one. A nose-first
crossing (z_n < z_t while the surface cuts the axis) wets the nose, which a tail-wetted
family does not hold; it is flagged (``nose_first``) and the tail-wetted data of the same
wetted length are used.

Tables in s. :class:`PchipTable` interpolates every entry of a per-fraction array with a
monotone piecewise cubic Hermite (Fritsch–Carlson / PCHIP) interpolant: C¹ in s, exact at
the stored fractions, and without overshoot (each entry stays within the range of its two
neighbouring samples), so an added-mass entry never changes sign between samples and
M + A(s) stays positive definite when the samples are. A cubic spline is C² but overshoots at
the surge step near s = 0 (the tail disk's added mass, README); linear interpolation
(``Family.at``) is only C⁰, so its dA/ds jumps at every sample and the Lagrange force
½ vᵀ(∂A/∂s)v with it.
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator


class PchipTable:
    """
    C¹ monotone interpolation of ``values`` (n_s, ...) over the increasing ``fractions``.

    :meth:`eval` returns the value and its derivative d/ds at one s, clamped to the range
    (the derivative is that of the clamped value: 0 outside).
    """

    def __init__(self, fractions, values) -> None:
        s = np.asarray(fractions, dtype=float)
        v = np.asarray(values, dtype=float)
        self.shape = v.shape[1:]
        flat = v.reshape(s.size, -1)
        pp = PchipInterpolator(s, flat, axis=0, extrapolate=False)
        # PPoly coefficients c[m, i, j]: value = Σ_m c[m] (s − s_i)^(3 − m)
        self._c = np.ascontiguousarray(pp.c)
        self._s = s
        # per segment, the four coefficients as rows (n_s − 1, 4, N): one small product per
        # evaluation, (h³, h², h, 1) @ c_i, instead of a Horner sweep of array operations
        self._seg = np.ascontiguousarray(np.moveaxis(self._c, 0, 1))
        self._lo, self._hi = float(s[0]), float(s[-1])
        self._knots = s.tolist()

    def _segment(self, s: float) -> tuple[int, float]:
        k = self._knots
        i = min(max(bisect_right(k, s) - 1, 0), len(k) - 2)
        return i, s - k[i]

    def value(self, s: float) -> np.ndarray:
        """Return the interpolated entries, flat (N,), at ``s`` clamped to the table's range."""
        s = min(max(float(s), self._lo), self._hi)
        i, h = self._segment(s)
        return np.array([h * h * h, h * h, h, 1.0]) @ self._seg[i]

    def derivative(self, s: float) -> np.ndarray:
        """Return the flat d value / ds (N,) at ``s`` (0 outside the table's open range)."""
        s = float(s)
        if not self._lo < s < self._hi:
            return np.zeros(self._seg.shape[2])
        i, h = self._segment(s)
        return np.array([3.0 * h * h, 2.0 * h, 1.0]) @ self._seg[i, :3]

    def eval(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (value, d value / ds) at ``s`` (clamped to the table's range)."""
        return (self.value(s).reshape(self.shape), self.derivative(s).reshape(self.shape))


@dataclass(frozen=True)
class Immersion:
    """The wetted fraction of one pose and what it rests on (module docstring)."""

    s_raw: float           # unclamped fraction of the axis below the surface
    s: float               # clamped to [0, 1]
    x_waterline: float     # body-frame station of the cut, x_tail + s L
    gradient: np.ndarray   # (6,) d(s_cut)/dt = gradient · ν of the cut at x_w (module doc)
    oblique_band: float    # r_max cot α / L: the uncertainty of the perpendicular cut
    nose_first: bool       # the nose is the lower end while the surface cuts the axis

    @property
    def clamped(self) -> bool:
        """Return True when the axis is entirely above or below the surface."""
        return not (0.0 < self.s_raw < 1.0)


def wetted_fraction(p, R, *, x_tail: float, x_nose: float, z_surface: float,
                    r_max: float) -> Immersion:
    """
    Wetted fraction of the pose (p, R) (module docstring), with ds/dt's gradient in ν.

    ``R`` is the body→world rotation, ``p`` the body origin in world; ``r_max`` the largest
    hull radius (for the oblique band).
    """
    R = np.asarray(R, dtype=float)
    s_raw, s, xw, grad, nose_first = fraction_of_axis(
        float(p[2]), float(R[2, 0]), float(R[2, 1]), float(R[2, 2]), x_tail, x_nose, z_surface)
    c = float(R[2, 0])
    sa = abs(c)
    L = x_nose - x_tail
    band = np.inf if sa == 0.0 else r_max * np.sqrt(max(1.0 - sa * sa, 0.0)) / sa / L
    return Immersion(s_raw=float(s_raw), s=float(s), x_waterline=float(xw),
                     gradient=np.array(grad), oblique_band=float(band), nose_first=nose_first)


def fraction_of_axis(pz: float, r20: float, r21: float, r22: float, x_tail: float,
                     x_nose: float, z_s: float) -> tuple:
    """
    Return (s_raw, s, x_w, gradient (6-tuple), nose_first) of :func:`wetted_fraction`, floats.

    ``pz`` is the body origin's world height and (r20, r21, r22) the third row of R (world z
    of the body axes); the stepper's iterations call this directly (no arrays).
    """
    L = x_nose - x_tail
    zt = pz + r20 * x_tail - z_s
    zn = pz + r20 * x_nose - z_s
    c = r20                                  # world-z of the body axis, sin α
    nose_first = False
    if zt <= 0.0 and zn <= 0.0:
        s_raw = 1.0 + min(-zt, -zn) / max(abs(c) * L, 1e-300)
    elif zt >= 0.0 and zn >= 0.0:
        s_raw = -min(zt, zn) / max(abs(c) * L, 1e-300)
    elif zn > zt:                            # tail first: the family's crossing
        s_raw = -zt / (zn - zt)
    else:                                    # nose first: the wetted length, flagged
        s_raw = -zn / (zt - zn)
        nose_first = True
    s = min(max(s_raw, 0.0), 1.0)
    xw = x_tail + s * L
    if c != 0.0 and not nose_first:
        # ds/dt = −(ż of the axis point at x_w) / (c L), ż = R[2,:]·(v + ω × (x_w, 0, 0))
        k = -1.0 / (c * L)
        grad = (k * r20, k * r21, k * r22, 0.0, -k * r22 * xw, k * r21 * xw)
    else:
        grad = (0.0,) * 6
    return s_raw, s, xw, grad, nose_first
