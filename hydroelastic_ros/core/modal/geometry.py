r"""
Meridian profiles of axisymmetric bodies and their panelisation.

A body of revolution about the x axis is described by its meridian: a chain of segments in the
(x, r) half-plane, r >= 0, ordered from the tail to the nose.  Two kinds of segment exist:

* :class:`LineSegment` from (x0, r0) to (x1, r1) (cylinders, cones, flat end disks);
* :class:`EllipseArc` x = xc + a cos t, r = b sin t, 0 <= t <= pi, traversed from t0 to t1
  (spherical or ellipsoidal caps; a nose cap runs t0 = pi/2 -> t1 = 0, a tail cap
  t0 = pi -> t1 = pi/2);
* :class:`PolylineRun`, a smooth run of a tabulated meridian: many short chords between two
  corners, panelled by arc length as one segment (:meth:`Meridian.from_points`).

A meridian must be a simple curve: it touches the axis only at its two ends, never folds
back on itself (a joint that reverses the tangent) and never crosses itself.

Orientation convention.  Travelling along the chain from tail to nose above the axis, the body
lies on the right and the fluid on the left, so the unit normal pointing *into the fluid*
(outward from the body) is the left normal of the unit tangent (t_x, t_r)::

    (n_x, n_r) = (-t_r, t_x).

The signed curvature is ``kappa = -d(theta)/ds`` with theta the tangent angle, i.e. positive
where the surface bends away from the fluid (a convex body such as a sphere has kappa = 1/a).

:class:`Meridian` validates the chain, gives volume and centre of volume, the outer radius
r(x), clipping at a free-surface plane and a panelisation into flat conical panels
(:class:`Panels`) for the ring-source boundary-element method in :mod:`.bem`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence, Tuple, Union

import numpy as np
from scipy.special import ellipeinc

__all__ = ['LineSegment', 'EllipseArc', 'PolylineRun', 'Meridian', 'Panels', 'Segment',
           'MyringProfile']

_CONT_TOL = 1e-9          # continuity tolerance, relative to the body size
_CORNER_ANGLE = 1e-3      # tangent jump (rad) above which a joint is a sharp corner
#: Turn (degrees) of a tabulated meridian at a point above which the point is a corner.
POLYLINE_CORNER_DEG = 20.0
_FOLD_ANGLE = np.pi - 1e-6   # tangent turn (rad) at a joint that is a fold (reversal)
_MIN_SEGMENT = 1e-6          # shortest segment, relative to the arc length of the meridian


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f'{name} = {value!r} must be finite')
    return v


# --------------------------------------------------------------------------------------------
# segments
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LineSegment:
    """
    Straight meridian segment from (x0, r0) to (x1, r1).

    A constant-x segment is a flat end disk (or annulus); a constant-r one a cylinder; any
    other a cone frustum.  Arc parameter s runs from 0 at (x0, r0) to :attr:`length`.
    """

    x0: float
    r0: float
    x1: float
    r1: float

    def __post_init__(self):
        for name in ('x0', 'r0', 'x1', 'r1'):
            _finite(f'LineSegment.{name}', getattr(self, name))

    @property
    def length(self) -> float:
        """Arc length sqrt((x1 - x0)^2 + (r1 - r0)^2)."""
        return float(np.hypot(self.x1 - self.x0, self.r1 - self.r0))

    @property
    def start(self) -> Tuple[float, float]:
        return (float(self.x0), float(self.r0))

    @property
    def end(self) -> Tuple[float, float]:
        return (float(self.x1), float(self.r1))

    def point(self, s):
        """Points (x, r) at arc parameter ``s`` (scalar or array, 0 <= s <= length)."""
        s = np.asarray(s, dtype=float)
        u = s / self.length
        return self.x0 + u * (self.x1 - self.x0), self.r0 + u * (self.r1 - self.r0)

    def tangent(self, s):
        """Return the unit tangent in the direction of travel (constant on a line)."""
        s = np.asarray(s, dtype=float)
        ell = self.length
        return (np.full_like(s, (self.x1 - self.x0) / ell),
                np.full_like(s, (self.r1 - self.r0) / ell))

    def curvature(self, s):
        """Signed curvature, identically 0 on a line."""
        return np.zeros_like(np.asarray(s, dtype=float))

    def mean_curvature(self, sa, sb):
        """Mean signed curvature over [sa, sb] (0 on a line)."""
        return np.zeros_like(np.asarray(sa, dtype=float))

    def r_min_max(self) -> Tuple[float, float]:
        return min(self.r0, self.r1), max(self.r0, self.r1)

    def volume_moments(self) -> Tuple[float, float]:
        r"""(int pi r^2 dx, int pi r^2 x dx) along the segment, exact (r linear in x)."""
        dx = self.x1 - self.x0
        if dx == 0.0:
            return 0.0, 0.0
        # r^2 x is a cubic in the parameter: 2-point Gauss is exact
        g = np.array([0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0)])
        x = self.x0 + g * dx
        r = self.r0 + g * (self.r1 - self.r0)
        v = np.pi * dx * 0.5 * np.sum(r * r)
        m = np.pi * dx * 0.5 * np.sum(r * r * x)
        return float(v), float(m)

    def split_at_x(self, x_cut: float) -> 'LineSegment':
        """Return the part of the segment from its start to the station x = x_cut."""
        u = (x_cut - self.x0) / (self.x1 - self.x0)
        return LineSegment(self.x0, self.r0, float(x_cut), self.r0 + u * (self.r1 - self.r0))

    def radius_at(self, x: np.ndarray) -> np.ndarray:
        """Return r at stations x inside the segment's x range, -inf elsewhere."""
        out = np.full(x.shape, -np.inf)
        lo, hi = min(self.x0, self.x1), max(self.x0, self.x1)
        tol = _CONT_TOL * max(1.0, abs(lo), abs(hi))
        inside = (x >= lo - tol) & (x <= hi + tol)
        if hi - lo <= tol:
            out[inside] = max(self.r0, self.r1)
        else:
            u = np.clip((x[inside] - self.x0) / (self.x1 - self.x0), 0.0, 1.0)
            out[inside] = self.r0 + u * (self.r1 - self.r0)
        return out


@dataclass(frozen=True)
class EllipseArc:
    r"""
    Elliptic meridian arc x = xc + a cos t, r = b sin t, traversed from t0 to t1.

    Both t0 and t1 must lie in [0, pi] so that r >= 0.  Arc length from t0:

    .. math:: s(t) = \left|\int_{t_0}^{t} \sqrt{a^2 \sin^2 t' + b^2 \cos^2 t'}\,dt'\right|,

    evaluated with incomplete elliptic integrals of the second kind.  ``a`` is the semi-axis
    along x, ``b`` the radial one; a = b gives a circular (spherical) cap.
    """

    xc: float
    a: float
    b: float
    t0: float
    t1: float
    _table: Tuple = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        for name in ('xc', 'a', 'b', 't0', 't1'):
            _finite(f'EllipseArc.{name}', getattr(self, name))
        if self.a <= 0.0:
            raise ValueError(f'EllipseArc.a = {self.a!r} must be > 0')
        if self.b <= 0.0:
            raise ValueError(f'EllipseArc.b = {self.b!r} must be > 0')
        for name in ('t0', 't1'):
            t = getattr(self, name)
            if t < -1e-12 or t > np.pi + 1e-12:
                raise ValueError(f'EllipseArc.{name} = {t!r} must lie in [0, pi] (r >= 0)')
        if self.t0 == self.t1:
            raise ValueError(f'EllipseArc t0 = t1 = {self.t0!r}: zero-length arc')
        # table of s(t) for the inverse map s -> t
        tt = np.linspace(self.t0, self.t1, 513)
        object.__setattr__(self, '_table', (tt, self._s_of_t(tt)))

    # arc length as a function of the ellipse parameter ------------------------------------
    def _prim(self, t):
        """Primitive P(t) with dP/dt = sqrt(a^2 sin^2 t + b^2 cos^2 t)."""
        a, b = self.a, self.b
        t = np.asarray(t, dtype=float)
        if a >= b:
            # a sqrt(1 - m cos^2 t) = a sqrt(1 - m sin^2 (t - pi/2))
            return a * ellipeinc(t - 0.5 * np.pi, 1.0 - (b / a) ** 2)
        return b * ellipeinc(t, 1.0 - (a / b) ** 2)

    def _s_of_t(self, t):
        return np.abs(self._prim(t) - self._prim(self.t0))

    def _speed(self, t):
        return np.sqrt((self.a * np.sin(t)) ** 2 + (self.b * np.cos(t)) ** 2)

    @property
    def _dir(self) -> float:
        return 1.0 if self.t1 > self.t0 else -1.0

    @property
    def length(self) -> float:
        """Arc length between t0 and t1."""
        return float(self._s_of_t(self.t1))

    @property
    def start(self) -> Tuple[float, float]:
        return (float(self.xc + self.a * np.cos(self.t0)), float(self.b * np.sin(self.t0)))

    @property
    def end(self) -> Tuple[float, float]:
        return (float(self.xc + self.a * np.cos(self.t1)), float(self.b * np.sin(self.t1)))

    def t_of_s(self, s):
        """Ellipse parameter t at arc parameter s (table interpolation, then Newton)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        tt, ss = self._table
        t = np.interp(s, ss, tt)
        lo, hi = min(self.t0, self.t1), max(self.t0, self.t1)
        for _ in range(6):
            t = np.clip(t - self._dir * (self._s_of_t(t) - s) / self._speed(t), lo, hi)
        return t

    def point(self, s):
        """Points (x, r) at arc parameter ``s``."""
        t = self.t_of_s(s)
        return self.xc + self.a * np.cos(t), np.maximum(self.b * np.sin(t), 0.0)

    def tangent(self, s):
        """Return the unit tangent in the direction of travel."""
        t = self.t_of_s(s)
        v = self._speed(t)
        return self._dir * (-self.a * np.sin(t)) / v, self._dir * (self.b * np.cos(t)) / v

    def curvature(self, s):
        r"""
        Signed curvature ``kappa = -dtheta/ds``.

        For travel with t decreasing (the body on the right)
        kappa = a b / (a^2 sin^2 t + b^2 cos^2 t)^{3/2} > 0 (convex).
        """
        t = self.t_of_s(s)
        return -self._dir * self.a * self.b / self._speed(t) ** 3

    def mean_curvature(self, sa, sb):
        """Curvature at the arc mid-point of [sa, sb] (a smooth arc needs no average)."""
        return self.curvature(0.5 * (np.asarray(sa, dtype=float) + np.asarray(sb, dtype=float)))

    def r_min_max(self) -> Tuple[float, float]:
        lo, hi = min(self.t0, self.t1), max(self.t0, self.t1)
        rs = [self.b * np.sin(lo), self.b * np.sin(hi)]
        if lo <= 0.5 * np.pi <= hi:
            rs.append(self.b)
        return float(min(rs)), float(max(rs))

    def volume_moments(self) -> Tuple[float, float]:
        r"""
        (int pi r^2 dx, int pi r^2 x dx) along the arc, in closed form.

        With dx = -a sin t dt: int pi r^2 dx = pi a b^2 [F(t0) - F(t1)], F = -cos t + cos^3 t/3,
        and int pi r^2 (x - xc) dx = pi a^2 b^2 [sin^4 t / 4]_{t1}^{t0}.
        """
        a, b, xc = self.a, self.b, self.xc

        def f(t):
            c = np.cos(t)
            return -c + c ** 3 / 3.0

        v = np.pi * a * b * b * (f(self.t0) - f(self.t1))
        m1 = np.pi * a * a * b * b * (np.sin(self.t0) ** 4 - np.sin(self.t1) ** 4) / 4.0
        return float(v), float(xc * v + m1)

    def _t_at_x(self, x):
        return np.arccos(np.clip((np.asarray(x, dtype=float) - self.xc) / self.a, -1.0, 1.0))

    def split_at_x(self, x_cut: float) -> 'EllipseArc':
        """Return the part of the arc from its start to the station x = x_cut."""
        return EllipseArc(self.xc, self.a, self.b, self.t0, float(self._t_at_x(x_cut)))

    def radius_at(self, x: np.ndarray) -> np.ndarray:
        out = np.full(x.shape, -np.inf)
        x_a, x_b = self.start[0], self.end[0]
        lo, hi = min(x_a, x_b), max(x_a, x_b)
        tol = _CONT_TOL * max(1.0, abs(lo), abs(hi))
        inside = (x >= lo - tol) & (x <= hi + tol)
        t = self._t_at_x(x[inside])
        out[inside] = self.b * np.sin(t)
        return out


def _polyline(who: str, points, min_points: int):
    """
    Check (n, 2) meridian points: finite, at least ``min_points``, no point repeated.

    Returns the points (a new float array), their differences and the segment lengths;
    ValueError names ``who`` and the offending point.
    """
    p = np.array(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < min_points:
        raise ValueError(f'{who}: points shape {p.shape} must be (n>={min_points}, 2)')
    if not np.all(np.isfinite(p)):
        raise ValueError(f'{who}: points must be finite (got NaN or inf)')
    d = np.diff(p, axis=0)
    ds = np.hypot(d[:, 0], d[:, 1])
    if np.any(ds <= 0.0):
        i = int(np.flatnonzero(ds <= 0.0)[0]) + 1
        raise ValueError(f'{who}: point {i} repeats point {i - 1}')
    return p, d, ds


@dataclass(frozen=True, eq=False)
class PolylineRun:
    r"""
    Smooth run of a tabulated meridian: chords through ``points`` (m, 2), m >= 3.

    The run is one meridian segment parametrised by arc length along the chords, so its
    panels are placed by arc length wherever the tabulated points lie (a CAD export of
    20,000 points and one of 40 give the same panel layout).  x must be strictly monotone
    along the run, and no point may turn the chord direction by a fold.

    The tangent angle theta(s) is taken piecewise linear between the chord mid-points; the
    curvature of a panel [sa, sb] is its mean turning -(theta(sb) - theta(sa)) / (sb - sa),
    which is exact for points on a circle and converges to the curvature of the sampled
    curve as the points get denser.
    """

    points: np.ndarray = field(repr=False)
    _s: np.ndarray = field(init=False, repr=False, default=None)
    _theta: Tuple = field(init=False, repr=False, default=None)

    def __post_init__(self):
        p, d, ds = _polyline('PolylineRun', self.points, 3)
        if not (np.all(d[:, 0] > 0) or np.all(d[:, 0] < 0)):
            raise ValueError('PolylineRun: x must be strictly monotone along a run')
        p.setflags(write=False)
        s = np.concatenate([[0.0], np.cumsum(ds)])
        theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        object.__setattr__(self, 'points', p)
        object.__setattr__(self, '_s', s)
        object.__setattr__(self, '_theta', (0.5 * (s[:-1] + s[1:]), theta))

    @property
    def length(self) -> float:
        """Arc length along the chords."""
        return float(self._s[-1])

    @property
    def start(self) -> Tuple[float, float]:
        return (float(self.points[0, 0]), float(self.points[0, 1]))

    @property
    def end(self) -> Tuple[float, float]:
        return (float(self.points[-1, 0]), float(self.points[-1, 1]))

    def point(self, s):
        """Points (x, r) at arc parameter ``s`` (linear along the chords)."""
        s = np.asarray(s, dtype=float)
        return (np.interp(s, self._s, self.points[:, 0]),
                np.interp(s, self._s, self.points[:, 1]))

    def tangent(self, s):
        """Return the unit tangent of the chord holding ``s`` (first or last at the ends)."""
        s = np.asarray(s, dtype=float)
        k = np.clip(np.searchsorted(self._s, s, side='right') - 1, 0, self._s.size - 2)
        d = np.diff(self.points, axis=0)[k]
        ell = np.diff(self._s)[k]
        return d[..., 0] / ell, d[..., 1] / ell

    def _angle(self, s):
        sm, theta = self._theta
        return np.interp(np.asarray(s, dtype=float), sm, theta)

    def curvature(self, s):
        """Signed curvature of the smoothed tangent angle at ``s`` (``-dtheta/ds``)."""
        s = np.asarray(s, dtype=float)
        h = 1e-3 * self.length / (self._s.size - 1)
        return self.mean_curvature(s - h, s + h)

    def mean_curvature(self, sa, sb):
        """Mean signed curvature -(theta(sb) - theta(sa)) / (sb - sa) over [sa, sb]."""
        sa = np.asarray(sa, dtype=float)
        sb = np.asarray(sb, dtype=float)
        return -(self._angle(sb) - self._angle(sa)) / (sb - sa)

    def r_min_max(self) -> Tuple[float, float]:
        return float(self.points[:, 1].min()), float(self.points[:, 1].max())

    def volume_moments(self) -> Tuple[float, float]:
        r"""(int pi r^2 dx, int pi r^2 x dx) along the chords, exact (r linear per chord)."""
        x0, r0 = self.points[:-1, 0], self.points[:-1, 1]
        dx, dr = np.diff(self.points[:, 0]), np.diff(self.points[:, 1])
        g = np.array([0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0)])
        x = x0[:, None] + g * dx[:, None]
        r = r0[:, None] + g * dr[:, None]
        v = np.pi * 0.5 * np.sum(dx[:, None] * r * r)
        m = np.pi * 0.5 * np.sum(dx[:, None] * r * r * x)
        return float(v), float(m)

    def split_at_x(self, x_cut: float) -> Segment:
        """Return the part of the run from its start to the station x = x_cut."""
        x, r = self.points[:, 0], self.points[:, 1]
        sign = 1.0 if x[-1] > x[0] else -1.0
        k = int(np.searchsorted(sign * x, sign * x_cut, side='left'))
        k = min(max(k, 1), x.size - 1)
        u = (x_cut - x[k - 1]) / (x[k] - x[k - 1])
        cut = (float(x_cut), float(r[k - 1] + u * (r[k] - r[k - 1])))
        pts = np.vstack([self.points[:k], cut])
        if np.hypot(*(pts[-1] - pts[-2])) <= 0.0:
            pts = pts[:-1]
        if pts.shape[0] == 2:
            return LineSegment(*pts[0], *pts[1])
        return PolylineRun(pts)

    def radius_at(self, x: np.ndarray) -> np.ndarray:
        """Return r at stations x inside the run's x range, -inf elsewhere."""
        out = np.full(x.shape, -np.inf)
        xs, rs = self.points[:, 0], self.points[:, 1]
        if xs[0] > xs[-1]:
            xs, rs = xs[::-1], rs[::-1]
        tol = _CONT_TOL * max(1.0, abs(xs[0]), abs(xs[-1]))
        inside = (x >= xs[0] - tol) & (x <= xs[-1] + tol)
        out[inside] = np.interp(x[inside], xs, rs)
        return out


Segment = Union[LineSegment, EllipseArc, PolylineRun]


def _check_simple(segs, tol: float) -> None:
    """Refuse a meridian that touches the axis inside, folds back or crosses itself."""
    for i, s in enumerate(segs):
        if s.r_min_max()[1] <= tol:
            raise ValueError(f'Meridian segment {i} lies on the axis (r = 0): no surface')
        if isinstance(s, PolylineRun) and np.any(s.points[1:-1, 1] <= tol):
            raise ValueError(f'Meridian segment {i} touches the axis between its ends')
        if i == 0:
            continue
        x, r = s.start
        if r <= tol:
            raise ValueError(f'Meridian touches the axis at x = {x:.6g} between segments '
                             f'{i - 1} and {i}; only the two ends may lie on the axis')
        ta = np.array([float(v) for v in segs[i - 1].tangent(segs[i - 1].length)])
        tb = np.array([float(v) for v in s.tangent(0.0)])
        if np.arccos(np.clip(ta @ tb, -1.0, 1.0)) > _FOLD_ANGLE:
            raise ValueError(f'Meridian folds back on itself at (x, r) = ({x:.6g}, {r:.6g}) '
                             f'between segments {i - 1} and {i}')
    pts = _outline(segs)
    if np.all(np.diff(pts[:, 0]) >= -tol):
        return     # x never decreases: without folds only a vertical run could overlap
    _check_crossings(pts, tol)


def _outline(segs) -> np.ndarray:
    """Return the meridian as a polyline: end points of lines, 33 points per arc, run points."""
    out = [np.array([segs[0].start])]
    for s in segs:
        if isinstance(s, PolylineRun):
            out.append(s.points[1:])
        elif isinstance(s, EllipseArc):
            x, r = s.point(np.linspace(0.0, s.length, 33)[1:])
            out.append(np.column_stack([x, r]))
        else:
            out.append(np.array([s.end]))
    return np.vstack(out)


def _check_crossings(pts: np.ndarray, tol: float, max_edges: int = 4000) -> None:
    """Refuse proper crossings between non-adjacent edges of the polyline ``pts``."""
    a, b = pts[:-1], pts[1:]
    ne = a.shape[0]
    if ne > max_edges:
        raise ValueError(f'Meridian: {ne} edges with x decreasing somewhere; cannot check '
                         f'for self-intersection beyond {max_edges} (give x tail to nose)')

    def orient(p, q, r):
        return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) -
                (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    A, B = a[:, None, :], b[:, None, :]
    C, D = a[None, :, :], b[None, :, :]
    d1, d2 = orient(A, B, C), orient(A, B, D)
    d3, d4 = orient(C, D, A), orient(C, D, B)
    eps = tol * tol
    cross = (((d1 > eps) & (d2 < -eps)) | ((d1 < -eps) & (d2 > eps))) & \
        (((d3 > eps) & (d4 < -eps)) | ((d3 < -eps) & (d4 > eps)))
    i, j = np.nonzero(np.triu(cross, k=2))
    if i.size:
        x, r = pts[i[0] + 1]
        raise ValueError(f'Meridian crosses itself near (x, r) = ({x:.6g}, {r:.6g})')


# --------------------------------------------------------------------------------------------
# panels
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Panels:
    """
    Flat conical panels on a meridian (all arrays of length n).

    Attributes
    ----------
    x1, r1, x2, r2 : ndarray
        Panel end points, in the order of travel (tail to nose).
    xc, rc : ndarray
        Collocation points, the chord mid-points.
    nx, nr : ndarray
        Unit normal of the flat panel pointing into the fluid (outward from the body).
    ds : ndarray
        Chord length of each panel.
    kappa : ndarray
        Signed curvature of the true meridian at the panel's arc mid-point (0 on lines,
        positive where convex), used for the self-induced normal-velocity correction.
    segment : ndarray of int
        Index of the meridian segment each panel belongs to.

    """

    x1: np.ndarray
    r1: np.ndarray
    x2: np.ndarray
    r2: np.ndarray
    xc: np.ndarray
    rc: np.ndarray
    nx: np.ndarray
    nr: np.ndarray
    ds: np.ndarray
    kappa: np.ndarray
    segment: np.ndarray

    def __len__(self) -> int:
        return int(self.xc.size)

    @property
    def n(self) -> int:
        return int(self.xc.size)

    @property
    def area(self) -> np.ndarray:
        """Lateral area 2 pi r_c ds of each panel's conical band."""
        return 2.0 * np.pi * self.rc * self.ds


# --------------------------------------------------------------------------------------------
# Myring hull profile
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MyringProfile:
    r"""
    The Myring (1976) hull: a power-law nose, a cylinder and a cubic tail.

    D. F. Myring (1976), *A theoretical study of body drag in subcritical axisymmetric flow*,
    Aeronautical Quarterly 27(3):186–194, in the form and notation of T. Prestero (2001),
    *Verification of a six-degree of freedom simulation model for the REMUS autonomous
    underwater vehicle*, MSc thesis, MIT/WHOI, §4.1. With ξ measured from the (truncated) nose
    face toward the tail, nose length ``a``, mid-body ``b``, tail ``c``, diameter ``d``, nose
    exponent ``n`` and tail half-angle ``theta`` (rad), and the truncations ``a_offset`` and
    ``c_offset`` of the nose and the tail:

    .. math::

        r &= \tfrac{d}{2}\left[1 - \left(\frac{\xi + a_{off} - a}{a}\right)^2\right]^{1/n},
            \quad 0 \le \xi \le a - a_{off} \\
        r &= \tfrac{d}{2}, \quad a - a_{off} \le \xi \le l_f = a + b - a_{off} \\
        r &= \tfrac{d}{2} - \left(\frac{3d}{2c^2} - \frac{\tan\theta}{c}\right)(\xi - l_f)^2
            + \left(\frac{d}{c^3} - \frac{\tan\theta}{c^2}\right)(\xi - l_f)^3,
            \quad l_f \le \xi \le l

    with the total length l = a + b + c − a_off − c_off. The nose meets the cylinder with zero
    slope (any n > 1), the tail leaves it with zero slope and would close on the axis at
    ξ = l_f + c with slope −tan θ. Body-file x runs from the tail face: x = l − ξ.
    """

    a: float
    b: float
    c: float
    d: float
    n: float = 2.0
    theta: float = 0.0
    a_offset: float = 0.0
    c_offset: float = 0.0

    def __post_init__(self):
        for name in ('a', 'b', 'c', 'd', 'n', 'theta', 'a_offset', 'c_offset'):
            _finite(f'MyringProfile.{name}', getattr(self, name))
        if not (self.a > 0 and self.c > 0 and self.d > 0 and self.b >= 0):
            raise ValueError('MyringProfile: a, c and d must be > 0 and b >= 0')
        if not self.n >= 1.0:
            raise ValueError(f'MyringProfile.n = {self.n!r}; expected >= 1')
        if not 0.0 <= self.theta < 0.5 * np.pi:
            raise ValueError(f'MyringProfile.theta = {self.theta!r}; expected 0 <= theta < pi/2')
        if not 0.0 <= self.a_offset < self.a or not 0.0 <= self.c_offset < self.c:
            raise ValueError('MyringProfile: offsets must satisfy 0 <= a_offset < a and '
                             '0 <= c_offset < c')
        xi = np.linspace(0.0, self.c - self.c_offset, 257)
        if np.any(self._tail(xi + self.l_f) > 2.0 * self.d):
            raise ValueError('MyringProfile: the tail cubic bulges beyond twice the diameter '
                             '(tail angle too large for c and d)')

    @property
    def l_f(self) -> float:
        """Return the length from the nose face to the end of the mid-body, a + b − a_off."""
        return self.a + self.b - self.a_offset

    @property
    def length(self) -> float:
        """Return the total length a + b + c − a_off − c_off."""
        return self.l_f + self.c - self.c_offset

    def _nose(self, xi):
        s = (xi + self.a_offset - self.a) / self.a
        return 0.5 * self.d * np.maximum(1.0 - s * s, 0.0) ** (1.0 / self.n)

    def _tail(self, xi):
        t = xi - self.l_f
        d, c, tn = self.d, self.c, np.tan(self.theta)
        return 0.5 * d - (1.5 * d / c ** 2 - tn / c) * t ** 2 + (d / c ** 3 - tn / c ** 2) * t ** 3

    def radius_from_nose(self, xi):
        """Return r at distance ``xi`` from the nose face (0 outside the hull)."""
        x = np.asarray(xi, dtype=float)
        r = np.where(x < self.a - self.a_offset, self._nose(x),
                     np.where(x <= self.l_f, 0.5 * self.d, self._tail(x)))
        r = np.where((x < 0.0) | (x > self.length), 0.0, r)
        return float(r) if x.ndim == 0 else r

    def radius(self, x):
        """Return r at body-file ``x`` measured from the tail face (x = length − ξ)."""
        return self.radius_from_nose(self.length - np.asarray(x, dtype=float))

    def points(self, n_part: int = 160) -> np.ndarray:
        """
        Return the closed meridian [x, r] from the tail to the nose, body-file x from the tail.

        ``n_part`` points on each of the tail and nose curves, clustered toward their ends
        (cosine spacing), the cylinder as one chord, and the truncated faces closed on the
        axis.
        """
        if int(n_part) < 8:
            raise ValueError(f'MyringProfile.points: n_part = {n_part!r}; expected >= 8')
        u = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, int(n_part))))
        nose_xi = (self.a - self.a_offset) * u
        tail_xi = self.l_f + (self.c - self.c_offset) * u
        xi = np.concatenate([nose_xi, tail_xi])
        r = np.concatenate([self._nose(nose_xi), self._tail(tail_xi)])
        x = self.length - xi
        order = np.argsort(x, kind='stable')
        pts = np.column_stack([x[order], r[order]])
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-12 * self.length])
        pts = pts[keep]
        pts[0, 0], pts[-1, 0] = 0.0, self.length
        pts[pts[:, 1] <= 1e-12 * self.d, 1] = 0.0
        if pts[0, 1] > 0.0:
            pts = np.vstack([[0.0, 0.0], pts])
        if pts[-1, 1] > 0.0:
            pts = np.vstack([pts, [self.length, 0.0]])
        return pts


# --------------------------------------------------------------------------------------------
# meridian
# --------------------------------------------------------------------------------------------
class Meridian:
    """
    Validated chain of meridian segments, tail to nose.

    Parameters
    ----------
    segments : sequence of LineSegment or EllipseArc
        Consecutive segments; each must start where the previous ends (within 1e-9 of the
        body size).  A closed body starts and ends on the axis (r = 0).

    Raises
    ------
    ValueError
        On an empty chain, non-finite values, negative radius, a discontinuity, zero total
        length or zero x extent, or an end station not downstream (x) of the start.

    """

    def __init__(self, segments: Sequence[Segment]):
        segs = tuple(segments)
        if len(segs) == 0:
            raise ValueError('Meridian segments: got 0 segments, expected at least 1')
        for i, s in enumerate(segs):
            if not isinstance(s, (LineSegment, EllipseArc, PolylineRun)):
                raise ValueError(f'Meridian segment {i} is {type(s).__name__}, expected '
                                 'LineSegment, EllipseArc or PolylineRun')
        pts = np.array([s.start for s in segs] + [segs[-1].end])
        scale = max(float(np.max(np.abs(pts))), 1e-300)
        for i, s in enumerate(segs):
            rmin, _ = s.r_min_max()
            if rmin < -_CONT_TOL * scale:
                raise ValueError(f'Meridian segment {i}: radius {rmin!r} must be >= 0')
            if s.length <= 0.0:
                raise ValueError(f'Meridian segment {i}: length {s.length!r} must be > 0')
        for i in range(1, len(segs)):
            gap = float(np.hypot(*(np.subtract(segs[i].start, segs[i - 1].end))))
            if gap > _CONT_TOL * scale:
                raise ValueError(f'Meridian: gap {gap:.3e} between segments {i - 1} and {i} '
                                 f'exceeds the continuity tolerance {_CONT_TOL * scale:.3e}')
        total = sum(s.length for s in segs)
        if not total > 0.0:
            raise ValueError(f'Meridian total length {total!r} must be > 0')
        for i, s in enumerate(segs):
            if s.length < _MIN_SEGMENT * total:
                raise ValueError(f'Meridian segment {i}: length {s.length:.3g} is below '
                                 f'{_MIN_SEGMENT:g} of the arc length {total:.6g}')
        xs = [s.start[0] for s in segs] + [segs[-1].end[0]]
        for s in segs:
            if isinstance(s, EllipseArc):
                xs += [s.xc + s.a * np.cos(s.t0), s.xc + s.a * np.cos(s.t1)]
        if not max(xs) - min(xs) > 0.0:
            raise ValueError(f'Meridian x extent {max(xs) - min(xs)!r} must be > 0')
        if not segs[-1].end[0] > segs[0].start[0]:
            raise ValueError(f'Meridian must run tail to nose: end x = {segs[-1].end[0]!r} '
                             f'must exceed start x = {segs[0].start[0]!r}')
        _check_simple(segs, _CONT_TOL * scale)
        self._segments = segs
        self._scale = scale
        self._x_tail = float(min(xs))
        self._x_nose = float(max(xs))

    # -------------------------------------------------------------------- constructors
    @classmethod
    def from_points(cls, points, *, corner_deg: float = POLYLINE_CORNER_DEG) -> 'Meridian':
        """
        Meridian through tabulated ``points`` (array-like (n, 2) of [x, r], tail to nose).

        The polyline is cut at its corners into runs: a point is a corner where it lies on
        the axis, where the chord direction turns by more than ``corner_deg`` degrees, or
        where x changes from increasing to constant (or back).  A run of one chord is a
        :class:`LineSegment`; a longer run (a smooth stretch of the curve) is one
        :class:`PolylineRun`, panelled by arc length.  So the panel count needed does not
        grow with the number of points, only with the number of corners (2 panels each at
        least); sharp corners stay panel boundaries.
        """
        p, d, ds = _polyline('Meridian.from_points', points, 2)
        theta = np.arctan2(d[:, 1], d[:, 0])
        turn = np.abs(np.angle(np.exp(1j * np.diff(theta))))
        tol = _CONT_TOL * max(float(np.max(np.abs(p))), 1e-300)
        sx = np.sign(d[:, 0])
        corner = ((turn > np.radians(corner_deg)) | (sx[1:] != sx[:-1]) |
                  (np.abs(p[1:-1, 1]) <= tol))
        cuts = np.concatenate([[0], np.flatnonzero(corner) + 1, [p.shape[0] - 1]])
        segs: list = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b - a == 1 or sx[a] == 0.0:
                segs.append(LineSegment(*p[a], *p[b]))
            else:
                segs.append(PolylineRun(p[a:b + 1]))
        return cls(segs)

    @classmethod
    def myring(cls, profile: MyringProfile, *, n_part: int = 160,
               x_tail: float = 0.0) -> 'Meridian':
        """Return the meridian of a :class:`MyringProfile`, its tail face at ``x_tail``."""
        pts = profile.points(n_part)
        pts[:, 0] += x_tail
        return cls.from_points(pts)

    @classmethod
    def sphere(cls, a: float, xc: float = 0.0) -> 'Meridian':
        """Sphere of radius ``a`` centred at x = xc (one circular arc t = pi -> 0)."""
        return cls.spheroid(a, a, xc)

    @classmethod
    def spheroid(cls, a: float, b: float, xc: float = 0.0) -> 'Meridian':
        """
        Spheroid with semi-axis ``a`` along x and ``b`` radially (prolate if a > b).

        Two arcs (tail and nose halves) so that the panel distribution is symmetric.
        """
        return cls([EllipseArc(xc, a, b, np.pi, 0.5 * np.pi),
                    EllipseArc(xc, a, b, 0.5 * np.pi, 0.0)])

    @classmethod
    def capsule(cls, radius: float, cyl_length: float, xc: float = 0.0) -> 'Meridian':
        """
        Cylinder of ``radius`` and length ``cyl_length`` with hemispherical ends.

        Centred at xc; total length cyl_length + 2 radius.
        """
        if not cyl_length > 0.0:
            raise ValueError(f'capsule cyl_length = {cyl_length!r} must be > 0')
        h = 0.5 * cyl_length
        return cls([EllipseArc(xc - h, radius, radius, np.pi, 0.5 * np.pi),
                    LineSegment(xc - h, radius, xc + h, radius),
                    EllipseArc(xc + h, radius, radius, 0.5 * np.pi, 0.0)])

    # -------------------------------------------------------------------- properties
    @property
    def segments(self) -> Tuple[Segment, ...]:
        return self._segments

    @property
    def x_tail(self) -> float:
        """Smallest x of the profile."""
        return self._x_tail

    @property
    def x_nose(self) -> float:
        """Largest x of the profile."""
        return self._x_nose

    @property
    def length(self) -> float:
        """Return the x extent x_nose - x_tail."""
        return self._x_nose - self._x_tail

    @property
    def closed(self) -> bool:
        """Return True when both ends lie on the axis (r = 0)."""
        tol = _CONT_TOL * self._scale
        return abs(self._segments[0].start[1]) <= tol and abs(self._segments[-1].end[1]) <= tol

    @property
    def max_radius(self) -> float:
        return float(max(s.r_min_max()[1] for s in self._segments))

    def volume(self) -> float:
        r"""
        Volume V = \oint \pi r^2 dx along the chain (exact for lines and arcs).

        For an open (clipped) meridian that starts on the axis this is the volume below the
        cut plane (the lid contributes nothing since dx = 0 on it).
        """
        return float(sum(s.volume_moments()[0] for s in self._segments))

    def centroid_x(self) -> float:
        r"""Centre of volume x_B = \oint \pi r^2 x dx / V."""
        v = self.volume()
        if v == 0.0:
            raise ValueError('Meridian.centroid_x: volume is 0')
        return float(sum(s.volume_moments()[1] for s in self._segments) / v)

    def radius(self, x):
        """
        Outer radius r(x) at stations ``x`` (scalar or array).

        The largest r of any segment covering the station (so a flat end at x gives the
        disk radius); 0 outside [x_tail, x_nose].
        """
        xa = np.asarray(x, dtype=float)
        flat = np.atleast_1d(xa).ravel()
        out = np.full(flat.shape, -np.inf)
        for s in self._segments:
            out = np.maximum(out, s.radius_at(flat))
        out = np.where(np.isfinite(out), np.maximum(out, 0.0), 0.0)
        return float(out[0]) if xa.ndim == 0 else out.reshape(xa.shape)

    def clip(self, x_cut: float) -> 'Meridian':
        """
        Return the part of the chain with x <= x_cut, open at the cut (no lid).

        That is the wetted part below a free surface at x = x_cut.

        The chain is followed from the tail and cut where it first passes x_cut.
        """
        x_cut = _finite('clip x_cut', x_cut)
        if not x_cut > self._segments[0].start[0]:
            raise ValueError(f'clip x_cut = {x_cut!r} must exceed the tail start x = '
                             f'{self._segments[0].start[0]!r}')
        if x_cut >= self._x_nose:
            return Meridian(self._segments)
        tol = _CONT_TOL * self._scale
        out = []
        for s in self._segments:
            xa, xb = s.start[0], s.end[0]
            x_max = max(xa, xb)      # lines and arcs (cos t on [0, pi]) are monotone in x
            if x_max <= x_cut + tol:
                out.append(s)
                continue
            if xa >= x_cut - tol:
                break
            piece = s.split_at_x(x_cut)
            if piece.length > tol:
                out.append(piece)
            break
        return Meridian(out)

    # -------------------------------------------------------------------- panels
    def _corner_flags(self):
        """Per segment (start_special, end_special): on the axis or at a sharp corner."""
        segs = self._segments
        tol = _CONT_TOL * self._scale
        flags = []
        for i, s in enumerate(segs):
            st = abs(s.start[1]) <= tol
            en = abs(s.end[1]) <= tol
            if i > 0:
                ta = np.array([float(v) for v in segs[i - 1].tangent(segs[i - 1].length)])
                tb = np.array([float(v) for v in s.tangent(0.0)])
                ang = np.arccos(np.clip(ta @ tb, -1.0, 1.0))
                st = st or ang > _CORNER_ANGLE
            if i < len(segs) - 1:
                ta = np.array([float(v) for v in s.tangent(s.length)])
                tb = np.array([float(v) for v in segs[i + 1].tangent(0.0)])
                ang = np.arccos(np.clip(ta @ tb, -1.0, 1.0))
                en = en or ang > _CORNER_ANGLE
            flags.append((st, en))
        return flags

    def panel_counts(self, n_panels: int):
        """
        Return the panels per segment: proportional to arc length, at least 2 each.

        Largest-remainder rounding makes the total exactly ``n_panels``.
        """
        n_panels = int(n_panels)
        nseg = len(self._segments)
        if n_panels < 2 * nseg:
            raise ValueError(f'n_panels = {n_panels} must be >= 2 per segment '
                             f'({2 * nseg} for {nseg} segments)')
        lengths = np.array([s.length for s in self._segments])
        counts = np.full(nseg, 2)
        free = n_panels - 2 * nseg
        # share the remaining panels so that each segment gets ~ n L_k / L, at least 2
        target = n_panels * lengths / lengths.sum()
        extra = np.maximum(target - 2.0, 0.0)
        if extra.sum() > 0:
            extra = extra * free / extra.sum()
            base = np.floor(extra).astype(int)
            counts += base
            rem = free - base.sum()
            order = np.argsort(-(extra - base))
            counts[order[:rem]] += 1
        else:
            counts[np.argsort(-lengths)[:free]] += 1
        return counts

    def panelize(self, n_panels: int, cluster: float = 0.5) -> Panels:
        r"""
        Cut the meridian into ``n_panels`` flat conical panels.

        Panels are shared among segments by arc length (at least 2 per segment; segment
        ends are always panel boundaries, so a sharp corner is one).  Inside a segment the
        arc parameter of the panel nodes is

        .. math:: s(u) = L\,[(1-\beta)\,u + \beta\,c(u)],\qquad u = j/n_k,

        with c(u) = (1 - cos pi u)/2 when both ends are special (on the axis or at a sharp
        corner), 1 - cos(pi u/2) or sin(pi u/2) for one special end, c(u) = u for none, and
        blend beta = ``cluster`` (0 = uniform).  beta = 0.5 halves the end panels relative to
        uniform spacing; the measured effect (bench/bench_bem.py) is modest on smooth bodies
        and larger at the flat-disk/cylinder corners, where the source density is singular.

        Parameters
        ----------
        n_panels : int
            Total number of panels, >= 2 per segment.
        cluster : float
            End-clustering blend beta in [0, 1].

        """
        if not 0.0 <= cluster <= 1.0:
            raise ValueError(f'panelize cluster = {cluster!r} must lie in [0, 1]')
        counts = self.panel_counts(n_panels)
        flags = self._corner_flags()
        cols = {k: [] for k in ('x1', 'r1', 'x2', 'r2', 'kappa', 'segment')}
        for k, (seg, nk, (fa, fb)) in enumerate(zip(self._segments, counts, flags)):
            u = np.linspace(0.0, 1.0, nk + 1)
            if fa and fb:
                c = 0.5 * (1.0 - np.cos(np.pi * u))
            elif fa:
                c = 1.0 - np.cos(0.5 * np.pi * u)
            elif fb:
                c = np.sin(0.5 * np.pi * u)
            else:
                c = u
            s = seg.length * ((1.0 - cluster) * u + cluster * c)
            s[0], s[-1] = 0.0, seg.length
            x, r = seg.point(s)
            x = np.asarray(x, dtype=float)
            r = np.maximum(np.asarray(r, dtype=float), 0.0)
            x[0], r[0] = seg.start
            x[-1], r[-1] = seg.end
            cols['x1'].append(x[:-1])
            cols['r1'].append(r[:-1])
            cols['x2'].append(x[1:])
            cols['r2'].append(r[1:])
            cols['kappa'].append(np.asarray(seg.mean_curvature(s[:-1], s[1:]),
                                            dtype=float))
            cols['segment'].append(np.full(nk, k, dtype=int))
        # make the chain exactly continuous and pin axis points to r = 0
        tol = _CONT_TOL * self._scale
        arr = {k: np.concatenate(v) for k, v in cols.items()}
        arr['x1'][1:] = arr['x2'][:-1]
        arr['r1'][1:] = arr['r2'][:-1]
        for key in ('r1', 'r2'):
            arr[key][np.abs(arr[key]) <= tol] = 0.0
        dx = arr['x2'] - arr['x1']
        dr = arr['r2'] - arr['r1']
        ds = np.hypot(dx, dr)
        if np.any(ds <= 0.0):
            raise ValueError('panelize: a panel of zero length was produced')
        return Panels(x1=arr['x1'], r1=arr['r1'], x2=arr['x2'], r2=arr['r2'],
                      xc=0.5 * (arr['x1'] + arr['x2']), rc=0.5 * (arr['r1'] + arr['r2']),
                      nx=-dr / ds, nr=dx / ds, ds=ds, kappa=arr['kappa'],
                      segment=arr['segment'])

    def __repr__(self) -> str:
        return f'Meridian({list(self._segments)!r})'
