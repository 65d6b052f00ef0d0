"""
Run-time immersion of an axial crossing: the wetted fraction of a pose, and C¹ tables in s.

Wetted fraction (doc/exit.md §1). The family (:mod:`.family`) is computed for a crossing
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
        self._dc = self._c[:3] * np.array([3.0, 2.0, 1.0])[:, None, None]

    def eval(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (value, d value / ds) at ``s`` (clamped to the table's range)."""
        f = self._s
        inside = f[0] < s < f[-1]
        s = min(max(s, f[0]), f[-1])
        i = int(np.searchsorted(f, s, side='right') - 1)
        i = min(max(i, 0), f.size - 2)
        h = s - f[i]
        c = self._c[:, i]
        val = ((c[0] * h + c[1]) * h + c[2]) * h + c[3]
        if inside:
            d = self._dc[:, i]
            der = (d[0] * h + d[1]) * h + d[2]
        else:
            der = np.zeros_like(val)
        return val.reshape(self.shape), der.reshape(self.shape)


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


def axis_height(p, R, x_tail: float, x_nose: float, z_s: float) -> tuple[float, float]:
    """Heights of the tail and nose points above the surface ``z_s`` (world z up)."""
    return (float(p[2] + R[2, 0] * x_tail - z_s), float(p[2] + R[2, 0] * x_nose - z_s))


def wetted_fraction(p, R, *, x_tail: float, x_nose: float, z_surface: float,
                    r_max: float) -> Immersion:
    """
    Wetted fraction of the pose (p, R) (module docstring), with ds/dt's gradient in ν.

    ``R`` is the body→world rotation, ``p`` the body origin in world; ``r_max`` the largest
    hull radius (for the oblique band).
    """
    L = x_nose - x_tail
    zt, zn = axis_height(p, R, x_tail, x_nose, z_surface)
    c = float(R[2, 0])                       # world-z of the body axis, sin α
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
    grad = np.zeros(6)
    if c != 0.0 and not nose_first:
        # ds/dt = −(ż of the axis point at x_w) / (c L), ż = R[2,:]·(v + ω × (x_w, 0, 0))
        k = -1.0 / (c * L)
        grad[0:3] = k * R[2, :]
        grad[4] = -k * R[2, 2] * xw
        grad[5] = k * R[2, 1] * xw
    sa = abs(c)
    band = np.inf if sa == 0.0 else r_max * np.sqrt(max(1.0 - sa * sa, 0.0)) / sa / L
    return Immersion(s_raw=float(s_raw), s=float(s), x_waterline=float(xw), gradient=grad,
                     oblique_band=float(band), nose_first=nose_first)
