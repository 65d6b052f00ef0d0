r"""
Axisymmetric ring-source boundary-element method, circumferential Fourier modes m = 0, 1.

Potential flow about a body of revolution (axis x, meridian coordinates (x, r), azimuth theta).
A source density sigma(s, theta) = sigma_m(s) cos(m theta) on the surface gives

.. math::

    \phi_m(s) = -\frac{1}{4\pi}\int \sigma_m(s')\, r'\, I_m(s, s')\, ds', \qquad
    I_m = \int_0^{2\pi} \frac{\cos m\psi}{R}\, d\psi,

    R^2 = (x - x')^2 + r^2 + r'^2 - 2 r r' \cos\psi .

With den^2 = (x-x')^2 + (r+r')^2, d^2 = (x-x')^2 + (r-r')^2, k^2 = 4 r r'/den^2,
A = r^2 + r'^2 + (x-x')^2 and B = 2 r r' (scipy's ``m`` argument is k^2):

.. math::

    I_0 = \frac{4K}{den},\quad I_1 = \frac{4[(2-k^2)K - 2E]}{k^2\, den},\quad
    J_0 = \int\frac{d\psi}{R^3} = \frac{4E}{den\, d^2},

    J_1 - J_0 = \frac{4 (E - K)}{den\, B},\qquad
    J_2 - J_1 = \frac{4E/den + d^2 (J_1 - J_0) - I_1}{B},

where J_n = \int cos^n psi / R^3 d psi.  The differences are the forms that do not cancel as
d -> 0 (the textbook J_1 = (A J_0 - I_0)/B loses all digits there).  The normal derivative at
the field point (normal (n_x, n_r) into the fluid) is

.. math::

    \partial_n I_0 = -(n_x \Delta x + n_r \Delta r) J_0 + n_r r' (J_1 - J_0),\qquad
    \partial_n I_1 = -(n_x \Delta x + n_r \Delta r) J_1 + n_r r' (J_2 - J_1),

Delta = field - source.  When k^2 < 0.1 (either point near the axis relative to their
distance) the elliptic forms cancel like eps/k^4; there every quantity is instead integrated
directly in psi by the periodic trapezoidal rule (20 points, error ~ (k^2/4)^20), which is
exact to rounding and never produces NaN on end caps.

Discretisation: constant sigma_m on each flat conical panel, collocation at the chord
mid-points; the boundary condition

.. math:: \tfrac12\sigma_m + \int \sigma_m r' \left(-\tfrac{1}{4\pi}\right)\partial_n I_m\,ds'
          + \frac{\kappa \ell}{4\pi}\sigma_m = b_m

holds at each collocation point; the last term restores the self-induced normal velocity
of the true (curved) surface that a flat panel misses (kappa the meridian curvature, ell the
panel length).  Panel integrals: 2-point Gauss-Legendre for far panels, 6 points at
intermediate distance, and a geometrically graded composite Gauss rule centred on the
nearest point for near panels.  On the self panel the logarithmic singularity of both
kernels is removed analytically: r' I_m = -2 ln|s| + regular (the exact constant follows,
matching the self potential (ell/2pi)[1 + ln(16 r/ell) - 2 sum_j 1/(2j-1)]), and
r' dI_m/dn = (n_r/r) ln|s| + regular.

Added mass: A_ij = -rho c_m \int phi_i b_j r ds (c_0 = 2 pi, c_1 = pi), evaluated by the
midpoint rule on the panels.  Convergence is O(1/N) (measured; see the tests); use
:func:`richardson` on N and N/2.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Optional, Union

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.special import ellipe, ellipkm1

from .dofs import RIGID_DOFS
from .geometry import Meridian, Panels

__all__ = ['AxisymmetricBEM', 'AddedMassResult', 'rigid_added_mass', 'rigid_normal_velocity',
           'richardson', 'DEFAULT_PANELS', 'ring_kernels', 'ASSEMBLY_BYTES_PER_PAIR']

#: Peak memory of :meth:`AxisymmetricBEM.assemble` per panel pair (bytes): measured growth of
#: the peak resident set over 500, 1000 and 2000 panels was 677 to 686 bytes per pair.
ASSEMBLY_BYTES_PER_PAIR = 700

#: Default panel count for rigid added mass: the sphere is within 0.3 % of 1/2 in every
#: direction (measured ~0.07 %) and the solve of the 320-panel paper body takes ~0.1 s.
DEFAULT_PANELS = 320

C_M = {0: 2.0 * np.pi, 1: np.pi}     # int_0^{2pi} cos^2(m theta) d theta

_K2_AXIS = 0.1          # below this k^2 use psi-quadrature instead of elliptic forms
_N_PSI = 10             # midpoints on [0, pi] (a 20-point periodic trapezoidal rule)
_N_FAR = 2              # Gauss points per panel, far field
_N_MID = 6              # Gauss points per panel, intermediate
_R_MID = 6.0            # distance / panel length below which _N_MID is used
_R_NEAR = 2.0           # distance / panel length below which the graded rule is used
_GRADE_Q = 0.2          # geometric ratio of the graded rule
_GRADE_L = 5            # levels of the graded rule (smallest interval 0.2^5 = 3.2e-4)
_GRADE_N = 5            # Gauss points per interval of the graded rule


# --------------------------------------------------------------------------------------------
# quadrature rules
# --------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _gauss01(n: int):
    t, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (t + 1.0), 0.5 * w


@lru_cache(maxsize=None)
def _graded01():
    """Composite Gauss rule on [0, 1], intervals geometrically graded toward 0."""
    br = np.concatenate([[0.0], _GRADE_Q ** np.arange(_GRADE_L, -1, -1)])
    g, w = _gauss01(_GRADE_N)
    h = np.diff(br)
    t = (br[:-1, None] + h[:, None] * g[None, :]).ravel()
    ww = (h[:, None] * w[None, :]).ravel()
    return t, ww


@lru_cache(maxsize=None)
def _psi_rule():
    psi = (np.arange(_N_PSI) + 0.5) * np.pi / _N_PSI
    return psi, np.full(_N_PSI, 2.0 * np.pi / _N_PSI)   # weights cover [0, 2 pi] by symmetry


# --------------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------------
def ring_kernels(x, r, nx, nr, xs, rs, flat_self=None):
    r"""
    Ring-source kernels for m = 0 and m = 1 (broadcasting arrays).

    Parameters
    ----------
    x, r : array_like
        Field point; ``r > 0``.
    nx, nr : array_like
        Unit normal at the field point.
    xs, rs : array_like
        Source ring; ``rs >= 0``.
    flat_self : array_like of bool, optional
        Where true, the term -(n . Delta) J_m is dropped (field and source on the same flat
        panel, where n . Delta = 0 exactly).

    Returns
    -------
    g0, g1, h0, h1 : ndarray
        g_m = r' I_m and h_m = r' dI_m/dn (normal derivative at the field point).

    """
    x, r, nx, nr, xs, rs = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                                 for a in (x, r, nx, nr, xs, rs)))
    dx = x - xs
    dr = r - rs
    dx2 = dx * dx
    rr = r * rs
    d2 = dx2 + dr * dr
    den2 = d2 + 4.0 * rr
    ndot = nx * dx + nr * dr
    if flat_self is not None:
        ndot = np.where(flat_self, 0.0, ndot)
    # elliptic forms everywhere (the near-axis entries are overwritten below)
    with np.errstate(divide='ignore', invalid='ignore'):
        den = np.sqrt(den2)
        kk = np.minimum(4.0 * rr / den2, 1.0)      # rounding can give k^2 > 1 at d -> 0
        K = ellipkm1(d2 / den2)                    # 1 - k^2 = d^2/den^2 without cancellation
        E = ellipe(kk)
        inv_b = 0.5 / rr
        four_den = 4.0 / den
        i0 = four_den * K
        i1 = four_den * ((2.0 - kk) * K - 2.0 * E) / kk
        e4 = four_den * E
        j0 = e4 / d2
        dj10 = four_den * (E - K) * inv_b
        dj21 = (e4 + d2 * dj10 - i1) * inv_b
        nrs = nr * rs
        g0 = rs * i0
        g1 = rs * i1
        h0 = rs * (nrs * dj10 - ndot * j0)
        h1 = rs * (nrs * dj21 - ndot * (j0 + dj10))
    ax = np.nonzero(kk.ravel() < _K2_AXIS)[0]
    if ax.size:
        psi, w = _psi_rule()
        c = np.cos(psi)
        rsa = rs.ravel()[ax]
        A = (dx2 + r * r + rs * rs).ravel()[ax][:, None]
        B = 2.0 * rr.ravel()[ax][:, None]
        inv = 1.0 / np.sqrt(A - B * c)
        inv3 = inv ** 3
        i0 = inv @ w
        i1 = inv @ (w * c)
        j0 = inv3 @ w
        dj10 = inv3 @ (w * (c - 1.0))
        dj21 = inv3 @ (w * c * (c - 1.0))
        nd = ndot.ravel()[ax]
        nrs = nr.ravel()[ax] * rsa
        for arr, val in ((g0, rsa * i0), (g1, rsa * i1),
                         (h0, rsa * (nrs * dj10 - nd * j0)),
                         (h1, rsa * (nrs * dj21 - nd * (j0 + dj10)))):
            arr.ravel()[ax] = val
    return g0, g1, h0, h1


# --------------------------------------------------------------------------------------------
# assembly
# --------------------------------------------------------------------------------------------
def _pair_integrals(p: Panels, ii, sx1, sr1, sx2, sr2, t, w, self_mask=None):
    """Integrals over source panels (per pair) of g_m, h_m with rules t, w (npairs, nq)."""
    xs = sx1[:, None] + t * (sx2 - sx1)[:, None]
    rs = sr1[:, None] + t * (sr2 - sr1)[:, None]
    fs = None if self_mask is None else self_mask[:, None]
    g0, g1, h0, h1 = ring_kernels(p.xc[ii, None], p.rc[ii, None], p.nx[ii, None],
                                  p.nr[ii, None], xs, rs, flat_self=fs)
    ell = np.hypot(sx2 - sx1, sr2 - sr1)
    return [(k * w).sum(axis=1) * ell for k in (g0, g1, h0, h1)]


def _assemble(p: Panels, sx1, sr1, sx2, sr2, is_self: bool):
    """
    Return the dense influence integrals of source panels at the collocation points.

    G_m[i, j] = int_j r' I_m ds', H_m[i, j] = int_j r' dI_m/dn ds' of source panels
    (sx1, sr1)-(sx2, sr2) at the collocation points of ``p``.
    """
    n = p.n
    ns = sx1.size
    scx = 0.5 * (sx1 + sx2)
    scr = 0.5 * (sr1 + sr2)
    ell = np.hypot(sx2 - sx1, sr2 - sr1)
    dist = np.hypot(p.xc[:, None] - scx[None, :], p.rc[:, None] - scr[None, :]) / ell[None, :]

    selfm = np.zeros((n, ns), dtype=bool)
    if is_self:
        selfm[np.arange(n), np.arange(n)] = True
    mats = [np.zeros((n, ns)) for _ in range(4)]

    def gauss_fill(mask, n_points):
        """Plain Gauss–Legendre on the source panels of the pairs in ``mask``."""
        i, j = np.nonzero(mask)
        if not i.size:
            return
        tg, wg = _gauss01(n_points)
        out = _pair_integrals(p, i, sx1[j], sr1[j], sx2[j], sr2[j],
                              np.broadcast_to(tg, (i.size, tg.size)),
                              np.broadcast_to(wg, (i.size, tg.size)))
        for M, o in zip(mats, out):
            M[i, j] = o

    gauss_fill(dist >= _R_MID, _N_FAR)                                   # far field
    gauss_fill((dist < _R_MID) & (dist >= _R_NEAR) & ~selfm, _N_MID)     # intermediate
    # near: graded rule on both sides of the nearest point t*
    near = (dist < _R_NEAR) & ~selfm
    i_n, j_n = np.nonzero(near)
    if is_self:
        i_n = np.concatenate([i_n, np.arange(n)])
        j_n = np.concatenate([j_n, np.arange(n)])
    if i_n.size:
        ex = sx2[j_n] - sx1[j_n]
        er = sr2[j_n] - sr1[j_n]
        ts = ((p.xc[i_n] - sx1[j_n]) * ex + (p.rc[i_n] - sr1[j_n]) * er) / (ex * ex + er * er)
        ts = np.clip(ts, 0.0, 1.0)
        smask = np.zeros(i_n.size, dtype=bool)
        if is_self:
            smask[-n:] = True
            ts[-n:] = 0.5
        g, wgr = _graded01()
        t = np.concatenate([ts[:, None] * (1.0 - g[None, :]),
                            ts[:, None] + (1.0 - ts[:, None]) * g[None, :]], axis=1)
        w = np.concatenate([ts[:, None] * wgr[None, :],
                            (1.0 - ts[:, None]) * wgr[None, :]], axis=1)
        ell_n = ell[j_n]
        xs = sx1[j_n, None] + t * ex[:, None]
        rs = sr1[j_n, None] + t * er[:, None]
        g0, g1, h0, h1 = ring_kernels(p.xc[i_n, None], p.rc[i_n, None], p.nx[i_n, None],
                                      p.nr[i_n, None], xs, rs, flat_self=smask[:, None])
        if is_self:
            # remove the log singularities on the self panel and add them back exactly
            s_abs = np.abs(t - 0.5) * ell_n[:, None]
            lg = np.where(smask[:, None], np.log(np.where(s_abs > 0, s_abs, 1.0)), 0.0)
            cg = np.where(smask, 1.0, 0.0)[:, None]
            chh = np.where(smask, p.nr[i_n] / p.rc[i_n], 0.0)[:, None]
            g0 = g0 + 2.0 * cg * lg
            g1 = g1 + 2.0 * cg * lg
            h0 = h0 - chh * lg
            h1 = h1 - chh * lg
        vals = [(k * w).sum(axis=1) * ell_n for k in (g0, g1, h0, h1)]
        if is_self:
            # int_{-l/2}^{l/2} ln|s| ds = l (ln(l/2) - 1)
            exact = np.where(smask, ell_n * (np.log(0.5 * ell_n) - 1.0), 0.0)
            chh1 = np.where(smask, p.nr[i_n] / p.rc[i_n], 0.0)
            vals[0] = vals[0] - 2.0 * exact
            vals[1] = vals[1] - 2.0 * exact
            vals[2] = vals[2] + chh1 * exact
            vals[3] = vals[3] + chh1 * exact
        for M, o in zip(mats, vals):
            M[i_n, j_n] = o
    return mats


# --------------------------------------------------------------------------------------------
# solver
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AddedMassResult:
    """
    Added-mass matrix from one Fourier mode.

    Attributes
    ----------
    matrix : ndarray (k, k)
        Symmetrised added mass (A + A^T)/2.
    raw : ndarray (k, k)
        A_ij = -rho c_m sum_panels phi_i b_j r ds as computed.
    asymmetry : float
        ||A - A^T||_F / ||A||_F of the raw matrix (a discretisation-error indicator; the
        exact operator is symmetric).
    phi : ndarray (n_panels, k)
        Surface potentials of the k right-hand sides.

    """

    matrix: np.ndarray
    raw: np.ndarray
    asymmetry: float
    phi: np.ndarray

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.matrix, dtype=dtype)


class AxisymmetricBEM:
    r"""
    Ring-source BEM on a panelled meridian, Fourier modes m = 0 and m = 1.

    Parameters
    ----------
    panels : Panels
        Panels of the wetted meridian (:meth:`Meridian.panelize`).
    image_plane_x : float, optional
        Station x_s of a plane perpendicular to the axis (a free surface) for a body whose
        wetted part lies at x <= x_s.  An image source distribution at x' = 2 x_s - x of
        strength ``image_sign * sigma`` is added; the normal-velocity condition is imposed on
        the real panels only.
    image_sign : float
        -1 gives phi = 0 on the plane (high-frequency free-surface limit), +1 a rigid wall.

    Notes
    -----
    Influence matrices of both modes are assembled together on first use (one evaluation
    of K and E serves m = 0 and m = 1); each mode's normal-velocity matrix is LU factorised
    once and cached, so every further right-hand side costs one triangular solve.

    """

    def __init__(self, panels: Panels, *, image_plane_x: Optional[float] = None,
                 image_sign: float = -1.0):
        if not isinstance(panels, Panels):
            raise ValueError(f'panels must be a Panels instance, got {type(panels).__name__}')
        if np.any(panels.rc <= 0.0):
            raise ValueError('panels: collocation radius rc must be > 0 '
                             f'(min {panels.rc.min()!r})')
        if image_plane_x is not None:
            image_plane_x = float(image_plane_x)
            if not np.isfinite(image_plane_x):
                raise ValueError(f'image_plane_x = {image_plane_x!r} must be finite')
            xmax = max(panels.x1.max(), panels.x2.max())
            tol = 1e-9 * max(1.0, abs(image_plane_x))
            if xmax > image_plane_x + tol:
                raise ValueError(f'image_plane_x = {image_plane_x!r} must be >= the largest '
                                 f'panel x = {xmax!r} (wetted part at x <= x_s)')
        image_sign = float(image_sign)
        if image_sign not in (-1.0, 1.0):
            raise ValueError(f'image_sign = {image_sign!r} must be -1 (phi = 0) or +1 (wall)')
        self.panels = panels
        self.image_plane_x = image_plane_x
        self.image_sign = image_sign
        self._S = {}
        self._D = {}
        self._lu = {}

    @property
    def n(self) -> int:
        return self.panels.n

    def _check_m(self, m):
        if m not in (0, 1):
            raise ValueError(f'Fourier mode m = {m!r} must be 0 or 1')

    def assemble(self):
        """Assemble S_m (potential) and D_m (normal velocity) for m = 0, 1 and factorise D_m."""
        if self._lu:
            return
        p = self.panels
        g0, g1, h0, h1 = _assemble(p, p.x1, p.r1, p.x2, p.r2, True)
        if self.image_plane_x is not None:
            xs = self.image_plane_x
            ig0, ig1, ih0, ih1 = _assemble(p, 2 * xs - p.x1, p.r1, 2 * xs - p.x2, p.r2, False)
            sgn = self.image_sign
            g0, g1 = g0 + sgn * ig0, g1 + sgn * ig1
            h0, h1 = h0 + sgn * ih0, h1 + sgn * ih1
        c = -1.0 / (4.0 * np.pi)
        diag = 0.5 + p.kappa * p.ds / (4.0 * np.pi)
        for m, (g, h) in enumerate(((g0, h0), (g1, h1))):
            D = c * h
            D[np.diag_indices_from(D)] += diag
            self._S[m] = c * g
            self._D[m] = D
            if not np.all(np.isfinite(D)):
                raise ValueError(f'BEM normal-velocity matrix of mode m = {m} has non-finite '
                                 'entries (a degenerate panel or meridian)')
            self._lu[m] = lu_factor(D, check_finite=False)

    def influence(self, m: int):
        """(S_m, D_m): potential and normal-velocity influence matrices (copies)."""
        self._check_m(m)
        self.assemble()
        return self._S[m].copy(), self._D[m].copy()

    def _rhs(self, normal_velocity):
        b = np.asarray(normal_velocity, dtype=float)
        if b.ndim == 1:
            b = b[:, None]
        if b.ndim != 2 or b.shape[0] != self.n:
            raise ValueError(f'normal_velocity shape {b.shape} must be (n_panels={self.n}, k)')
        if not np.all(np.isfinite(b)):
            raise ValueError('normal_velocity must be finite (got NaN or inf)')
        return b

    def source_strengths(self, m: int, normal_velocity) -> np.ndarray:
        """Source density amplitudes sigma_m (n_panels, k) for the prescribed normal velocity."""
        self._check_m(m)
        b = self._rhs(normal_velocity)
        self.assemble()
        return lu_solve(self._lu[m], b)

    def potentials(self, m: int, normal_velocity) -> np.ndarray:
        """
        Surface potential phi_m (n_panels, k) at the collocation points.

        Parameters
        ----------
        m : {0, 1}
            Fourier mode.
        normal_velocity : array_like (n_panels, k) or (n_panels,)
            Prescribed normal velocity amplitude b_m (into the fluid) at the collocation
            points, one column per right-hand side.

        """
        sigma = self.source_strengths(m, normal_velocity)
        return self._S[m] @ sigma

    def added_mass(self, m: int, normal_velocity, rho: float) -> AddedMassResult:
        r"""
        Return the added-mass matrix of the columns of ``normal_velocity``.

        A_ij = -rho c_m \sum_panels phi_i b_j r ds (c_0 = 2 pi, c_1 = pi).

        Returns an :class:`AddedMassResult`; ``.matrix`` is symmetrised, ``.asymmetry`` the
        relative asymmetry of the raw matrix.
        """
        rho = _positive('rho', rho)
        b = self._rhs(normal_velocity)
        phi = self.potentials(m, b)
        wq = self.panels.rc * self.panels.ds
        raw = -rho * C_M[m] * (phi.T @ (wq[:, None] * b))
        sym = 0.5 * (raw + raw.T)
        nrm = np.linalg.norm(raw)
        asym = float(np.linalg.norm(raw - raw.T) / nrm) if nrm > 0 else 0.0
        return AddedMassResult(matrix=sym, raw=raw, asymmetry=asym, phi=phi)

    def panel_added_mass_density(self, m: int, phi_col, b_col, rho: float) -> np.ndarray:
        r"""
        Per-panel contributions -rho c_m phi b r ds (shape of ``phi_col * b_col``).

        Summed over the panels this is the added-mass entry A_ij for phi_i, b_j; binned along
        x and divided by the bin length it is the sectional added mass (e.g. C_a(x) after
        division by rho pi r^2).
        """
        self._check_m(m)
        rho = _positive('rho', rho)
        phi = np.asarray(phi_col, dtype=float)
        b = np.asarray(b_col, dtype=float)
        if phi.shape[0] != self.n or b.shape[0] != self.n:
            raise ValueError(f'phi_col {phi.shape} and b_col {b.shape} must have '
                             f'n_panels = {self.n} rows')
        w = self.panels.rc * self.panels.ds
        if phi.ndim == 2 or b.ndim == 2:
            w = w[:, None]
        return -rho * C_M[m] * phi * b * w


def _positive(name, value):
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f'{name} = {value!r} must be finite and > 0')
    return v


# --------------------------------------------------------------------------------------------
# rigid-body added mass
# --------------------------------------------------------------------------------------------
def rigid_normal_velocity(panels: Panels, origin_x: float = 0.0):
    r"""
    Normal-velocity right-hand sides of the rigid motions.

    Returns ``(b0, b1)``: b0 (n, 1) = [n_x] for surge (m = 0); b1 (n, 2) =
    [n_r, (x - x_o) n_r - r n_x] for unit sway and unit yaw (m = 1, cos theta with theta from
    +y).  With the dofs.py conventions (beam field b = w n_r + r r_y n_x in the x-z plane,
    b = v n_r - r r_z n_x in the x-y plane) heave uses n_r and pitch (w = -(x - x_o),
    r_y = 1) uses the negative of the yaw column.
    """
    d = panels.xc - origin_x
    b0 = panels.nx[:, None].copy()
    b1 = np.column_stack([panels.nr, d * panels.nr - panels.rc * panels.nx])
    return b0, b1


def _rigid_from_bem(bem: AxisymmetricBEM, rho: float, origin_x: float):
    b0, b1 = rigid_normal_velocity(bem.panels, origin_x)
    r0 = bem.added_mass(0, b0, rho)
    r1 = bem.added_mass(1, b1, rho)
    a0, a1 = r0.matrix, r1.matrix
    A = np.zeros((6, 6))
    i = {name: k for k, name in enumerate(RIGID_DOFS)}
    su, sw, hv, pt, yw = i['surge'], i['sway'], i['heave'], i['pitch'], i['yaw']
    A[su, su] = a0[0, 0]
    A[sw, sw] = A[hv, hv] = a1[0, 0]
    A[yw, yw] = A[pt, pt] = a1[1, 1]
    A[sw, yw] = A[yw, sw] = a1[0, 1]
    A[hv, pt] = A[pt, hv] = -a1[0, 1]
    return A, max(r0.asymmetry, r1.asymmetry)


def rigid_added_mass(meridian_or_panels: Union[Meridian, Panels], rho: float,
                     origin_x: float = 0.0, n_panels: int = DEFAULT_PANELS,
                     image_plane_x: Optional[float] = None,
                     image_sign: float = -1.0) -> np.ndarray:
    r"""
    6x6 rigid-body added-mass matrix about (origin_x, 0, 0), order ``dofs.RIGID_DOFS``.

    Parameters
    ----------
    meridian_or_panels : Meridian or Panels
        The wetted body; a Meridian is panelled with ``n_panels`` panels.
    rho : float
        Fluid density (kg/m^3), > 0.
    origin_x : float
        Reference point on the axis for the rotational entries.
    n_panels : int
        Panels when a Meridian is given.
    image_plane_x, image_sign
        Optional coaxial image (see :class:`AxisymmetricBEM`).

    Returns
    -------
    ndarray (6, 6)
        Symmetric.  Surge from m = 0; sway, heave, pitch, yaw from m = 1; roll is 0 (ideal
        fluid).  Under the dofs.py conventions A[heave, pitch] = -A[sway, yaw].

    """
    if isinstance(meridian_or_panels, Meridian):
        panels = meridian_or_panels.panelize(n_panels)
    elif isinstance(meridian_or_panels, Panels):
        panels = meridian_or_panels
    else:
        raise ValueError('meridian_or_panels must be a Meridian or Panels, got '
                         f'{type(meridian_or_panels).__name__}')
    rho = _positive('rho', rho)
    bem = AxisymmetricBEM(panels, image_plane_x=image_plane_x, image_sign=image_sign)
    return _rigid_from_bem(bem, rho, float(origin_x))[0]


def richardson(a_n, a_n2, order: float = 1.0):
    r"""
    Extrapolate from results at N and N/2 panels for an error O(N^{-p}) (Richardson).

    .. math:: A_\infty \approx \frac{2^p A_N - A_{N/2}}{2^p - 1}

    (p = 1: 2 A_N - A_{N/2}).  Works elementwise on arrays.
    """
    p = float(order)
    if not (np.isfinite(p) and p > 0):
        raise ValueError(f'richardson order = {order!r} must be finite and > 0')
    f = 2.0 ** p
    return (f * np.asarray(a_n, dtype=float) - np.asarray(a_n2, dtype=float)) / (f - 1.0)
